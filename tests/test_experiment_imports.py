"""No experiment module imports another (issue 12): shared pieces live in ``experiments/common.py`` or are reached
through the registry. Checked on the source (ast), so a lazy import inside a function counts too."""

import ast
import re
from pathlib import Path

import pytest

EXPERIMENTS = Path(__file__).resolve().parent.parent / "fdd_ftc" / "experiments"
EXPERIMENT_MODULE = re.compile(r"^e\d+_")  # e1_ekf_constant_noise, e6_benchmarks, ...


def experiment_imports(source: str) -> set[str]:
    """Names of sibling experiment modules (``eN_...``) that ``source``, a module of the experiments package, imports."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            # `from .e5_x import a`, `from . import e5_x`, `from fdd_ftc.experiments.e5_x import a`
            parts = (node.module or "").split(".")
            if node.level == 1 or parts[:2] == ["fdd_ftc", "experiments"]:
                inside = parts[2:] if parts[:2] == ["fdd_ftc", "experiments"] else [p for p in parts if p]
                names = inside[:1] if inside else [a.name for a in node.names]
                found |= {n for n in names if EXPERIMENT_MODULE.match(n)}
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[:2] == ["fdd_ftc", "experiments"] and len(parts) > 2 and EXPERIMENT_MODULE.match(parts[2]):
                    found.add(parts[2])
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", "")) == "import_module":
            for arg in node.args:
                if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                    found |= {p for p in arg.value.split(".") if EXPERIMENT_MODULE.match(p)}
    return found


@pytest.mark.parametrize("path", sorted(EXPERIMENTS.glob("*.py")), ids=lambda p: p.name)
def test_no_experiment_module_imports_another(path):
    imported = experiment_imports(path.read_text(encoding="utf-8")) - {path.stem}
    assert not imported, f"{path.name} imports experiment module(s) {sorted(imported)}; move the shared pieces to common.py"


def test_the_scan_sees_every_import_form():
    forms = {
        "from .e5_active_ftc import PROFILES": {"e5_active_ftc"},
        "def f():\n    from . import e5_active_ftc as e5": {"e5_active_ftc"},
        "from fdd_ftc.experiments.e4_smc_vs_ntsc import run": {"e4_smc_vs_ntsc"},
        "import fdd_ftc.experiments.e1_ekf_constant_noise": {"e1_ekf_constant_noise"},
        "importlib.import_module('fdd_ftc.experiments.e2_ekf_varying_noise')": {"e2_ekf_varying_noise"},
        "from .common import E5_PROFILES\nfrom . import registry\nfrom ..estimation import e1": set(),
    }
    for source, expected in forms.items():
        assert experiment_imports(source) == expected, source
