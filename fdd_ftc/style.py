"""One colour and one label per method, shared by the static figures (`fdd_ftc.figures`) and the Rerun
recordings (`fdd_ftc.recording`), so EKF is the same orange-red in Fig. 4, in Table 5's page and in
``e1.rrd``.

Names are SPEC §6's (filters ``ekf`` ..., controllers ``smc`` ..., optimisers ``sbo`` ...), E5's variant
names and a few roles (``truth``, ``reference``, ``threshold``, ...). Colours come from the Okabe-Ito and
Paul Tol palettes (distinguishable with the common colour-vision deficiencies); within any one figure the
names shown have distinct colours. A name that is not listed gets a colour from the same palette picked by
a checksum of the name (stable across runs and machines) and is shown as written.

Decision (SPEC is silent): the proposed adaptive filters are blue/green and the non-adaptive baselines warm
(vermillion, purple); NTSC is blue and SMC orange (as the first recordings had it); the E5 variant that is the
paper's scheme (``ntsc_ftc``: NTSC-FTC + A-AEKF) shares the A-AEKF's green.

Quantity labels carry units: plain Unicode for Rerun view titles and markdown (``θ̇1 [rad/s]``), matplotlib
mathtext for figures (``$\\dot\\theta_1$ [rad/s]``), because combining dots do not render reliably in plots.
"""

from __future__ import annotations

import re
import zlib
from dataclasses import dataclass

RGB = tuple[int, int, int]

# -- palettes ---------------------------------------------------------------------------------------------
BLACK: RGB = (0, 0, 0)
GREY: RGB = (120, 120, 120)
LIGHT_GREY: RGB = (175, 175, 175)
ORANGE: RGB = (230, 159, 0)
SKY_BLUE: RGB = (86, 180, 233)
BLUISH_GREEN: RGB = (0, 158, 115)
BLUE: RGB = (0, 114, 178)
VERMILLION: RGB = (213, 94, 0)
REDDISH_PURPLE: RGB = (204, 121, 167)
TEAL: RGB = (68, 170, 153)
OLIVE: RGB = (153, 153, 51)
WINE: RGB = (136, 34, 85)
PURPLE: RGB = (170, 68, 153)
INDIGO: RGB = (51, 34, 136)
FALLBACK_PALETTE: tuple[RGB, ...] = (TEAL, OLIVE, WINE, PURPLE, INDIGO, SKY_BLUE, REDDISH_PURPLE, ORANGE)


@dataclass(frozen=True)
class MethodStyle:
    label: str  # what a legend shows
    color: RGB
    dashed: bool = False  # reference lines (thresholds, the ideal variant) are dashed in figures


STYLES: dict[str, MethodStyle] = {
    # roles
    "truth": MethodStyle("true", BLACK),
    "true": MethodStyle("true", BLACK),
    "reference": MethodStyle("reference θd", GREY, dashed=True),
    "measurement": MethodStyle("measurement", LIGHT_GREY),
    "threshold": MethodStyle("threshold Th", GREY, dashed=True),
    "u_ref": MethodStyle("exact-tracking torque", GREY, dashed=True),
    # filters (SPEC §6)
    "ekf": MethodStyle("EKF", VERMILLION),
    "a_ekf": MethodStyle("A-EKF", BLUE),
    "aekf": MethodStyle("AEKF", REDDISH_PURPLE),
    "a_aekf": MethodStyle("A-AEKF", BLUISH_GREEN),
    # controllers (SPEC §6) and E4's extra law
    "computed_torque": MethodStyle("computed torque", GREY),
    "smc": MethodStyle("SMC", ORANGE),
    "ntsc": MethodStyle("NTSC", BLUE),
    "ntsc_printed": MethodStyle("NTSC, printed Eq. 25 (D14)", PURPLE),
    "smc_ftc": MethodStyle("SMC-FTC", VERMILLION),
    "ntsc_ftc": MethodStyle("NTSC-FTC + A-AEKF (paper)", BLUISH_GREEN),
    # E5 variants (fdd_ftc.experiments.e5_active_ftc.VARIANTS)
    "ntsc_true": MethodStyle("NTSC, no FTC, true state", SKY_BLUE),
    "ntsc_ftc_ideal": MethodStyle("NTSC-FTC, ideal FDD and state", BLACK, dashed=True),
    "ntsc_ftc_true_rho": MethodStyle("NTSC-FTC, A-AEKF state, true ρ", TEAL),
    "ntsc_ftc_aekf": MethodStyle("NTSC-FTC + AEKF", REDDISH_PURPLE),
    "ntsc_ftc_fdd_a_aekf": MethodStyle("NTSC-FTC, true state, A-AEKF ρ̂", OLIVE),
    "ntsc_ftc_fdd_aekf": MethodStyle("NTSC-FTC, true state, AEKF ρ̂", WINE),
    # optimisers (SPEC §6)
    "it2fsbo": MethodStyle("IT2FSBO", BLUE),
    "sbo": MethodStyle("SBO", ORANGE),
    "ga": MethodStyle("GA", REDDISH_PURPLE),
    "pso": MethodStyle("PSO", BLUISH_GREEN),
    "de": MethodStyle("DE", VERMILLION),
}

# verdicts of the claims (fdd_ftc.report_page); the grid cells also carry a symbol, so colour is not the only cue
VERDICTS = ("REPRODUCED", "NOT REPRODUCED", "NOT JUDGED")
VERDICT_COLORS: dict[str, RGB] = {"REPRODUCED": (127, 191, 123), "NOT REPRODUCED": (239, 138, 98), "NOT JUDGED": (210, 210, 210)}
VERDICT_SYMBOLS = {"REPRODUCED": "✓", "NOT REPRODUCED": "✗", "NOT JUDGED": "–"}


