"""The ROC figure (fdd_ftc.estimation.roc.roc_figure, issue 17: survivors of `make mutants`) read through its
matplotlib artists, never its pixels: each estimator's curve is its ROC (FPR, TPR) in its fdd_ftc.style colour,
each operating point a marker at (achieved FAR, TPR) (filled square for the paper's thresholds, filled diamond for
the calibrated ones, open circle and open triangle for the FAR targets), each kind named once in the figure legend
above the panels (labels beside the points overlapped), the chance diagonal, the axes (symlog FAR axis, limits,
labels, one titled panel per actuator, shared TPR axis), the curves' legend and the caption.
"""

import numpy as np
import pytest
from matplotlib.colors import to_rgba

from fdd_ftc import style
from fdd_ftc.estimation.roc import fdd_roc, roc_figure
from fdd_ftc.figures.canvas import DPI, WIDTH_PX

T = np.arange(400) * 0.01
RHO = np.zeros((400, 2))
RHO[150:, 0] = 0.5  # actuator 1 loses half its effectiveness at 1.5 s
RHO[250:, 1] = 0.4  # actuator 2 at 2.5 s
MASKS = dict(startup=0.2, settle=0.1)
FIXED = {"paper": (0.3, 0.28), "calibrated": (0.22, 0.25)}
CAPTION = ("Fault diagnosis without a chosen threshold: ROC of the Eq. 20 residual |ρ̂i| per actuator "
           "(healthy samples after the start-up = negatives, faulty samples = positives); markers (legend "
           "above): the paper's and the calibrated thresholds, and the thresholds at 1 % / 5 % false-alarm "
           "rate.")
# the style module knows "a_aekf"; "my_estimator" is unlisted (style.label is the name itself, a checksum colour)
NAMES = ("a_aekf", "my_estimator")


def _result(name, seed, gain):
    rng = np.random.default_rng(seed)
    rho_hat = RHO[None] * gain + rng.normal(0, 0.12, (3, 400, 2))
    return fdd_roc(T, rho_hat, RHO, name=name, fixed=FIXED, n_boot=10, **MASKS)


@pytest.fixture  # per test, not per module: mutmut runs a mutant against the tests that called it (D34)
def drawn():
    results = [_result(NAMES[0], 1, 0.8), _result(NAMES[1], 2, 0.5)]
    return results, roc_figure(results)


def _layout(ax, results):
    """ax.lines in drawing order: per result its curve then one marker per operating point; the chance line last."""
    lines = list(ax.get_lines())
    assert len(lines) == sum(1 + len(r.points) for r in results) + 1
    out, j = [], 0
    for r in results:
        out.append((r, lines[j], lines[j + 1 : j + 1 + len(r.points)]))
        j += 1 + len(r.points)
    return out, lines[-1]


def test_the_inputs_have_what_the_figure_should_show(drawn):
    results, _ = drawn
    for r in results:
        assert [p.label for p in r.points] == ["FAR 1 %", "FAR 5 %", "paper", "calibrated"]
        for i in range(2):
            assert r.fpr[i].size > 3 and np.isfinite(r.auc[i])
            for p in r.points:  # every marker off the axes' edges, so x and y cannot be mistaken for each other
                assert 0 < p.far[i] < p.tpr[i] < 1
    assert style.mpl_color(NAMES[0]) != style.mpl_color(NAMES[1])


def test_each_curve_is_the_roc_in_the_estimators_colour(drawn):
    results, fig = drawn
    for i, ax in enumerate(fig.axes):
        for r, curve, _ in _layout(ax, results)[0]:
            np.testing.assert_array_equal(curve.get_xdata(), r.fpr[i])
            np.testing.assert_array_equal(curve.get_ydata(), r.tpr[i])
            assert to_rgba(curve.get_color()) == to_rgba(style.mpl_color(r.name))
            assert curve.get_linestyle() == "-" and curve.get_marker() in ("None", None, "")
            assert curve.get_label() == f"{style.label(r.name)} (AUC {r.auc[i]:.3f})"
        # a listed name reads as the other figures write it, an unlisted one as itself
        assert _layout(ax, results)[0][0][1].get_label().startswith("A-AEKF (AUC ")
        assert _layout(ax, results)[0][1][1].get_label() == f"{NAMES[1]} (AUC {results[1].auc[i]:.3f})"


