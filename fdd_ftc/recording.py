"""Rerun recordings (rerun-sdk 0.41): one ``.rrd`` per experiment, whole series sent column-wise.

- application id ``fdd_ftc``; recording id derived from experiment and seed, so the same run gives the
  same ids (``rerun rrd compare`` reports two runs with one seed equal);
- timelines ``sim_time`` (seconds, a duration) for simulations and ``iteration`` (a sequence) for optimisers;
- no wall-clock properties are sent (``send_properties=False``): contents depend on the seed alone;
- written to a temporary file and renamed into place on success (`fdd_ftc.atomic`);
- every scalar series is named and coloured (``rr.SeriesLines``, logged static): explicitly with
  ``method=``/``name=``/``color=``, else from its entity path by `fdd_ftc.style.series_style` when the
  recording closes (``auto_style=False`` turns that off), so a legend reads "EKF error θ1" in the colour the
  figures give the EKF;
- Monte Carlo bands (:meth:`Recording.band`, `fdd_ftc.bands`) are one entity with the band's lower edge,
  centre and upper edge as three named series (a viewer has no filled band), matching the shaded band of the
  figure; events (fault onsets, flag changes) are a text log and markers (``rr.SeriesPoints``);
- more runs than the first: :func:`logged_runs` / :meth:`Recording.under` put run k > 0 under
  ``seeds/seed<s>/`` + the same path, so the first run keeps SPEC §6's paths (``--log-seeds N``).

``rerun reports/rrd/<experiment>.rrd`` opens a recording offline.
"""

from __future__ import annotations

from pathlib import Path

import copy

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from . import style
from .atomic import atomic_path
from .bands import Band
from .errors import ConfigError

APPLICATION_ID = "fdd_ftc"
TIMELINES = ("sim_time", "iteration")
MARKERS = ("circle", "diamond", "square", "cross", "plus", "up", "down", "left", "right", "asterisk")
MAX_FLAG_TEXTS = 40  # per flag and run: a chattering flag would otherwise flood the text log


def run_prefix(index: int, seed: int) -> str:
    """Entity prefix of run ``index`` of a batch: ``""`` for the first (SPEC §6 paths), ``seeds/seed<s>/`` after."""
    return "" if index == 0 else f"seeds/seed{int(seed)}/"


def logged_runs(seeds, log_seeds: int | None = 1) -> list[tuple[int, int, str]]:
    """``(index, seed, prefix)`` of the first ``log_seeds`` runs of ``seeds`` (all when there are fewer).

    Decision: ``--log-seeds`` larger than the batch logs the whole batch rather than failing after the runs.
    """
    seeds = [int(s) for s in seeds]
    n = 1 if log_seeds is None else log_seeds
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ConfigError("log_seeds", log_seeds, "must be an integer >= 1 (the number of runs to record)")
    return [(k, s, run_prefix(k, s)) for k, s in enumerate(seeds[: int(n)])]


def flag_changes(flags) -> list[tuple[int, int, bool]]:
    """``(sample, flag index, raised)`` of every change of ``flags`` (N, k) bool (a flag up at sample 0 counts
    as raised there), in sample order."""
    f = np.asarray(flags, dtype=bool)
    f = f[:, None] if f.ndim == 1 else f
    out = []
    for i in range(f.shape[1]):
        d = np.diff(np.concatenate([[False], f[:, i]]).astype(np.int8))
        out += [(int(k), i, bool(d[k] > 0)) for k in np.flatnonzero(d)]
    return sorted(out)


def recording_id(experiment: str, seed: int) -> str:
    return f"{experiment}-seed{int(seed)}"


