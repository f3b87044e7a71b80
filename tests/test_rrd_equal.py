"""tools/rrd_equal.py: the recording comparison that, unlike `rerun rrd compare`, holds for runs that diverged (NaN)."""

import importlib.util
from pathlib import Path

import numpy as np

from fdd_ftc.recording import Recording

_spec = importlib.util.spec_from_file_location("rrd_equal", Path(__file__).parents[1] / "tools" / "rrd_equal.py")
rrd_equal = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rrd_equal)


def _write(path, values, strip_end=1.0):
    t = np.arange(values.shape[0]) * 1e-3
    with Recording(path, "e0", seed=0) as rec:
        rec.series("tracking/x", t, values, ("e1", "e2"))
        rec.line_strips("arm/x", t[:2], [[[0.0, 0.0], [1.0, strip_end]], [[0.0, 0.0], [np.nan, 1.0]]])  # (N, P, 2), float32
    return path


def test_equal_data_with_nan_is_the_same_and_any_changed_bit_is_found(tmp_path):
    v = np.column_stack([np.linspace(0, 1, 50), np.linspace(1, 2, 50)])
    v[30:] = np.nan  # a run diverged at sample 30
    a, b = _write(tmp_path / "a.rrd", v), _write(tmp_path / "b.rrd", v.copy())
    assert rrd_equal.differences(str(a), str(b)) == []
    w = v.copy()
    w[10, 1] = np.nextafter(w[10, 1], 3.0)  # one ulp
    assert any("tracking/x/e2" in d for d in rrd_equal.differences(str(a), str(_write(tmp_path / "c.rrd", w))))
    w = v.copy()
    w[29, 0] = np.nan  # diverged one sample earlier
    assert any("tracking/x/e1" in d for d in rrd_equal.differences(str(a), str(_write(tmp_path / "d.rrd", w))))
    w = v.copy()
    w[40, 0] = -np.nan  # another NaN: the payload bits count too (identical programs give identical bits)
    assert rrd_equal.differences(str(a), str(_write(tmp_path / "e.rrd", w)))
    assert any("arm/x" in d for d in rrd_equal.differences(str(a), str(_write(tmp_path / "f.rrd", v, strip_end=2.0))))
