"""Any serial arm from a URDF through pinocchio, as an `ArmModel` (issue 13).

``PinocchioArm.from_urdf(path)`` or ``load(name)`` with a robot of example-robot-data (:data:`ROBOTS`:
``ur5``, ``panda`` with its arm joints only, the fingers locked at zero, ``double_pendulum``). The URDFs
ship inside the example-robot-data wheel (``<site-packages>/cmeel.prefix/share/example-robot-data/robots``,
found through the distribution's file list: nothing is downloaded, no environment variable is needed).

Algorithms, one call into pinocchio per run (a loop over the batch)::

    forward_dynamics              ABA:  θ̈ = D⁻¹ (τ − C θ̇ − g)
    forward_dynamics_derivatives  computeABADerivatives: ∂θ̈/∂θ, ∂θ̈/∂θ̇ and ∂θ̈/∂τ = D⁻¹ (analytic)
    inverse_dynamics              RNEA: τ = D θ̈ + C θ̇ + g
    mass_matrix                   CRBA
    potential_energy              computePotentialEnergy;  link_points: forward kinematics (oMi)

Decisions (the paper's model Eq. 38 has no friction): the URDF's joint damping and friction are not
modelled. A URDF limit that is not positive (``effort="0"``, ``velocity="0"``) or a position range with
``lower >= upper`` means unbounded (``inf``): example-robot-data's double pendulum writes its limits so.
Joints must have one coordinate each (revolute or prismatic; pinocchio's continuous joints carry
``(cos, sin)`` and are refused). Gravity is pinocchio's ``(0, 0, −9.81)`` unless ``gravity`` is given.
"""

from __future__ import annotations

import functools
import importlib.metadata
import math
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .model import ArmModel, ForwardDerivatives, JointLimits

ROBOTS: dict[str, tuple[str, tuple[str, ...]]] = {
    # name: (URDF below example-robot-data's robots/, joints locked at zero)
    "ur5": ("ur_description/urdf/ur5_robot.urdf", ()),
    "panda": ("panda_description/urdf/panda.urdf", ("panda_finger_joint1", "panda_finger_joint2")),
    "double_pendulum": ("double_pendulum_description/urdf/double_pendulum.urdf", ()),
}


def _pin():
    try:
        import pinocchio
    except ImportError as e:  # pragma: no cover - pin is a dependency
        raise ConfigError("arm", "pinocchio", "needs the package pin (pip install pin)") from e
    return pinocchio