def test_operating_points_are_markers_at_far_and_tpr(drawn):
    results, fig = drawn
    expected_marker = {"FAR 1 %": "o", "FAR 5 %": "^", "paper": "s", "calibrated": "D"}
    for i, ax in enumerate(fig.axes):
        for r, _, markers in _layout(ax, results)[0]:
            color = to_rgba(style.mpl_color(r.name))
            for p, ln in zip(r.points, markers):
                np.testing.assert_array_equal(ln.get_xdata(), [p.far[i]])
                np.testing.assert_array_equal(ln.get_ydata(), [p.tpr[i]])
                assert ln.get_marker() == expected_marker[p.label], p.label
                assert ln.get_linestyle() == "None"
                assert to_rgba(ln.get_color()) == color and to_rgba(ln.get_markeredgecolor()) == color
                face = to_rgba(ln.get_markerfacecolor())
                if p.label.startswith("FAR"):  # FAR targets: open markers
                    assert face[3] == 0.0
                else:  # given thresholds: filled
                    assert face == color
                assert ln.get_markersize() == 6
                assert ln.get_label().startswith("_")  # not in the legend


def test_the_markers_keep_their_size_under_a_users_matplotlib_style():
    import matplotlib

    results = [_result(NAMES[0], 1, 0.8)]
    with matplotlib.rc_context({"lines.markersize": 2.5}):  # a user's style; the figure's own size still holds
        fig = roc_figure(results)
    for ax in fig.axes:
        _, _, markers = _layout(ax, results)[0][0]
        assert [ln.get_markersize() for ln in markers] == [6] * len(results[0].points)
    assert [h.get_markersize() for h in fig.legends[0].legend_handles] == [6] * len(results[0].points)  # legend too


def test_each_kind_of_operating_point_is_named_once_in_the_figure_legend(drawn):
    results, fig = drawn
    assert all(not ax.texts for ax in fig.axes)  # no label beside a point
    (leg,) = fig.legends
    assert [t.get_text() for t in leg.get_texts()] == ["FAR 1 %", "FAR 5 %", "paper", "calibrated"]
    handles = leg.legend_handles
    assert [h.get_marker() for h in handles] == ["o", "^", "s", "D"]
    assert [to_rgba(h.get_markerfacecolor())[3] for h in handles] == [0.0, 0.0, 1.0, 1.0]  # targets open, given filled
    assert all(h.get_linestyle() == "None" and h.get_markersize() == 6 for h in handles)
    assert all(t.get_fontsize() == 7 for t in leg.get_texts()) and leg._ncols == 4
    grey = to_rgba("0.3")  # a kind is a marker, not an estimator: neutral grey, filled in grey where filled
    assert all(to_rgba(h.get_color()) == grey and to_rgba(h.get_markeredgecolor()) == grey for h in handles)
    assert [to_rgba(h.get_markerfacecolor()) for h in handles][2:] == [grey, grey]


def test_the_figure_legend_sits_above_the_panels_centred(drawn):
    """"outside upper center": the legend above every panel's drawn extent (titles included), centred in the
    figure, so it covers no curve or point."""
    _, fig = drawn
    fig.draw_without_rendering()
    renderer = fig._get_renderer()
    (leg,) = fig.legends
    box = leg.get_window_extent(renderer)
    assert box.y0 >= max(ax.get_tightbbox(renderer).y1 for ax in fig.axes)
    assert box.y1 <= fig.bbox.y1
    assert abs(0.5 * (box.x0 + box.x1) - 0.5 * fig.bbox.width) < 1.0