class Recording:
    """Context manager around a ``rr.RecordingStream`` saving to ``path`` atomically.

    >>> with Recording(path, "e3", seed=0) as rec:           # doctest: +SKIP
    ...     rec.scalars("fdd/a_aekf/rho1", t, rho_hat[:, 0])
    """

    def __init__(self, path: str | Path, experiment: str, seed: int = 0, *, auto_style: bool = True,
                 properties: dict | None = None):
        """``properties``: what the recording was made under (profile, reading, ...), sent as the recording's
        ``fdd_ftc`` property so the viewer's recording panel names it; deterministic values only."""
        self.path = Path(path)
        self.properties = dict(properties or {})
        self.experiment = experiment
        self.seed = int(seed)
        self.auto_style = auto_style
        self.prefix = ""
        self._atomic = None
        self.stream: rr.RecordingStream | None = None
        self._unstyled: dict[str, None] = {}  # scalar entities logged without a style, in logging order
        self._styled: set[str] = set()

    def __enter__(self) -> "Recording":
        self._atomic = atomic_path(self.path)
        tmp = self._atomic.__enter__()
        self.stream = rr.RecordingStream(
            APPLICATION_ID, recording_id=recording_id(self.experiment, self.seed), send_properties=False
        )
        self.stream.save(str(tmp))
        if self.properties:
            self.stream.send_property("fdd_ftc", rr.AnyValues(**{k: str(v) for k, v in self.properties.items()}))
            self.stream.flush()  # batched like `log`: see `_log_static`
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        try:
            if exc_type is None and self.auto_style:
                for entity in self._unstyled:
                    if entity not in self._styled:
                        st = style.series_style(entity)
                        self._send_style(entity, [st.name], [st.color], [st.width])
            self.stream.flush()
            self.stream.disconnect()
        finally:
            self._atomic.__exit__(exc_type, exc, tb)
        return False

    # -- logging ----------------------------------------------------------------------------------
    @staticmethod
    def _index(times, timeline: str):
        if timeline == "sim_time":
            return rr.TimeColumn("sim_time", duration=np.asarray(times, dtype=float))
        if timeline == "iteration":
            return rr.TimeColumn("iteration", sequence=np.asarray(times, dtype=np.int64))
        raise ValueError(f"timeline = {timeline!r}: must be one of {TIMELINES}")

    def under(self, prefix: str) -> "Recording":
        """A view of this recording that puts every entity under ``prefix`` (e.g. ``run_prefix(k, seed)``).

        The view shares the stream; use it inside the ``with`` block of the recording it came from, e.g.
        ``log_estimates(rec.under("seeds/seed3/"), ..., run=3)`` logs run 3 with the paths of run 0.
        """
        view = copy.copy(self)
        view.prefix = self.prefix + (prefix.strip("/") + "/" if prefix.strip("/") else "")
        return view

    def _path(self, entity: str) -> str:
        return self.prefix + entity.lstrip("/")

    def _log_static(self, path: str, archetype) -> None:
        """``log`` goes through the stream's batcher thread, ``send_columns`` straight to the file: flushing after
        each ``log`` keeps the file's chunk order the program's order, not the batcher's timing (without it the
        same seed gave the same data in a different chunk order, and ``rerun rrd compare`` failed, CI 2026-12-17)."""
        self.stream.log(path, archetype, static=True)
        self.stream.flush()

    def _send_style(self, entity: str, names, colors, widths) -> None:
        self._log_static(entity, rr.SeriesLines(names=list(names), colors=list(colors), widths=list(widths)))

    def style(self, entity: str, *, names, colors, widths=None) -> None:
        """Name and colour the series of ``entity`` (one entry per scalar instance), static."""
        names, colors = list(names), list(colors)
        if len(names) != len(colors):
            raise ConfigError("colors", len(colors), f"needs one colour per name ({len(names)})")
        widths = [1.5] * len(names) if widths is None else list(widths)
        path = self._path(entity)
        self._send_style(path, names, colors, widths)
        self._styled.add(path)

    def _style_one(self, entity: str, method: str | None, name: str | None, color) -> None:
        """Explicit style for a one-series entity when asked for; else leave it to the path rule at close."""
        if method is None and name is None and color is None:
            return
        auto = style.series_style(self._path(entity))
        if method is not None:
            auto = style.SeriesStyle(f"{style.label(method)} {style.quantity(entity.split('/')[-1], unit=False)}",
                                     style.viewer_color(method), auto.width)
        self.style(entity, names=[name or auto.name], colors=[color or auto.color], widths=[auto.width])

    def scalars(self, entity: str, times, values, *, timeline: str = "sim_time", method: str | None = None,
                name: str | None = None, color=None) -> None:
        """One scalar series: ``times`` (N,), ``values`` (N,). Non-finite values are logged as gaps.

        ``method`` (a `fdd_ftc.style` name), ``name`` (legend) and ``color`` (RGB) style it; without them the
        series is styled from its path when the recording closes.
        """
        values = np.asarray(values, dtype=float).reshape(-1)
        times = np.asarray(times).reshape(-1)
        if values.shape != times.shape:
            raise ValueError(f"{entity}: {values.shape[0]} values for {times.shape[0]} times")
        path = self._path(entity)
        self.stream.send_columns(path, indexes=[self._index(times, timeline)], columns=rr.Scalars.columns(scalars=values))
        self._unstyled[path] = None
        self._style_one(entity, method, name, color)

    def series(self, prefix: str, times, values, names, *, timeline: str = "sim_time", method: str | None = None) -> None:
        """Several scalar series under ``prefix/<name>``: ``values`` (N, len(names)); ``method`` styles them all."""
        values = np.asarray(values, dtype=float)
        for j, name in enumerate(names):
            self.scalars(f"{prefix}/{name}", times, values[:, j], timeline=timeline, method=method)

    def band(self, entity: str, times, band: Band, *, method: str | None = None, name: str | None = None, color=None,
             stride: int = 1, timeline: str = "sim_time") -> None:
        """A Monte Carlo band (`fdd_ftc.bands`; arrays (N,)) as one entity of three named series: lower edge,
        centre, upper edge (two for a band centred on 0, ``rms_band``), the edges in a lighter shade.

        ``name`` defaults to the method's label; the series are called e.g. "A-EKF mean − std (30 runs)".
        """
        sl = slice(None, None, int(stride))
        cols = [band.lower, band.center, band.upper]
        labels = [band.edge_names[0], band.center_name, band.edge_names[1]]
        if band.center_name == "0":  # ±RMS: the centre is the zero line, not a statistic
            cols, labels = [cols[0], cols[2]], [labels[0], labels[2]]
        values = np.stack([np.asarray(c, dtype=float).reshape(-1)[sl] for c in cols], axis=-1)
        times = np.asarray(times).reshape(-1)[sl]
        if values.shape[0] != times.shape[0]:
            raise ValueError(f"{entity}: {values.shape[0]} band samples for {times.shape[0]} times")
        base = color or style.viewer_color(method or "")
        who = name or (style.label(method) if method else entity.split("/")[-1])
        names = [f"{who} {lab} ({band.runs} runs)" for lab in labels]
        colors = [style.lighter(base) if lab in band.edge_names else base for lab in labels]
        widths = [1.0 if lab in band.edge_names else 2.0 for lab in labels]
        path = self._path(entity)
        self.stream.send_columns(path, indexes=[self._index(times, timeline)],
                                 columns=rr.Scalars.columns(scalars=values))
        self.style(entity, names=names, colors=colors, widths=widths)

    def bands(self, prefix: str, times, band: Band, leaves, **kw) -> None:
        """:meth:`band` per column of a band over (N, k) arrays, under ``prefix/<leaf>``."""
        for j, leaf in enumerate(leaves):
            part = Band(band.center[:, j], band.lower[:, j], band.upper[:, j], band.runs, band.label, band.center_name,
                        band.edge_names)
            self.band(f"{prefix}/{leaf}", times, part, **kw)

    def markers(self, entity: str, times, values, *, name: str, color, marker: str = "circle", size: float = 6.0,
                timeline: str = "sim_time") -> None:
        """Points (``rr.SeriesPoints``) at ``(times, values)``: events drawn on a time-series view."""
        if marker not in MARKERS:
            raise ConfigError("marker", marker, f"must be one of {MARKERS}")
        times = np.asarray(times).reshape(-1)
        values = np.asarray(values, dtype=float).reshape(-1)
        if values.shape != times.shape:
            raise ValueError(f"{entity}: {values.shape[0]} values for {times.shape[0]} times")
        path = self._path(entity)
        self._log_static(path, rr.SeriesPoints(names=[name], colors=[color], markers=[marker], marker_sizes=[size]))
        self._styled.add(path)
        if times.size:
            self.stream.send_columns(path, indexes=[self._index(times, timeline)], columns=rr.Scalars.columns(scalars=values))

    def flag_events(self, prefix: str, t, flags, *, method: str, values=None, leaves=("flag1", "flag2"),
                    events: str = "events", run_label: str = "") -> None:
        """Flag changes of one run (``flags`` (N, k) bool) as markers and text.

        Markers: ``<prefix>/<leaf>_raised`` at each rise, at ``values`` (N, k) there (e.g. ρ̂, so they sit on the
        ρ̂ curve) or at 1; text: "<method> raises g_ρ1 at ... s (ρ̂1 = ...)" / "... clears ..." under
        ``events``, at most ``MAX_FLAG_TEXTS`` per flag (a count of the rest is logged at the last one).
        """
        flags = np.asarray(flags, dtype=bool)
        flags = flags[:, None] if flags.ndim == 1 else flags
        t = np.asarray(t, dtype=float)
        vals = None if values is None else np.asarray(values, dtype=float).reshape(flags.shape)
        changes = flag_changes(flags)
        who = style.label(method) + run_label
        sym = [style.quantity(leaf, unit=False) for leaf in leaves[: flags.shape[1]]]
        sym += [f"flag {i + 1}" for i in range(len(sym), flags.shape[1])]
        for i in range(len(leaves[: flags.shape[1]])):
            rises = [k for k, j, up in changes if j == i and up]
            y = np.ones(len(rises)) if vals is None else vals[rises, i]
            self.markers(f"{prefix}/{leaves[i]}_raised", t[rises], y, name=f"{who} raises {sym[i]}",
                         color=style.viewer_color(method), marker="down")
        times, texts, count = [], [], np.zeros(flags.shape[1], dtype=int)
        for k, i, raised in changes:
            count[i] += 1
            if count[i] <= MAX_FLAG_TEXTS:
                at = "" if vals is None else f" (ρ̂{i + 1} = {vals[k, i]:.3g})"
                times.append(float(t[k]))
                texts.append(f"{who} {'raises' if raised else 'clears'} {sym[i]} at {t[k]:.3f} s{at}")
        for i in np.flatnonzero(count > MAX_FLAG_TEXTS):
            times.append(float(t[-1]))
            texts.append(f"{who}: {count[i] - MAX_FLAG_TEXTS} more changes of {sym[i]} not listed")
        order = np.argsort(times, kind="stable")
        self.text_events(events, [times[j] for j in order], [texts[j] for j in order], level="INFO")

    def fault_markers(self, prefix: str, faults, *, events: str | None = None) -> None:
        """Fault onsets (and ends) as markers on ``<prefix>/rho<i>_onset`` at ρ's new value, and as WARN text.

        ``faults``: `fdd_ftc.scenario.Fault` or `fdd_ftc.estimation.fdd_metrics.FaultEvent` objects.
        """
        times, texts = [], []
        for act in (1, 2):
            pts_t, pts_v = [], []
            for f in faults:
                if int(f.actuator) != act:
                    continue
                start = float(getattr(f, "start", getattr(f, "onset", 0.0)))
                pts_t.append(start)
                pts_v.append(float(f.magnitude))
                times.append(start)
                texts.append(f"fault onset: actuator {act} loses {100 * float(f.magnitude):.0f}% of its effectiveness")
                if f.end is not None and getattr(f, "kind", "interval") == "interval":
                    pts_t.append(float(f.end))
                    pts_v.append(0.0)
                    times.append(float(f.end))
                    texts.append(f"fault ends: actuator {act}")
            if pts_t:
                order = np.argsort(pts_t, kind="stable")
                self.markers(f"{prefix}/rho{act}_onset", np.asarray(pts_t)[order], np.asarray(pts_v)[order],
                             name=f"fault change ρ{act}", color=style.viewer_color("truth"), marker="diamond", size=8.0)
        if events is not None and times:
            order = np.argsort(times, kind="stable")
            self.text_events(events, [times[j] for j in order], [texts[j] for j in order], level="WARN")

    def line_strips(self, entity: str, times, strips, *, timeline: str = "sim_time") -> None:
        """A 2-D polyline per time: ``strips`` (N, P, 2), e.g. the arm's base, elbow and tip."""
        strips = np.asarray(strips, dtype=np.float32)
        self.stream.send_columns(
            self._path(entity), indexes=[self._index(times, timeline)], columns=rr.LineStrips2D.columns(strips=list(strips))
        )

    def line_strips_3d(self, entity: str, times, strips, *, timeline: str = "sim_time") -> None:
        """A 3-D polyline per time: ``strips`` (N, P, 3), e.g. an n-joint arm's base, joint origins and tip."""
        strips = np.asarray(strips, dtype=np.float32)
        self.stream.send_columns(
            self._path(entity), indexes=[self._index(times, timeline)], columns=rr.LineStrips3D.columns(strips=list(strips))
        )

    def text_events(self, entity: str, times, texts, *, level: str = "INFO", timeline: str = "sim_time") -> None:
        """Events (fault onset, detection) as a text log."""
        texts = list(texts)
        if not texts:
            return
        self.stream.send_columns(
            self._path(entity),
            indexes=[self._index(times, timeline)],
            columns=rr.TextLog.columns(text=texts, level=[level] * len(texts)),
        )

    def static(self, entity: str, archetype) -> None:
        """Log ``archetype`` (e.g. ``rr.LineStrips2D.from_fields(colors=...)``) static at ``entity`` (prefixed)."""
        self._log_static(self._path(entity), archetype)

    def blueprint(self, blueprint: rrb.Blueprint) -> None:
        self.stream.send_blueprint(blueprint)