@functools.lru_cache(maxsize=1)
def robots_dir() -> Path:
    """example-robot-data's ``robots/`` directory inside the installed wheel."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as e:
        raise ConfigError("arm.robot", "example-robot-data", "needs the package example-robot-data") from e
    path = Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))
    if not path.is_dir():
        raise ConfigError("arm.robot", str(path), "example-robot-data's robots/ directory is missing")
    return path


def robot_urdf(name: str) -> Path:
    """The URDF file of an example-robot-data robot of :data:`ROBOTS`."""
    if name not in ROBOTS:
        raise ConfigError("arm.robot", name, f"must be one of {sorted(ROBOTS)} (or give a URDF path)")
    return robots_dir() / ROBOTS[name][0]


_F64 = np.dtype(np.float64)


def _limit(v: float, lo: float = 0.0) -> float:
    return float(v) if math.isfinite(v) and v > lo else math.inf


class PinocchioArm(ArmModel):
    """A pinocchio model of a fixed-base serial arm (module docstring). Build with :meth:`from_urdf`,
    :meth:`from_xml` or :func:`load`; ``model`` is the pinocchio model (read-only by convention)."""

    def __init__(self, model, name: str = "", gravity=None, tip_frame: str | None = None):
        pin = _pin()
        if model.nq != model.nv:
            raise ConfigError("arm.urdf", name or model.name,
                              f"every joint must have one coordinate (nq = {model.nq} != nv = {model.nv}: "
                              "continuous or free joints)")
        if model.nv < 1:
            raise ConfigError("arm.urdf", name or model.name, "has no movable joint")
        if gravity is not None:
            g = np.asarray(gravity, dtype=float)
            if g.shape != (3,) or not np.all(np.isfinite(g)):
                raise ConfigError("arm.gravity", gravity, "must be 3 finite numbers (m/s^2)")
            model.gravity.linear = g
        self.model = model
        self._data = model.createData()
        self._pin = pin
        self.name = name or model.name
        self.joint_names = tuple(model.names[1:])
        lo, hi = model.lowerPositionLimit, model.upperPositionLimit
        ranged = [bool(a < b) for a, b in zip(lo, hi)]
        self.limits = JointLimits(
            tuple(float(a) if r else -math.inf for a, r in zip(lo, ranged)),
            tuple(float(b) if r else math.inf for b, r in zip(hi, ranged)),
            tuple(_limit(v) for v in model.velocityLimit),
            tuple(_limit(v) for v in model.effortLimit),
        )
        self._tip = self._tip_frame(tip_frame)

    @classmethod
    def from_urdf(cls, path, *, name: str = "", gravity=None, locked: tuple[str, ...] = (), tip_frame=None):
        """The arm of a URDF file; ``locked`` joints are fixed at zero (pinocchio's reduced model)."""
        path = Path(path)
        if not path.is_file():
            raise ConfigError("arm.urdf", str(path), "must be an existing URDF file")
        pin = _pin()
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as e:
            raise ConfigError("arm.urdf", str(path), f"could not be read by pinocchio: {e}") from None
        return cls(_locked(pin, model, locked, str(path)), name or path.stem, gravity, tip_frame)

    @classmethod
    def from_xml(cls, xml: str, *, name: str = "", gravity=None, tip_frame=None):
        """The arm of a URDF given as a string (e.g. `fdd_ftc.arm.analytic.AnalyticArm.urdf`)."""
        pin = _pin()
        try:
            model = pin.buildModelFromXML(xml)
        except (RuntimeError, ValueError) as e:
            raise ConfigError("arm.urdf", xml, f"could not be read by pinocchio: {e}") from None
        return cls(model, name, gravity, tip_frame)

    @property
    def n(self) -> int:
        return self.model.nv

    def __repr__(self) -> str:
        return f"PinocchioArm({self.name!r}, n={self.n})"

    def __getstate__(self):  # for worker processes: the model pickles, the module and the scratch data not
        return {k: v for k, v in self.__dict__.items() if k not in ("_pin", "_data")}

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._pin = _pin()
        self._data = self.model.createData()

    # -- batching: pinocchio takes one configuration per call --------------------------------------
    def _rows(self, *arrays):
        """The inputs as float64 (B, n) arrays with unit-stride rows, and their leading shape (no copy when
        they already are, e.g. the column slices ``x[:, :n]``, ``x[:, n:]`` of a state)."""
        n = self.n
        shape = getattr(arrays[0], "shape", None)
        if shape is not None and len(shape) == 2 and shape[1] == n:  # the filters' and loops' case, checked cheaply
            for a in arrays:  # (a loop, not all(...): this runs several times per sample)
                if type(a) is not np.ndarray or a.dtype is not _F64 or a.shape != shape or a.strides[1] != 8:
                    break
            else:
                return shape[:-1], list(arrays)
        arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in arrays))
        if arrays[0].shape[-1:] != (n,):
            raise ConfigError("q", arrays[0].shape, f"joint arrays must have last axis n = {n}")
        lead = arrays[0].shape[:-1]
        return lead, [np.ascontiguousarray(a.reshape(-1, n)) for a in arrays]

    def mass_matrix(self, q):
        lead, (Q,) = self._rows(q)
        pin, m, d = self._pin, self.model, self._data
        out = np.empty((len(Q), self.n, self.n))
        for i in range(len(Q)):
            M = pin.crba(m, d, Q[i])
            out[i] = np.triu(M) + np.triu(M, 1).T  # CRBA fills the upper triangle
        return out.reshape(lead + (self.n, self.n))

    def _sweep(self, fn, *arrays):
        """``fn(model, data, *row)`` for every run: a (..., n) result per run."""
        lead, rows = self._rows(*arrays)
        m, d = self.model, self._data
        out = np.empty_like(rows[0])
        for i, args in enumerate(zip(*rows)):
            out[i] = fn(m, d, *args)
        return out.reshape(lead + (self.n,))

    def forward_dynamics(self, q, dq, tau):
        return self._sweep(self._pin.aba, q, dq, tau)

    def forward_dynamics_derivatives(self, q, dq, tau):
        lead, (Q, V, T) = self._rows(q, dq, tau)
        pin, m, d = self._pin, self.model, self._data
        B, n = Q.shape
        ddq, d_q, d_dq, minv = np.empty((B, n)), np.empty((B, n, n)), np.empty((B, n, n)), np.empty((B, n, n))
        for i in range(B):
            # the returned arrays are views of pinocchio's data: copied out before the next run
            dq_i, dv_i, mi = pin.computeABADerivatives(m, d, Q[i], V[i], T[i])
            ddq[i], d_q[i], d_dq[i], minv[i] = d.ddq, dq_i, dv_i, mi
        if lead == (B,):
            return ForwardDerivatives(ddq, d_q, d_dq, minv)
        return ForwardDerivatives(ddq.reshape(lead + (n,)), d_q.reshape(lead + (n, n)),
                                  d_dq.reshape(lead + (n, n)), minv.reshape(lead + (n, n)))

    def inverse_dynamics(self, q, dq, ddq):
        return self._sweep(self._pin.rnea, q, dq, ddq)

    def gravity(self, q):
        return self._sweep(self._pin.computeGeneralizedGravity, q)

    def potential_energy(self, q):
        lead, (Q,) = self._rows(q)
        pin, m, d = self._pin, self.model, self._data
        out = np.array([pin.computePotentialEnergy(m, d, Q[i]) for i in range(len(Q))])
        return out.reshape(lead)

    def kinetic_energy(self, q, dq):
        lead, (Q, V) = self._rows(q, dq)
        pin, m, d = self._pin, self.model, self._data
        out = np.array([pin.computeKineticEnergy(m, d, Q[i], V[i]) for i in range(len(Q))])
        return out.reshape(lead)

    def link_points(self, q):
        """The world origin, every joint origin (``oMi``) and the tip frame, shape (..., n + 2, 3)."""
        lead, (Q,) = self._rows(q)
        pin, m, d = self._pin, self.model, self._data
        out = np.zeros((len(Q), self.n + 2, 3))
        for i in range(len(Q)):
            pin.forwardKinematics(m, d, Q[i])
            for j in range(1, m.njoints):
                out[i, j] = d.oMi[j].translation
            out[i, -1] = pin.updateFramePlacement(m, d, self._tip).translation if self._tip is not None \
                else d.oMi[m.njoints - 1].translation
        return out.reshape(lead + (self.n + 2, 3))

    def _tip_frame(self, name: str | None):
        """The frame drawn as the tip: ``name``, else the frame farthest from the last joint's origin among
        the frames attached to it (e.g. the UR5's ``tool0``), else none (the last joint's origin)."""
        m = self.model
        if name is not None:
            if not m.existFrame(name):
                raise ConfigError("arm.tip_frame", name, "must be a frame of the URDF")
            return m.getFrameId(name)
        last = m.njoints - 1
        best, dist = None, 0.0
        for fid, f in enumerate(m.frames):
            if f.parentJoint == last:
                r = float(np.linalg.norm(f.placement.translation))
                if r > dist + 1e-12:
                    best, dist = fid, r
        return best


def _locked(pin, model, locked: tuple[str, ...], where: str):
    if not locked:
        return model
    ids = []
    for name in locked:
        if not model.existJointName(name):
            raise ConfigError("arm.locked", name, f"must be a joint of {where}")
        ids.append(model.getJointId(name))
    return pin.buildReducedModel(model, ids, pin.neutral(model))


def load(name: str, *, gravity=None) -> PinocchioArm:
    """A robot of example-robot-data by name (:data:`ROBOTS`), its extra joints locked."""
    path = robot_urdf(name)
    return PinocchioArm.from_urdf(path, name=name, gravity=gravity, locked=ROBOTS[name][1])
