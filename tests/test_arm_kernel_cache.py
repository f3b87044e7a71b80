"""numba's on-disk cache notices an edit of a formula a kernel inlines from another file (`fdd_ftc.kernels.cache`).

The end-to-end test copies the package to a temporary directory, runs the compiled RK4 plant kernel in a
fresh process (compiles and caches), again (loads from the cache), then edits the acceleration formula in
`fdd_ftc/arm/analytic.py` (not the kernel's own file) and runs it once more: the result must follow the
edit, i.e. the stale machine code was not loaded.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

import fdd_ftc
from fdd_ftc.kernels import cache

PROBE = """
import json, numpy as np
import fdd_ftc
from fdd_ftc.kernels.plant_rk4 import rk4_batch
from fdd_ftc.plant import Plant, rk4_step
plant = Plant(disturbance_amplitude=0.2)
x = np.array([[0.3, -0.2, 1.0, 0.5], [1.0, 2.0, -0.5, 0.1]]); u = np.array([[10.0, -5.0], [3.0, 4.0]])
fast = plant.step(x, u, 0.1, 1e-3, np.zeros((2, 2)))
ref = rk4_step(x, u, 0.1, 1e-3, plant.params, 0.0, plant.disturbance)
print(json.dumps({"file": fdd_ftc.__file__, "fast": fast.tolist(), "ref": ref.tolist(),
                  "hits": sum(rk4_batch.stats.cache_hits.values()),
                  "misses": sum(rk4_batch.stats.cache_misses.values())}))
"""


def _probe(root: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(PYTHONPATH=str(root), FDD_FTC_NO_NUMBA="0")
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, timeout=300,
                         cwd=root)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_an_edit_of_an_inlined_formula_recompiles_the_kernel(tmp_path):
    src = Path(fdd_ftc.__file__).parent
    shutil.copytree(src, tmp_path / "fdd_ftc", ignore=shutil.ignore_patterns("__pycache__"))
    first = _probe(tmp_path)
    assert Path(first["file"]).parent == tmp_path / "fdd_ftc"  # the copy, not the installed package
    assert first["misses"] == 1 and first["hits"] == 0
    np.testing.assert_allclose(first["fast"], first["ref"], rtol=1e-13, atol=1e-14)
    second = _probe(tmp_path)
    assert second["hits"] == 1 and second["misses"] == 0  # loaded from the on-disk cache
    assert second["fast"] == first["fast"]

    formulas = tmp_path / "fdd_ftc" / "arm" / "analytic.py"
    text = formulas.read_text()
    assert text.count("inv_det = 1.0 / (") == 1
    formulas.write_text(text.replace("inv_det = 1.0 / (", "inv_det = 0.5 / ("))  # halve every θ̈
    edited = _probe(tmp_path)
    assert edited["misses"] == 1 and edited["hits"] == 0  # recompiled, although plant_rk4.py is unchanged
    np.testing.assert_allclose(edited["fast"], edited["ref"], rtol=1e-13, atol=1e-14)
    assert not np.allclose(edited["fast"], first["fast"], rtol=1e-9, atol=0)


def test_the_stamp_covers_every_kernel_and_formula_module_and_follows_their_content(tmp_path):
    names = {p.relative_to(cache.PACKAGE_DIR).as_posix() for p in cache.kernel_sources()}
    assert {"arm/analytic.py", "kernels/plant_rk4.py", "kernels/ekf_step.py", "control/ntsc.py",
            "control/smc.py"} <= names
    assert "loop.py" not in names and "arm/pinocchio_arm.py" not in names
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "sub" / "f.py").write_text("@formula\ndef f(x):\n    return x\n")
    (pkg / "k.py").write_text("from numba import njit\n")
    (pkg / "other.py").write_text("x = 1\n")
    assert [p.name for p in cache.kernel_sources(pkg)] == ["k.py", "f.py"]


def test_the_locator_applies_to_the_package_kernels_only():
    from numba import njit

    from fdd_ftc.kernels.plant_rk4 import rk4_batch

    assert isinstance(rk4_batch._cache._impl.locator, cache.SourceSetLocator)
    assert rk4_batch._cache._impl.locator.get_source_stamp()[1] == cache.source_stamp()

    def outside(x):  # defined in tests/, outside the package
        return x + 1

    assert not isinstance(njit(cache=True)(outside)._cache._impl.locator, cache.SourceSetLocator)