def test_other_operating_points_get_the_next_open_markers():
    from fdd_ftc.estimation.roc import _point_kinds

    pts = [type("P", (), {"label": lab})() for lab in ("FAR 1 %", "paper Th", "FAR 5 %", "FAR 10 %", "calibrated Th")]
    kinds = _point_kinds([type("R", (), {"points": pts})()])
    assert kinds == {"FAR 1 %": ("o", False), "paper Th": ("s", True), "FAR 5 %": ("^", False),
                     "FAR 10 %": ("v", False), "calibrated Th": ("D", True)}


def test_the_chance_diagonal(drawn):
    _, fig = drawn
    for ax in fig.axes:
        chance = [ln for ln in ax.get_lines() if ln.get_label() == "chance"]
        assert len(chance) == 1
        x, y = (np.asarray(v, dtype=float) for v in (chance[0].get_xdata(), chance[0].get_ydata()))
        np.testing.assert_array_equal(y, x)  # TPR = FAR
        assert x[0] == 0.0 and x[-1] == 1.0 and np.all(np.diff(x) > 0)
        assert x[1] <= 1e-4  # starts inside the linear part of the symlog axis ...
        assert np.max(x[2:] / x[1:-1]) < 1.05  # ... and is sampled finely on its log part (a smooth curve there)
        ln = chance[0]
        assert ln.get_linestyle() == ":" and ln.get_linewidth() == 0.8
        assert to_rgba(ln.get_color()) == to_rgba("0.6")


def test_axes_scales_limits_labels_and_titles(drawn):
    _, fig = drawn
    assert len(fig.axes) == 2
    for i, ax in enumerate(fig.axes):
        assert ax.get_subplotspec().get_geometry() == (1, 2, i, i)  # side by side
        assert ax.get_xscale() == "symlog" and ax.xaxis.get_transform().linthresh == 1e-3
        assert ax.get_yscale() == "linear"
        assert ax.get_xlim() == (0.0, 1.0)
        assert ax.get_ylim() == (0.0, 1.02)
        assert ax.get_xlabel() == "false-alarm rate (healthy samples flagged)"
        assert ax.get_title() == f"actuator {i + 1}: |ρ̂{i + 1}| (Eq. 20)"
    a0, a1 = fig.axes
    assert a0.get_ylabel() == "true-positive rate (faulty samples flagged)" and a1.get_ylabel() == ""
    assert a0.get_shared_y_axes().joined(a0, a1)
    assert not a0.get_shared_x_axes().joined(a0, a1)


def test_the_legend_lists_the_curves_and_chance(drawn):
    results, fig = drawn
    for i, ax in enumerate(fig.axes):
        leg = ax.get_legend()
        assert leg is not None
        curves = [ln.get_label() for _, ln, _ in _layout(ax, results)[0]]
        assert [t.get_text() for t in leg.get_texts()] == [*curves, "chance"]
        assert all(t.get_fontsize() == 7 for t in leg.get_texts())
        assert leg._loc == 4  # matplotlib's code of "lower right"


def test_caption_size_and_a_dict_of_results(drawn):
    results, fig = drawn
    assert fig.get_label() == CAPTION
    assert "1 % / 5 %" in CAPTION and [p.label for p in results[0].points][:2] == ["FAR 1 %", "FAR 5 %"]
    np.testing.assert_allclose(fig.get_size_inches() * DPI, (WIDTH_PX, 400))
    fig.draw_without_rendering()  # every artist's settings are valid matplotlib values
    titled = roc_figure({r.name: r for r in results}, title="my caption")
    assert titled.get_label() == "my caption"
    for i, ax in enumerate(titled.axes):
        for r, curve, _ in _layout(ax, results)[0]:
            np.testing.assert_array_equal(curve.get_xdata(), r.fpr[i])
            np.testing.assert_array_equal(curve.get_ydata(), r.tpr[i])