def method_style(name: str) -> MethodStyle:
    """The style of ``name``; an unknown name gets a stable palette colour and its own name as label."""
    if name in STYLES:
        return STYLES[name]
    return MethodStyle(name, FALLBACK_PALETTE[zlib.crc32(name.encode("utf-8")) % len(FALLBACK_PALETTE)])


def color(name: str) -> RGB:
    """RGB 0-255 of ``name`` (Rerun's colour format)."""
    return method_style(name).color


def mpl_color(name: str) -> str:
    """``#rrggbb`` of ``name`` (matplotlib's colour format)."""
    return hex_color(color(name))


def hex_color(rgb: RGB) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def viewer_color(name: str) -> RGB:
    """The colour of ``name`` in a Rerun viewer: as :func:`color`, except that black (the truth, the ideal
    variant) becomes near-white, because the viewer's plots have a dark background."""
    c = color(name)
    return VIEWER_SWAP.get(c, c)


VIEWER_SWAP: dict[RGB, RGB] = {BLACK: (235, 235, 235)}


def label(name: str) -> str:
    return method_style(name).label


def lighter(rgb: RGB, amount: float = 0.55) -> RGB:
    """``rgb`` mixed with white (``amount`` = share of white): the band edges of a Monte Carlo series."""
    return tuple(int(round(c + (255 - c) * amount)) for c in rgb)  # type: ignore[return-value]


# -- quantities: unicode (Rerun, markdown) and mathtext (matplotlib) with units -----------------------------
_QUANTITIES: dict[str, tuple[str, str, str]] = {
    # stem: (unicode symbol, mathtext symbol, unit)
    "theta": ("θ", r"\theta", "rad"),
    "dtheta": ("θ̇", r"\dot{\theta}", "rad/s"),
    "e": ("e", "e", "rad"),
    "u": ("u", "u", "N m"),
    "rho": ("ρ", r"\rho", "-"),
    "rho_hat": ("ρ̂", r"\hat{\rho}", "-"),
    "rho_used": ("ρ̃", r"\tilde{\rho}", "-"),
    "psi": ("ψ", r"\psi", "rad/s"),
    "s": ("s", "s", "rad/s"),
    "y": ("y", "y", "rad"),
    "flag": ("g_ρ", r"g_{\rho}", "-"),
}
_LEAF = re.compile(r"^([a-z_]+?)(\d)$")


def quantity(leaf: str, *, tex: bool = False, unit: bool = True) -> str:
    """Label of an entity leaf or state name: ``theta1`` -> ``θ1 [rad]`` (``tex``: ``$\\theta_1$ [rad]``).

    An unknown leaf is returned as written.
    """
    m = _LEAF.match(leaf)
    if not m or m.group(1) not in _QUANTITIES:
        return leaf
    uni, mt, u = _QUANTITIES[m.group(1)]
    idx = m.group(2)
    sym = f"${mt}_{idx}$" if tex else f"{uni}{idx}"
    return f"{sym} [{u}]" if unit else sym


# -- recordings: a series style from its entity path (SPEC §6 paths name what they hold) --------------------
_QUALIFIERS = {
    "error": "error", "innovation": "innovation", "q_hat": "Q̂", "r_hat": "R̂", "p": "P", "guard_count": "guard uses",
    "Q": "Q", "R": "R", "band": "",
}
_LEAVES = {"best": "best", "median_best": "median", "log10_error": "log10 error", "r": "R̂", "q": "Q̂"}
_SUFFIXES = {"_calibrated": " calibrated"}


@dataclass(frozen=True)
class SeriesStyle:
    name: str
    color: RGB
    width: float = 1.5


def series_style(entity: str) -> SeriesStyle:
    """Legend name and (viewer) colour of a scalar series from its entity path.

    The method is the first path part that names one (``ekf/error/theta1`` -> EKF; ``fdd/true/rho1`` -> true;
    ``fdd/a_aekf_calibrated/flag1`` -> A-AEKF (calibrated Th)); the leaf gives the quantity (``θ1``), a known
    middle part a qualifier (``error``, ``Q̂``). The leaf ``seed<k>`` and a ``seeds/seed<k>/`` prefix name a
    Monte Carlo run. Paths with no known method keep their leaf as name and get a stable palette colour.
    """
    parts = [p for p in entity.strip("/").split("/") if p]
    if not parts:
        return SeriesStyle(entity, FALLBACK_PALETTE[0])
    run = ""
    if len(parts) >= 3 and parts[0] == "seeds" and parts[1].startswith("seed"):
        run, parts = f" ({parts[1][:4]} {parts[1][4:]})", parts[2:]
    leaf = parts[-1]
    methods = []  # (name, suffix) of every path part before the leaf that names a method
    for p in parts[:-1]:
        base, suffix = p, ""
        for s, text in _SUFFIXES.items():
            if p.endswith(s) and p[: -len(s)] in STYLES:
                base, suffix = p[: -len(s)], text
        if base in STYLES:
            methods.append((base, suffix))
    qualifier = " ".join(_QUALIFIERS[p] for p in parts[:-1] if p in _QUALIFIERS and _QUALIFIERS[p])
    seed = re.fullmatch(r"seed(\d+)", leaf)
    what = f"seed {seed.group(1)}" if seed else _LEAVES.get(leaf, quantity(leaf, unit=False))
    if not methods:
        return SeriesStyle(" ".join(x for x in (qualifier, what) if x) + run, viewer_color(entity))
    words = [label(m) + s for m, s in methods[:1]] + [f"({label(m) + s})" for m, s in methods[1:]]
    width = 2.0 if methods[0][0] in ("truth", "true") else 1.5
    name = " ".join(x for x in (*words, qualifier, what) if x) + run
    return SeriesStyle(name, viewer_color(methods[0][0]), width)
