"""Figures (fdd_ftc.figures): each PNG decodes, has the documented size, is not blank, is at most 300 kB and is
byte-identical when drawn twice; a figure drawn from a known input shows the known curve (line data compared
with an independent computation of what it should be)."""

from __future__ import annotations

import hashlib
import io
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from fdd_ftc import style
from fdd_ftc.control import ComputedTorque
from fdd_ftc.errors import ConfigError
from fdd_ftc.figures import (
    MAX_BYTES, WIDTH_PX, active_ftc, benchmark_convergence, claims_matrix, claims_summary, controller_comparison,
    fault_estimates, png_bytes, save_figure, state_estimates, tuning_convergence,
)
from fdd_ftc.figures import canvas
from fdd_ftc.figures.control import ENVELOPE_BIN
from fdd_ftc.figures.faults import _intervals
from fdd_ftc.figures.optimisation import ERROR_FLOOR
from fdd_ftc.loop import simulate
from fdd_ftc.optim.result import History
from fdd_ftc.scenario import Fault, Scenario
from fdd_ftc.paper_scenarios import constant_noise


# -- inputs ------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sims():
    """Two quickly simulated closed loops (0.6 s, 2 seeds) that differ: nominal and with a fault at 0.3 s."""
    faults = (Fault(actuator=1, magnitude=0.5, start=0.3, kind="step"),)
    sc = Scenario(name="fig", horizon=0.6, noise=constant_noise(1e-6, 1e-6), seeds=(0, 1))
    a = simulate(sc, ComputedTorque(sc.arm))
    b = simulate(sc.with_(faults=faults), ComputedTorque(sc.arm))
    return a, b


def synthetic_estimates(B=3, N=400, offset=(0.01, 0.02, 0.1, 0.2)):
    """Truth sin/cos; filter "ekf" = truth + (−1)^b offset per run, so its ±RMS band is exactly ±offset."""
    t = np.arange(N) * 0.01
    x = np.stack([np.sin(t), np.cos(t), np.cos(t), -np.sin(t)], -1)[None].repeat(B, 0)
    signs = np.array([(-1.0) ** b for b in range(B)])[:, None, None]
    ekf = x + signs * np.asarray(offset)
    a_ekf = x + 0.5 * signs * np.asarray(offset)
    sim = SimpleNamespace(t=t, x=x, seeds=tuple(range(B)))
    return sim, {"ekf": SimpleNamespace(states=ekf), "a_ekf": SimpleNamespace(states=a_ekf)}


def histories(seed=0, runs=4, pop=5, iters=12):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(runs):
        vals = rng.uniform(1, 10, size=(iters + 1) * pop)
        best = np.minimum.accumulate(vals)[pop - 1 :: pop]
        out.append(History(nfev=np.arange(iters + 1) * pop, best=best))
    return out


def all_figures(sims):
    """Every figure function once, from small inputs: {name: Figure}."""
    a, b = sims
    sim, filters = synthetic_estimates()
    t = sim.t
    rho_true = np.zeros((t.size, 2))
    rho_true[t >= 2.0, 0] = 0.7
    rng = np.random.default_rng(1)
    rho_hat = {"aekf": rho_true + rng.normal(0, 0.05, (3, t.size, 2)), "a_aekf": rho_true + rng.normal(0, 0.02, (3, t.size, 2))}
    flags = {k: np.abs(v) > 0.06 for k, v in rho_hat.items()}
    curves = {(f, m): [np.geomspace(100, 1e-3 * (i + 1), 30) for _ in range(3)] for i, m in enumerate(("sbo", "it2fsbo", "de"))
              for f in ("F1", "F9", "F10", "F2", "F5")}
    claims = [("e1", "e1-a", "REPRODUCED"), ("e1", "e1-b", "NOT REPRODUCED"), ("e2", "e2-long-claim-name-here", "NOT JUDGED")]
    matrix = pd.DataFrame([["REPRODUCED", "NOT REPRODUCED"], ["NOT JUDGED", np.nan]], index=["e1-a", "e1-b"], columns=["literal", "b = 0.99"])
    return {
        "estimates": state_estimates(sim, filters, shaded=[(1.0, 2.0, "high noise")]),
        "faults": fault_estimates(t, rho_true, rho_hat, (0.05, 0.06), flags),
        "control": controller_comparison({"smc": a, "ntsc": b}, zoom=(0.2, 0.3)),
        "ftc": active_ftc({"ntsc": a, "ntsc_ftc": b, "smc_ftc": a}),
        "tuning": tuning_convergence({"sbo": histories(0), "it2fsbo": histories(1)}, reference={"untuned": 9.5}),
        "table3": benchmark_convergence(curves, {f: 0.0 for f in ("F1", "F9", "F10", "F2", "F5")}),
        "claims": claims_summary(claims),
        "matrix": claims_matrix(matrix, pd.DataFrame([[1.5, 0.25], ["n/a", np.nan]], index=matrix.index, columns=matrix.columns)),
    }