def recorded_entities(path: str | Path) -> set[str]:
    """Entity paths (without the leading ``/``) holding data in the recording at ``path``."""
    from rerun.chunk import RrdReader

    schema = RrdReader(str(path)).store().schema()
    return {str(e).lstrip("/") for e in schema.entity_paths()}


def _rgb(packed: int) -> tuple[int, int, int]:
    return ((packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255)


def recorded_styles(path: str | Path) -> dict[str, dict]:
    """The static series styles in the recording at ``path``: ``{entity: {"kind", "names", "colors"}}``.

    ``kind`` is ``"lines"`` (``rr.SeriesLines``) or ``"points"`` (``rr.SeriesPoints``); colours as RGB tuples.
    """
    from rerun.chunk import RrdReader

    out: dict[str, dict] = {}
    for chunk in RrdReader(str(path)).store().stream():
        if not chunk.is_static:
            continue
        rows = chunk.to_record_batch().to_pylist()
        for kind, arch in (("lines", "SeriesLines"), ("points", "SeriesPoints")):
            for row in rows:
                if row.get(f"{arch}:names") is not None:
                    out[str(chunk.entity_path).lstrip("/")] = {
                        "kind": kind, "names": list(row[f"{arch}:names"]),
                        "colors": [_rgb(c) for c in (row.get(f"{arch}:colors") or [])],
                    }
    return out
