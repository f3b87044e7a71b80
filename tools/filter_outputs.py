"""Bit patterns of the compiled filters' outputs over many configurations, to check a kernel change leaves them
byte-identical: ``python tools/filter_outputs.py OUT.npz`` in each tree (``PYTHONPATH=.``), then
``python tools/filter_outputs.py --cmp A.npz B.npz`` (exit 1 when any array differs).

Covers the 2-DoF kernel (EKF, A-EKF, AEKF, A-AEKF; every guard x trigger for the adaptive ones, ``q_shape``
diagonal and velocity; R̂0 = 1e-4 and 1e-20; batches 1, 5, 33 and 70, so lane groups and their leftovers;
4 % dropouts; run 2 driven to divergence at sample 50) and the UR5 n-joint kernel (seven filter/guard cases at
batches 1 and 37). Every packed output row and every state array after the record is kept, NaN payloads included.
"""

from __future__ import annotations

import itertools
import sys

import numpy as np

STATE = ("x", "P", "Q", "R", "innovation", "nis", "guard_r", "guard_q", "guard_r_count", "guard_q_count",
         "updates", "diverged_k")


def compare(a_path: str, b_path: str) -> int:
    a, b = np.load(a_path), np.load(b_path)
    if set(a.files) != set(b.files):
        print(f"the files hold different configurations: {sorted(set(a.files) ^ set(b.files))[:5]}")
        return 1
    bad = [k for k in a.files if a[k].shape != b[k].shape or a[k].tobytes() != b[k].tobytes()]
    print(f"{len(a.files)} arrays compared, {len(bad)} differ{': ' + ', '.join(bad[:10]) if bad else ''}")
    return 1 if bad else 0


def _inputs(n: int, batch: int, steps: int, seed: int):
    rng = np.random.default_rng(seed)
    t = np.arange(steps)[None, :, None] * 1e-3
    u = 5.0 * np.sin(2 * np.pi * t + rng.uniform(0, 1, (batch, 1, n))) + 10.0
    y = 0.3 * np.sin(np.pi * t + rng.uniform(0, 1, (batch, 1, n))) + 0.01 * rng.standard_normal((batch, steps, n))
    y[rng.uniform(size=y.shape[:2]) < 0.04] = np.nan  # dropouts
    if batch > 2:
        y[2, 50:, 0] = 1e200  # run 2 diverges
    return u, y


def record(path: str) -> None:
    from fdd_ftc.arm import load
    from fdd_ftc.estimation.ekf import FILTER_KINDS, GUARD_TRIGGERS, GUARDS, FilterConfig

    out = {}

    def run(key, cfg, u, y):
        f = cfg.build()
        f.reset(u.shape[0])
        out[key + "/out"] = np.ascontiguousarray(f.run(u, y)).view(np.uint8)
        for attr in STATE:
            out[f"{key}/{attr}"] = np.ascontiguousarray(getattr(f, attr)).view(np.uint8)

    for batch, R0 in itertools.product((1, 5, 33, 70), (1e-4, 1e-20)):
        u, y = _inputs(2, batch, 300, seed=batch)
        for name, (_, adaptive) in FILTER_KINDS.items():
            cases = ([("printed", "not_pd", "full")] if not adaptive else
                     [(g, t, "full") for g in GUARDS for t in GUARD_TRIGGERS]
                     + [("printed", "not_pd", "diagonal"), ("biased", "not_pd", "velocity")])
            for guard, trigger, q_shape in cases:
                cfg = FilterConfig(name=name, Q0=1e-6, R0=R0, guard=guard, guard_trigger=trigger, q_shape=q_shape)
                run(f"2dof/{batch}/{R0}/{name}/{guard}/{trigger}/{q_shape}", cfg, u, y)
    ur5 = load("ur5")
    for batch in (1, 37):
        u, y = _inputs(6, batch, 120, seed=7)
        for name, guard in [("ekf", "printed"), ("a_ekf", "printed"), ("aekf", "printed"), ("a_aekf", "printed"),
                            ("a_aekf", "biased"), ("a_aekf", "eig_clip"), ("a_aekf", "forgetting_max")]:
            run(f"ur5/{batch}/{name}/{guard}", FilterConfig(name=name, arm=ur5, Q0=1e-6, R0=1e-4, guard=guard), u, y)
    np.savez(path, **out)
    print(f"{path}: {len(out)} arrays")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--cmp"] and len(sys.argv) == 4:
        sys.exit(compare(sys.argv[2], sys.argv[3]))
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    record(sys.argv[1])