@pytest.fixture(scope="module")
def figures(sims):
    return all_figures(sims)


# -- every figure ----------------------------------------------------------------------------------------


def test_every_png_decodes_has_its_size_is_not_blank_and_small(figures, tmp_path):
    for name, fig in figures.items():
        path = save_figure(fig, tmp_path / f"{name}.png")
        data = path.read_bytes()
        assert len(data) <= MAX_BYTES, name
        with Image.open(io.BytesIO(data)) as img:
            img.load()
            assert img.size == (WIDTH_PX, round(fig.get_figheight() * canvas.DPI)), name
            assert 150 <= img.size[1] <= 2400, name
            grey = np.asarray(img.convert("L"), dtype=float)
            assert grey.std() > 10.0, f"{name} looks blank"
            assert img.info.get("Description") == fig.get_label() != ""
            assert "Software" not in img.info  # no matplotlib version in the bytes
        assert not list(tmp_path.glob(".*.tmp")), "atomic write left a temporary file"


def test_drawing_twice_gives_identical_bytes(sims, figures):
    again = all_figures(sims)
    for name, fig in figures.items():
        assert png_bytes(fig) == png_bytes(again[name]), name


def test_one_draw_gives_the_bytes_of_matplotlibs_own_savefig(sims):
    """png_bytes draws once and writes the buffer; matplotlib's path (lay out without rendering, then savefig,
    which draws again) must give the same PNG for every figure."""
    ours, theirs = all_figures(sims), all_figures(sims)
    for name, fig in theirs.items():
        meta = {"Software": None, "Description": fig.get_label()}
        fig.draw_without_rendering()
        fig.set_layout_engine("none")
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=canvas.DPI, metadata=meta)
        expected = buf.getvalue()
        assert len(expected) <= MAX_BYTES, name  # the palette path is not what this compares
        assert png_bytes(ours[name]) == expected, name


