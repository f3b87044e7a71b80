"""Random inputs of the closed loop: the white-noise streams and the process-noise block (D4).

:class:`WhiteNoise` is the loop's source of standard normals: one ``numpy`` Generator per seed
(``default_rng(seed)``), 4 columns per sample — columns 0-1 drive the process noise, 2-3 the encoder
noise; 2n on an n-joint arm, columns 0..n−1 and n..2n−1 (D35) — drawn in chunks of :data:`CHUNK` samples. Chunked draws consume each generator in sequence, so
the values depend neither on the chunk size nor on which other seeds share the batch.

:class:`ProcessNoise` is the process-noise block (``fdd_ftc.blocks.ProcessNoiseSource``)::

    w_k = L_Q(t_k) z_k,   L_Q L_Qᵀ = Q(t_k),   z_k ~ N(0, I2)  (columns 0-1)     (D4)

added by the loop to the joint velocities after the plant step from t_k to t_{k+1}.

Decision (SPEC is silent): ``L z`` is evaluated element by element, ``(L z)_i = L_i0 z_0 + L_i1 z_1 (+ …)``
(:func:`apply_factor`), not by a BLAS matrix product: BLAS picks fused multiply-adds by matrix shape, so
a full (non-diagonal) covariance gave a run last-bit different values in a batch of 1 and of 1000. For
the diagonal covariances of every shipped scenario both forms are the same numbers.
"""

from __future__ import annotations

import numpy as np

CHUNK = 256  # samples drawn per generator at a time (any size gives the same numbers)


def process_columns(n: int = 2) -> slice:
    """The white-noise columns of the process noise of n joints (D4; 2n columns for n joints, D35)."""
    return slice(0, n)


def sensor_columns(n: int = 2) -> slice:
    """The white-noise columns of the encoder noise of n joints (D4; D35)."""
    return slice(n, 2 * n)


PROCESS_COLUMNS = process_columns(2)  # D4: w_k on the two joint velocities
SENSOR_COLUMNS = sensor_columns(2)  # D4: v_k on the two encoders


class WhiteNoise:
    """Standard normals ``(B, width)`` per sample (4, or 2n for n joints), one Generator per seed, drawn
    :data:`CHUNK` samples at a time.

    ``chunk(c)`` returns samples ``c·CHUNK .. (c+1)·CHUNK − 1`` as ``(B, CHUNK, width)``; chunks are drawn in
    order and the latest one is kept, so two blocks sharing the source read the same numbers.
    """

    def __init__(self, seeds=None, width: int = 4):
        self.width = int(width)
        self._seeds: tuple[int, ...] = ()
        if seeds is not None:
            self.reset(seeds)

    def reset(self, seeds) -> None:
        self._seeds = tuple(int(s) for s in seeds)
        self._rngs = [np.random.default_rng(s) for s in self._seeds]
        self._index = -1
        self._buf = np.empty((len(self._rngs), 0, self.width))

    def chunk(self, c: int) -> np.ndarray:
        if c == self._index + 1:
            self._buf = np.stack([r.standard_normal((CHUNK, self.width)) for r in self._rngs])
            self._index = c
        elif c != self._index:
            raise RuntimeError(f"white-noise chunk {c} requested after chunk {self._index}: chunks are read in order")
        return self._buf


def covariance_factor(cov: np.ndarray) -> np.ndarray:
    """``L`` with ``L Lᵀ = cov`` for a positive *semi*-definite cov (eigen-factor; Cholesky needs PD)."""
    w, v = np.linalg.eigh(cov)
    return v * np.sqrt(np.clip(w, 0.0, None))[..., None, :]


def apply_factor(L: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``L z`` for factors ``L`` (C, k, k) and normals ``z`` (B, C, k) -> (C, B, k), element by element
    (module docstring): ``out[c, b, i] = L[c, i, 0] z[b, c, 0] + L[c, i, 1] z[b, c, 1] + …`` in that order."""
    zt = np.swapaxes(z, 0, 1)  # (C, B, k)
    out = zt[:, :, 0, None] * L[:, None, :, 0]
    for j in range(1, L.shape[-1]):
        out = out + zt[:, :, j, None] * L[:, None, :, j]
    return out


class ScheduledFactors:
    """The factors ``L(t_k)`` of a piecewise-constant covariance at the sample times ``t_k = k Te``.

    ``cov`` is ``"Q"`` or ``"R"`` of a :class:`fdd_ftc.scenario.NoiseSchedule`; ``rows(k0, k1)`` gives the
    (k1 − k0, k, k) factors of samples k0..k1−1 (segment lookup as ``NoiseSchedule.segment_index``).
    ``factors`` (one (k, k) per segment) replaces the eigen-factors (an n-joint scenario's per-joint
    variances keep the factor diag(√q), D35).
    """

    def __init__(self, schedule, cov: str, Te: float, factors=None):
        if factors is None:
            factors = [covariance_factor(np.array(getattr(s, cov))) for s in schedule.segments]
        self.factors = np.stack(factors)
        self.schedule, self.Te = schedule, float(Te)

    def rows(self, k0: int, k1: int) -> np.ndarray:
        t = np.arange(k0, k1) * self.Te  # the same floats as Scenario.times()[k0:k1]
        return self.factors[self.schedule.segment_index(t)]


class ProcessNoise:
    """Process-noise block (D4): ``w_k = L_Q(t_k) z_k`` (B, n), added by the loop to the joint velocities
    (``factors``: the scenario's, for an n-joint arm; default the eigen-factors of the schedule's Q).

    Call protocol (``fdd_ftc.blocks.ProcessNoiseSource``): ``reset(seeds)``, then ``block(t_k)`` once per
    plant step k = 0, 1, ...; returns the velocity increment of that step. Without ``white`` the block
    draws its own :class:`WhiteNoise` (columns 0-1): the same numbers as when the loop shares one source
    between this block and the default sensor.
    """

    def __init__(self, schedule, Te: float, white: WhiteNoise | None = None, factors: ScheduledFactors | None = None):
        self._factors = ScheduledFactors(schedule, "Q", Te) if factors is None else factors
        n = self._factors.factors.shape[-1]  # joints (2 on the paper's arm)
        self._columns = process_columns(n)
        self._white, self._own = (WhiteNoise(width=2 * n), True) if white is None else (white, False)

    @classmethod
    def from_scenario(cls, scenario, white: WhiteNoise | None = None) -> "ProcessNoise":
        """The process noise of a `Scenario` or an `ArmScenario` (its noise factors, D4 / D35)."""
        return cls(scenario.noise_schedule(), scenario.Te, white, factors=scenario.noise_factors("Q"))

    def reset(self, seeds) -> None:
        if self._own:
            self._white.reset(seeds)
        self._k = 0
        self._chunk = -1

    def noise_chunk(self, c: int) -> np.ndarray:
        """``w_k`` (CHUNK, B, 2) of samples c·CHUNK .. (c+1)·CHUNK − 1, the values the calls return."""
        if c != self._chunk:
            z = self._white.chunk(c)[:, :, self._columns]
            self._w = apply_factor(self._factors.rows(c * CHUNK, (c + 1) * CHUNK), z)  # (CHUNK, B, n)
            self._chunk = c
        return self._w

    def __call__(self, t: float) -> np.ndarray:
        c, j = divmod(self._k, CHUNK)
        w = self.noise_chunk(c)
        self._k += 1
        return w[j]
