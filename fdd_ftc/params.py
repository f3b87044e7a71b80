"""Physical parameters of the 2-DoF planar arm (SPEC D2; the paper's Table 4 is lost)."""

from __future__ import annotations

from dataclasses import dataclass, fields

from .errors import ConfigError
from .validate import real


def _require(cond: bool, field: str, value: object, rule: str) -> None:
    if not cond:
        raise ConfigError(field, value, rule)


@dataclass(frozen=True)
class ArmParams:
    """Two-link arm in a vertical plane.

    D2: the default is the point-mass arm, masses at the link tips (``lc_i = l_i``, ``I_i = 0``),
    ``m1 = m2 = 1 kg``, ``l1 = l2 = 1 m``, ``g0 = 9.81 m/s^2``. The general form with centres of mass
    and link inertias is kept so other arms can be described.
    """

    m1: float = 1.0  # kg
    m2: float = 1.0  # kg
    l1: float = 1.0  # m
    l2: float = 1.0  # m
    lc1: float = 1.0  # m, joint 1 to centre of mass of link 1
    lc2: float = 1.0  # m, joint 2 to centre of mass of link 2
    I1: float = 0.0  # kg m^2, inertia of link 1 about its centre of mass
    I2: float = 0.0  # kg m^2
    g0: float = 9.81  # m/s^2

    def __post_init__(self) -> None:
        for f in fields(self):  # numbers stored as floats (numpy scalars accepted; a bool is no mass)
            object.__setattr__(self, f.name, real(getattr(self, f.name), f"arm.{f.name}", "must be a finite number"))
        for name in ("m1", "m2", "l1", "l2"):
            _require(getattr(self, name) > 0, f"arm.{name}", getattr(self, name), "must be > 0")
        _require(0 < self.lc1 <= self.l1, "arm.lc1", self.lc1, f"must be in (0, l1 = {self.l1}]")
        _require(0 < self.lc2 <= self.l2, "arm.lc2", self.lc2, f"must be in (0, l2 = {self.l2}]")
        _require(self.I1 >= 0, "arm.I1", self.I1, "must be >= 0")
        _require(self.I2 >= 0, "arm.I2", self.I2, "must be >= 0")
        _require(self.g0 >= 0, "arm.g0", self.g0, "must be >= 0")

    def table(self) -> list[tuple[str, float, str, str]]:
        """Rows ``(symbol, value, unit, meaning)`` for the report's Table 4."""
        return [
            ("m1", self.m1, "kg", "mass of link 1"),
            ("m2", self.m2, "kg", "mass of link 2"),
            ("l1", self.l1, "m", "length of link 1"),
            ("l2", self.l2, "m", "length of link 2"),
            ("lc1", self.lc1, "m", "joint 1 to centre of mass of link 1"),
            ("lc2", self.lc2, "m", "joint 2 to centre of mass of link 2"),
            ("I1", self.I1, "kg m^2", "inertia of link 1 about its centre of mass"),
            ("I2", self.I2, "kg m^2", "inertia of link 2 about its centre of mass"),
            ("g0", self.g0, "m/s^2", "gravitational acceleration"),
        ]
