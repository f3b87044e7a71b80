"""Issue 16: examples/my_contender installs offline into the test environment and its contender appears in E1."""

import importlib
import subprocess
import os
import sys
from importlib import metadata
from pathlib import Path

import pandas as pd
import pytest

from fdd_ftc.contenders import GROUP
from fdd_ftc.experiments import RunContext, run_experiment

TEMPLATE = Path(__file__).resolve().parents[1] / "examples" / "my_contender"


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """pip-install the template (no index, no build isolation: the environment's setuptools builds it) into a
    folder put on sys.path for this module only, so no other test sees its entry point."""
    target = tmp_path_factory.mktemp("site")
    build = tmp_path_factory.mktemp("build")
    src = build / "my_contender"
    subprocess.run(["cp", "-r", str(TEMPLATE), str(src)], check=True)  # build in a copy: the repo stays clean
    out = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--no-index",
                          "--target", str(target), str(src)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    sys.path.insert(0, str(target))
    importlib.invalidate_caches()
    yield target
    sys.path.remove(str(target))
    for name in [m for m in sys.modules if m == "my_contender" or m.startswith("my_contender.")]:
        del sys.modules[name]
    importlib.invalidate_caches()


def test_the_entry_point_is_found(installed):
    eps = [ep for ep in metadata.entry_points(group=GROUP) if ep.name == "my_contender"]
    assert [ep.value for ep in eps] == ["my_contender:make"]
    assert [c.name for c in RunContext().contenders] == ["my_contender"]


def test_the_template_contender_appears_in_e1s_table(installed, tmp_path):
    run_experiment("e1", RunContext(profile="quick", seeds=2, out_dir=tmp_path))  # contenders=None: the installed ones
    t = pd.read_csv(tmp_path / "tables" / "table5_rmse_constant_noise.csv", comment="#")
    mine = t[t["filter"] == "my_contender"]
    assert len(mine) == 8 and set(mine["contender status"]) == {"ran"}
    after = mine[mine["window"].str.startswith("after")].set_index("state")["RMSE mean"]
    assert after["θ1"] < 0.01  # the measured angle: error of the order of the encoder noise (R = 1e-5 per sample)
    assert "my_contender" in (tmp_path / "tables" / "contenders.md").read_text()


def test_the_templates_own_test_passes(installed):
    env_path = str(installed)
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(TEMPLATE / "tests")],
                         capture_output=True, text=True, timeout=600, cwd=str(installed),
                         env={**os.environ, "PYTHONPATH": env_path})
    assert out.returncode == 0, out.stdout[-2000:]
