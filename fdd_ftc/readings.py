"""The paper's ambiguities as named axes and options (SPEC §7, D25-D28).

Where the paper admits more than one defensible reading, SPEC fixes one: the *literal* reading, the default
and the headline of every table. Every other reading is a named option of an axis here, with the text or
decision it comes from. A :class:`Reading` picks one option per axis (unnamed axes stay literal) and turns
into the settings the blocks take: filter settings (guard, trigger, Q̂ shape, b, Q̂0/R̂0), NTSC gains
(exponent variant, ε, φ), the decision thresholds, the SBO mutation, the library of the GA/PSO baselines.

    fdd-ftc reproduce e1 --reading guard=forgetting_abs,q_shape=velocity

The readings study (``fdd_ftc.experiments.readings_study``) re-judges every claim under each option of each
axis that can affect it. No reading is ever chosen by the verdict it gives.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType

from .errors import ConfigError


@dataclass(frozen=True)
class Option:
    """One reading of an ambiguous point: what it sets and where it comes from."""

    name: str
    source: str  # the paper's words or the SPEC decision behind it
    settings: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    literal: bool = False  # the SPEC's reading: the default and the headline of every table


@dataclass(frozen=True)
class Axis:
    name: str
    question: str  # what the paper leaves open
    target: str  # which settings the options feed: "filter", "ntsc", "thresholds", "sbo", "baselines"
    options: tuple[Option, ...]
    affects: tuple[str, ...]  # experiments whose claims an option can change

    @property
    def literal(self) -> Option:
        return next(o for o in self.options if o.literal)

    def option(self, name: str) -> Option:
        for o in self.options:
            if o.name == name:
                return o
        raise ConfigError(f"reading {self.name}", name, f"unknown option; allowed: {', '.join(o.name for o in self.options)}")


def _opt(name, source, literal=False, **settings) -> Option:
    return Option(name, source, MappingProxyType(settings), literal)


FILTER_EXPERIMENTS = ("e1", "e2", "e3", "e5")

AXES: tuple[Axis, ...] = (
    Axis("guard", "what replaces an Algorithm 2 noise update that is not positive definite (Eq. 15)", "filter", (
        _opt("printed", "Eq. 15 as printed: R̂ = R̂ + Γ H P⁻ Hᵀ, Q̂ = Q̂ + Γ F P Fᵀ (no forgetting, accumulates); D26", True,
             guard="printed"),
        _opt("biased", "the biased Sage-Husa estimate (1 − Γ) X̂ + Γ ξξᵀ (resp. K ξξᵀ Kᵀ), a common PD-preserving fallback; D26",
             guard="biased"),
        _opt("forgetting_abs", "keep the forgetting, magnitudes of the diagonal: (1 − Γ) X̂ + Γ diag(|diag U|); the paper justifies "
             "Eq. 15 only as a way to avoid negative values; D26", guard="forgetting_abs"),
        _opt("forgetting_max", "keep the forgetting, diagonal floored: (1 − Γ) X̂ + Γ diag(max(diag U, floor)); D26",
             guard="forgetting_max"),
        _opt("eig_clip", "the Algorithm 2 update projected onto the nearest positive-definite matrix (eigenvalues clipped); D26",
             guard="eig_clip"),
    ), FILTER_EXPERIMENTS),
    Axis("guard_trigger", "when the Eq. 15 guard acts", "filter", (
        _opt("not_pd", "the update is not positive definite (SPEC §2)", True, guard_trigger="not_pd"),
        _opt("neg_diag", "a diagonal entry of the update is negative (the paper's 'negative values'); D26", guard_trigger="neg_diag"),
    ), FILTER_EXPERIMENTS),
    Axis("q_shape", "the shape of the adapted Q̂", "filter", (
        _opt("full", "full-state Q̂ (4x4, 6x6 augmented), SPEC §2", True, q_shape="full"),
        _opt("diagonal", "only the diagonal of Q̂ adapted; D25", q_shape="diagonal"),
        _opt("velocity", "the paper writes Q̂ = 10⁻²⁰ I₂ₓ₂ (Sec. III-B): Q̂ acts on the velocity states (and on ρ when "
             "augmented), the rest kept at its initial value; D25", q_shape="velocity"),
    ), FILTER_EXPERIMENTS),
    Axis("b", "the forgetting factor b of Γ_k = (1 − b)/(1 − b^k) (the paper's ρ, no value given)", "filter", (
        _opt("0.999", "D11 default", True, b=0.999),
        _opt("0.995", "D26", b=0.995), _opt("0.99", "D26", b=0.99), _opt("0.98", "D26", b=0.98), _opt("0.95", "D26", b=0.95),
    ), FILTER_EXPERIMENTS),
    Axis("noise0", "the filters' initial (assumed) Q̂0 = R̂0", "filter", (
        _opt("1e-20", "Sec. III-B: Q̂ = R̂ = 10⁻²⁰ I", True, Q0=1e-20, R0=1e-20),
        _opt("1e-6", "a less extreme initial guess; D26", Q0=1e-6, R0=1e-6),
    ), FILTER_EXPERIMENTS),
    Axis("ntsc_exponent", "the exponent of |ė| in the NTSC law (Eqs. 25, 29)", "ntsc", (
        _opt("derived", "1 − p/q, what Eq. 24 gives; D14", True, variant="derived"),
        _opt("printed", "1 − q/p as printed in Eqs. 25 and 29; D14", variant="printed"),
    ), ("e4", "e5")),
    Axis("ntsc_eps", "the regularisation ε of (|ė| + ε)^(1 − p/q) (D14: it bounds the gain near ė = 0)", "ntsc", (
        _opt("1e-3", "D14 default", True, eps=1e-3),
        _opt("1e-5", "SPEC §7: a smaller ε, a larger gain near ė = 0", eps=1e-5),
    ), ("e4", "e5")),
    Axis("ntsc_phi", "the width φ of the robustness term dm tanh(ψ/φ) (D15)", "ntsc", (
        _opt("0.01", "D15 default", True, phi=0.01),
        _opt("0.001", "SPEC §7: a sharper switch", phi=0.001),
        _opt("0.1", "SPEC §7: a smoother switch", phi=0.1),
    ), ("e4", "e5")),
    Axis("thresholds", "the decision thresholds of Eq. 20", "thresholds", (
        _opt("paper", "Th = (0.05, 0.06), 'by trial and error' (Sec. III-B)", True, thresholds="paper"),
        _opt("calibrated", "from fault-free runs with a margin (Sec. II-D step 4; D12)", thresholds="calibrated"),
    ), ("e3", "e5")),
    Axis("sbo_mutation", "how the SBO mutation (step 5) changes a coordinate", "sbo", (
        _opt("additive", "N(0, σ²) added to the updated coordinate: a reading of the paper's text; D28", True, mutation="additive"),
        _opt("replace", "the coordinate replaced by the old position plus σ·N(0, 1): Moosavi & Bardsiri's code, mealpy; D28",
             mutation="replace"),
    ), ("e6", "e7")),
    Axis("baselines", "which maintained library implements the GA and PSO baselines (D20, D27)", "baselines", (
        _opt("mealpy", "mealpy 3 GA.BaseGA, PSO.OriginalPSO with their defaults", True, library="mealpy"),
        _opt("pymoo", "pymoo 0.6 GA, PSO with their defaults, vectorised evaluation", library="pymoo"),
    ), ("e6",)),
)
AXIS_BY_NAME = {a.name: a for a in AXES}


@dataclass(frozen=True)
class Reading:
    """One option per named axis; every other axis keeps its literal option."""

    choices: tuple[tuple[str, str], ...] = ()  # ((axis, option), ...) in axis order

    def __post_init__(self) -> None:
        seen = {}
        for axis, option in self.choices:
            if axis not in AXIS_BY_NAME:
                raise ConfigError("reading", axis, f"unknown axis; allowed: {', '.join(AXIS_BY_NAME)}")
            if axis in seen:
                raise ConfigError(f"reading {axis}", option, "names the axis twice")
            AXIS_BY_NAME[axis].option(option)  # validates
            seen[axis] = option
        # canonical: axis order, literal choices dropped, so equal readings compare equal
        canon = tuple((a.name, seen[a.name]) for a in AXES if a.name in seen and seen[a.name] != a.literal.name)
        object.__setattr__(self, "choices", canon)

    @classmethod
    def parse(cls, text: str | None) -> "Reading":
        """``"guard=forgetting_abs,b=0.99"`` -> Reading; ``None``, ``""`` or ``"literal"`` -> the literal reading."""
        if text is None or text.strip() in ("", "literal"):
            return cls()
        pairs = []
        for part in text.split(","):
            axis, sep, option = part.strip().partition("=")
            if not sep or not axis or not option:
                raise ConfigError("--reading", text, "must be axis=option[,axis=option...], e.g. guard=forgetting_abs,b=0.99")
            pairs.append((axis.strip(), option.strip()))
        return cls(tuple(pairs))

    @property
    def literal(self) -> bool:
        return not self.choices

    @property
    def label(self) -> str:
        """``"literal"`` or ``"guard=forgetting_abs,b=0.99"`` (the form ``parse`` reads back)."""
        return "literal" if self.literal else ",".join(f"{a}={o}" for a, o in self.choices)

    def option(self, axis: str) -> Option:
        chosen = dict(self.choices)
        ax = AXIS_BY_NAME[axis]
        return ax.option(chosen[axis]) if axis in chosen else ax.literal

    def settings(self, target: str) -> dict:
        """The merged settings of every axis feeding ``target``, literal options included (the full reading)."""
        out = {}
        for ax in AXES:
            if ax.target == target:
                out.update(self.option(ax.name).settings)
        return out

    def overrides(self, target: str) -> dict:
        """Only the settings this reading changes from the literal one, for ``target``: what an experiment
        passes on top of its own (literal) set-up, so the literal reading passes nothing."""
        out = {}
        for axis, _ in self.choices:
            if AXIS_BY_NAME[axis].target == target:
                out.update(self.option(axis).settings)
        return out

    def affects(self, experiment: str) -> bool:
        return any(experiment in AXIS_BY_NAME[a].affects for a, _ in self.choices)


LITERAL = Reading()


def one_at_a_time(experiment: str | None = None) -> list[Reading]:
    """Every non-literal option of every axis, one axis at a time (only axes affecting ``experiment`` if given)."""
    return [Reading(((ax.name, o.name),)) for ax in AXES if experiment is None or experiment in ax.affects
            for o in ax.options if not o.literal]


def filter_cross_product() -> list[Reading]:
    """guard x Q̂ shape x b: every combination (the literal one included), for E1-E3."""
    g, q, b = (AXIS_BY_NAME[n].options for n in ("guard", "q_shape", "b"))
    return [Reading((("guard", x.name), ("q_shape", y.name), ("b", z.name))) for x in g for y in q for z in b]