def test_bytes_do_not_depend_on_the_process(figures):
    """A fresh interpreter with another hash seed draws the same tuning figure, byte for byte."""
    code = (
        "import hashlib, sys; sys.path.insert(0, 'tests'); from test_figures import histories; "
        "from fdd_ftc.figures import tuning_convergence, png_bytes; "
        "print(hashlib.sha256(png_bytes(tuning_convergence({'sbo': histories(0), 'it2fsbo': histories(1)}, "
        "reference={'untuned': 9.5}))).hexdigest())"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={"PYTHONHASHSEED": "123", "PATH": ""},
                          cwd=str(__import__("pathlib").Path(__file__).resolve().parent.parent), timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == hashlib.sha256(png_bytes(figures["tuning"])).hexdigest()


# -- known curves ------------------------------------------------------------------------------------------


def _line(ax, label):
    lines = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert len(lines) == 1, (label, [ln.get_label() for ln in ax.get_lines()])
    return lines[0].get_xdata(), lines[0].get_ydata()


def test_state_estimates_show_the_truth_the_run_and_the_rms_band():
    offset = (0.01, 0.02, 0.1, 0.2)
    sim, filters = synthetic_estimates(offset=offset)
    fig = state_estimates(sim, filters, run=1)
    axes = np.array(fig.axes[:8]).reshape(4, 2)
    for j in range(4):
        tx, ty = _line(axes[j, 0], "true")
        np.testing.assert_array_equal(tx, sim.t)
        np.testing.assert_array_equal(ty, sim.x[0, :, j])
        _, ey = _line(axes[j, 0], "EKF estimate (seed 1)")
        np.testing.assert_array_equal(ey, filters["ekf"].states[1, :, j])
        # every run's error is ±offset: the pointwise RMS over runs is exactly offset
        _, up = _line(axes[j, 1], "EKF ±RMS over 3 runs")
        np.testing.assert_allclose(up, offset[j], rtol=1e-12)
        _, err = _line(axes[j, 1], "EKF error (seed 1)")
        np.testing.assert_allclose(err, -offset[j], rtol=1e-9)


def test_fault_estimates_show_rho_hat_truth_thresholds_and_flag_spans():
    t = np.arange(500) * 0.01
    rho = np.zeros((t.size, 2))
    rho[t >= 2.0, 0] = 0.7
    rho_hat = np.repeat(rho[None], 2, 0) + 0.01
    flags = np.zeros((2, t.size, 2), dtype=bool)
    flags[0, 210:, 0] = True
    fig = fault_estimates(t, rho, {"a_aekf": rho_hat}, (0.05, 0.06), {"a_aekf": flags})
    ax1, ax2, axf1 = fig.axes[0], fig.axes[1], fig.axes[2]
    _, y = _line(ax1, "A-AEKF ρ̂ (seed 0)")
    np.testing.assert_allclose(y, rho_hat[0, :, 0])
    _, y = _line(ax1, "true ρ")
    np.testing.assert_array_equal(y, rho[:, 0])
    levels = sorted(ln.get_ydata()[0] for ln in ax2.get_lines() if ln.get_linestyle() == "--")
    assert levels == [-0.06, 0.06]
    bars = [c for c in axf1.collections if c.__class__.__name__ == "PolyCollection" and len(c.get_paths()) == 1]
    extents = [p.get_extents() for c in bars for p in c.get_paths()]
    assert any(np.isclose(e.x0, t[210]) and np.isclose(e.x1, t[-1]) for e in extents)
    assert _intervals(t, flags[0, :, 0]) == [(t[210], t[-1])]
    assert _intervals(np.arange(6.0), np.array([1, 1, 0, 1, 0, 0], bool)) == [(0.0, 2.0), (3.0, 4.0)]


def test_controller_comparison_envelope_and_zoom_are_the_data(sims):
    a, b = sims
    fig = controller_comparison({"smc": a, "ntsc": b}, zoom=(0.2, 0.3))
    ax_e, ax_z = fig.axes[0], fig.axes[4]
    te, pe = _line(ax_e, "SMC")
    step = int(round(ENVELOPE_BIN / a.scenario.Te))
    expect = [np.abs(a.error[0, s : s + step, 0]).max() for s in range(0, a.t.size, step)]
    np.testing.assert_allclose(pe, expect)
    np.testing.assert_allclose(te, a.t[::step])
    zx, zy = [ln for ln in ax_z.get_lines() if ln.get_color() == style.mpl_color("ntsc")][0].get_data()
    mask = (a.t >= 0.2) & (a.t <= 0.3)
    np.testing.assert_array_equal(zx, a.t[mask])
    np.testing.assert_array_equal(zy, b.u_applied[0, mask, 0])
    with pytest.raises(ConfigError, match="zoom"):
        controller_comparison({"smc": a}, zoom=(0.5, 5.0))


def test_active_ftc_torques_and_fault_marks(sims):
    a, b = sims
    fig = active_ftc({"ntsc": a, "ntsc_ftc": b})
    ax_u = fig.axes[2]  # row 1 (first variant), joint 1
    x, y = [ln for ln in ax_u.get_lines() if ln.get_color() == style.mpl_color("ntsc")][0].get_data()
    np.testing.assert_array_equal(y, a.u_applied[0, :, 0])
    onsets = [ln.get_xdata()[0] for ln in fig.axes[0].get_lines() if ln.get_linestyle() == "--"]
    assert onsets == []  # the first result (nominal) has no faults: nothing is marked
    fig = active_ftc({"ntsc_ftc": b, "ntsc": a})
    onsets = [ln.get_xdata()[0] for ln in fig.axes[0].get_lines() if ln.get_linestyle() == "--"]
    assert onsets == [0.3]


def test_tuning_convergence_is_the_median_and_quartiles_of_the_runs():
    runs = histories(3)
    fig = tuning_convergence({"it2fsbo": runs})
    x, y = _line(fig.axes[0], "IT2FSBO median")
    best = np.stack([h.best for h in runs])
    np.testing.assert_array_equal(x, runs[0].nfev)
    np.testing.assert_allclose(y, np.median(best, axis=0))
    band = fig.axes[0].collections[0].get_paths()[0].vertices[:, 1]
    assert np.isclose(band.max(), np.percentile(best, 75, axis=0).max())
    assert np.isclose(band.min(), np.percentile(best, 25, axis=0).min())
    short = [History(nfev=np.arange(3) * 5, best=np.array([3.0, 2.0, 1.0])), runs[0]]
    with pytest.raises(ConfigError, match="grid"):
        tuning_convergence({"sbo": [History(nfev=np.array([0, 7, 9]), best=np.ones(3)), runs[0]]})
    tuning_convergence({"sbo": short})  # a shorter run on the same grid is held at its final value


def test_benchmark_convergence_plots_median_error_above_the_floor():
    a = np.array([10.0, 5.0, 1.0, 1.0])
    b = np.array([12.0, 3.0, 2.0])  # stopped early: held at 2.0
    fig = benchmark_convergence({("F1", "de"): [a, b, a]}, {"F1": 1.0}, evals_per_iteration=50)
    x, y = _line(fig.axes[0], "DE")
    med = np.median(np.stack([a, [12.0, 3.0, 2.0, 2.0], a]), axis=0)
    np.testing.assert_allclose(y, np.maximum(med - 1.0, ERROR_FLOOR))
    np.testing.assert_array_equal(x, np.arange(4) * 50)
    with pytest.raises(ConfigError, match="f_min"):
        benchmark_convergence({("F1", "de"): [a]}, {})


def test_claims_grids_colour_each_cell_by_its_verdict():
    claims = [("e1", "e1-a", "REPRODUCED"), ("e1", "e1-b", "NOT REPRODUCED"), ("e3", "e3-x", "NOT JUDGED")]
    fig = claims_summary(claims)
    cells = [p for p in fig.axes[0].patches]
    want = [style.VERDICT_COLORS[v] for _, _, v in claims]
    got = [tuple(int(round(255 * c)) for c in p.get_facecolor()[:3]) for p in cells]
    assert got == want
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert texts == ["✓ a", "✗ b", "– x"]
    with pytest.raises(ConfigError, match="verdict"):
        claims_summary([("e1", "e1-a", "maybe")])
    frame = pd.DataFrame([["REPRODUCED", np.nan]], index=["c1"], columns=["literal", "other"])
    fig = claims_matrix(frame)
    assert len(fig.axes[0].patches) == 1  # the NaN cell is blank
    with pytest.raises(ConfigError, match="numbers"):
        claims_matrix(frame, pd.DataFrame([[1.0]]))


# -- helpers ----------------------------------------------------------------------------------------------


def test_decimate_keeps_every_bins_extremes():
    rng = np.random.default_rng(0)
    t = np.arange(10_001) * 1e-3
    y = np.sin(50 * t) + rng.normal(0, 0.3, t.size)
    td, yd = canvas.decimate(t, y, max_points=1000)
    assert yd.size == 1000 and td.size == 1000
    assert yd.max() == y.max() and yd.min() == y.min()
    edges = np.linspace(0, t.size, 501).astype(int)
    np.testing.assert_array_equal(yd[1::2], [y[a:b].max() for a, b in zip(edges[:-1], edges[1:])])
    short_t, short_y = canvas.decimate(t[:50], y[:50])
    np.testing.assert_array_equal(short_y, y[:50])
    tb, lo, hi = canvas.decimate_band(t, -np.full(t.size, 2.0), np.full(t.size, 2.0), 100, rms=True)
    np.testing.assert_allclose(hi, 2.0) and np.testing.assert_allclose(lo, -2.0)


def test_save_figure_requantises_then_refuses_a_too_large_png(figures, tmp_path, monkeypatch):
    raw = png_bytes(figures["estimates"])
    monkeypatch.setattr(canvas, "MAX_BYTES", len(raw) - 1)  # just too big: the palette PNG is used
    path = save_figure(figures["estimates"], tmp_path / "pal.png")
    with Image.open(path) as img:
        assert img.mode == "P" and img.size[0] == WIDTH_PX
        assert img.info["Description"] == figures["estimates"].get_label()
    assert path.stat().st_size < len(raw)
    monkeypatch.setattr(canvas, "MAX_BYTES", 1000)
    with pytest.raises(ConfigError, match="limit"):
        save_figure(figures["estimates"], tmp_path / "big.png")
    assert not (tmp_path / "big.png").exists()
    with pytest.raises(ConfigError, match="png"):
        save_figure(figures["tuning"], tmp_path / "fig.jpg")


def test_bad_inputs_are_named():
    sim, filters = synthetic_estimates()
    with pytest.raises(ConfigError, match="filters"):
        state_estimates(sim, {"ekf": SimpleNamespace(states=np.zeros((1, 3, 4)))})
    with pytest.raises(ConfigError, match="run"):
        state_estimates(sim, filters, run=7)
    with pytest.raises(ConfigError, match="rho_true"):
        fault_estimates(sim.t, np.zeros((3, 2)), {"aekf": np.zeros((1, sim.t.size, 2))}, (0.05, 0.06))
    with pytest.raises(ConfigError, match="thresholds"):
        fault_estimates(sim.t, np.zeros((sim.t.size, 2)), {"aekf": np.zeros((1, sim.t.size, 2))}, (0.05,))
