"""What `reproduce --profile quick` writes for a reader (issue 11): every figure the experiments promise,
each a decodable, non-blank PNG of at most 300 kB, byte-identical on a second run; the report page whose
every link points to a file that exists; recordings whose series are named and coloured, with Monte Carlo
bands, events and the runs asked for by --log-seeds."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from fdd_ftc import style
from fdd_ftc.errors import ConfigError
from fdd_ftc.experiments import RunContext, run_experiment
from fdd_ftc.figures import MAX_BYTES, WIDTH_PX
from fdd_ftc.recording import flag_changes, logged_runs, recorded_entities, recorded_styles, run_prefix
from fdd_ftc.report_page import claim_rows

# what each experiment promises to draw (module docstrings / fdd_ftc.figures table); the page shows them all
PROMISED = {
    "e1": ["e1_fig4_states"], "e2": ["e2_fig5_states"], "e3": ["e3_fdd_roc", "e3_fig6_fault_estimates"],
    "e4": ["e4_faults_smc_vs_ntsc", "e4_nominal_smc_vs_ntsc"], "e5": ["e5_active_ftc"],
    "e6": ["e6_table3_convergence"], "e7": ["e7_fig3_tuning_convergence"], "e8": ["e8_ur5"],
}
CHEAP = ("e2", "e7")  # drawn a second time for the byte comparison


def _run(out: Path, ids, log_seeds: int = 1) -> dict:
    ctx = RunContext(profile="quick", seeds=2, out_dir=out, log_seeds=log_seeds)
    results = {}
    for eid in ids:
        results[eid] = run_experiment(eid, ctx)[0]
    return results


@pytest.fixture(scope="module")
def quick_all(quick_reproduction):
    """The shared quick run with 2 logged seeds (tests/conftest.py) and each experiment's claims file."""
    claims = {f.stem: json.loads(f.read_text()) for f in sorted((quick_reproduction / "claims").glob("*.json"))}
    return quick_reproduction, claims


def test_every_promised_figure_is_written_decodes_is_small_and_not_blank(quick_all):
    out, _ = quick_all
    written = sorted(p.stem for p in (out / "figures").glob("*.png"))
    assert written == sorted([n for ns in PROMISED.values() for n in ns] + ["claims_summary"])
    for png in (out / "figures").glob("*.png"):
        data = png.read_bytes()
        assert len(data) <= MAX_BYTES, png.name
        with Image.open(io.BytesIO(data)) as img:
            img.load()
            assert img.size[0] == WIDTH_PX, png.name
            assert np.asarray(img.convert("L"), dtype=float).std() > 10.0, f"{png.name} looks blank"
            assert img.info.get("Description"), f"{png.name} has no caption"
    assert not list((out / "figures").glob(".*")), "a temporary file was left behind"


def test_each_experiment_returns_the_figures_it_promises(tmp_path):
    """In process, as a library caller gets them: the result's figures are the experiment's promised ones."""
    for eid in CHEAP:
        assert sorted(_run(tmp_path, [eid])[eid].figures) == sorted(PROMISED[eid]), eid


def test_a_second_run_gives_identical_figure_bytes(quick_all, tmp_path):
    out, _ = quick_all
    _run(tmp_path, CHEAP)
    for eid in CHEAP:
        for name in PROMISED[eid]:
            assert (tmp_path / "figures" / f"{name}.png").read_bytes() == (out / "figures" / f"{name}.png").read_bytes(), name


def test_report_page_links_exist_and_show_every_figure_and_claim(quick_all):
    out, claims = quick_all
    page = out / "README.md"
    text = page.read_text(encoding="utf-8")
    links = re.findall(r"\]\(([^)#]+)\)", text)
    assert links, "the page links nothing"
    for link in links:
        assert (out / link).is_file(), link
    for png in (out / "figures").glob("*.png"):
        assert f"(figures/{png.name})" in text, png.name
    rows = claim_rows(out)
    assert len(rows) == sum(len(c["claims"]) for c in claims.values())
    n_rep = sum(v == "REPRODUCED" for _, _, v in rows)
    assert f"**Claims:** {n_rep} of {len(rows)} reproduced" in text
    for eid, cid, verdict in rows:
        assert re.search(rf"\| {re.escape(cid)} \|.*\| {style.VERDICT_SYMBOLS[verdict]} \*\*{verdict}\*\* \|", text), cid
    # in experiment order, each section under its anchor
    positions = [text.index(f'<a id="{e}"></a>') for e in sorted(PROMISED)]
    assert positions == sorted(positions)


def test_recordings_name_and_colour_their_series_with_bands_events_and_more_seeds(quick_all):
    out, claims = quick_all
    styles = recorded_styles(out / "rrd/e1.rrd")
    seed1 = claims["e1"]["provenance"]["seeds"][1]
    assert styles["ekf/error/theta1"] == {"kind": "lines", "names": ["EKF error θ1"], "colors": [style.viewer_color("ekf")]}
    assert styles[f"seeds/seed{seed1}/a_ekf/estimate/dtheta2"]["names"] == [f"A-EKF θ̇2 (seed {seed1})"]  # estimate: the default qualifier
    band = styles["bands/a_ekf/error/theta1"]
    assert band["names"] == ["A-EKF −RMS (2 runs)", "A-EKF +RMS (2 runs)"]
    entities = recorded_entities(out / "rrd/e1.rrd")
    unstyled = [e for e in entities if e.split("/")[-1] in ("theta1", "dtheta2", "y1") and e not in styles]
    assert not unstyled, unstyled[:5]
    e3 = recorded_styles(out / "rrd/e3.rrd")
    assert e3["fdd/true/rho1_onset"]["kind"] == "points"
    assert e3["bands/a_aekf/rho1"]["names"][1] == "A-AEKF mean (2 runs)"
    assert "events/flags" in recorded_entities(out / "rrd/e3.rrd")
    for rrd in ("e4", "e5"):
        assert any(e.startswith("seeds/seed") for e in recorded_entities(out / f"rrd/{rrd}.rrd")), rrd


def test_logged_runs_and_flag_changes():
    assert logged_runs([4, 5, 6], 2) == [(0, 4, ""), (1, 5, "seeds/seed5/")]
    assert logged_runs([4, 5], 9) == [(0, 4, ""), (1, 5, "seeds/seed5/")]  # more than the batch: the whole batch
    assert run_prefix(0, 3) == ""
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ConfigError, match="log_seeds"):
            logged_runs([0, 1], bad)
    with pytest.raises(ConfigError, match="log_seeds"):
        RunContext(log_seeds=0)
    f = np.array([[1, 0], [1, 0], [0, 1], [1, 1], [0, 0]], dtype=bool)
    assert flag_changes(f) == [(0, 0, True), (2, 0, False), (2, 1, True), (3, 0, True), (4, 0, False), (4, 1, False)]
    # changes re-applied from the start give back the flags
    rebuilt = np.zeros_like(f)
    for k, i, up in flag_changes(f):
        rebuilt[k:, i] = up
    np.testing.assert_array_equal(rebuilt, f)
