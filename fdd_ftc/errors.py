"""Errors raised on bad input: each names the field, the bad value (shortened) and the allowed range."""

from __future__ import annotations

import reprlib

MAX_VALUE_CHARS = 80  # a message stays one readable line even for a 200k-element array


def short_repr(value: object, limit: int = MAX_VALUE_CHARS) -> str:
    """``repr(value)`` cut to about ``limit`` characters (long sequences and arrays are elided with ``...``)."""
    shape = getattr(value, "shape", None)
    if shape is not None and getattr(value, "size", 0) > 8:  # a numpy array: say its shape, not its contents
        text = f"array of shape {tuple(shape)}, dtype {getattr(value, 'dtype', '?')}"
    else:
        r = reprlib.Repr()
        r.maxlist = r.maxtuple = r.maxset = r.maxdict = r.maxarray = 6
        r.maxstring = r.maxother = limit
        r.maxlevel = 3
        text = r.repr(value)
    text = " ".join(text.split())  # one line: a small array's repr spans several
    return text if len(text) <= limit else text[: limit - 3] + "..."


class ConfigError(ValueError):
    """A configuration value is invalid.

    The message always has the form ``<field> = <value>: <rule>`` so that a user can find the offending
    entry in a TOML file or a dataclass call without reading a traceback; the value is shortened
    (:func:`short_repr`), so the message is one line whatever was passed. ``source`` (e.g. the scenario
    file) is put in front: ``example.toml: faults[0].magnitude = 1.2: ρ must be in [0, 1)``.
    """

    def __init__(self, field: str, value: object, rule: str, *, source: str | None = None):
        self.field = field
        self.value = value
        self.rule = rule
        self.source = source
        prefix = "" if source is None else f"{source}: "
        super().__init__(f"{prefix}{field} = {short_repr(value)}: {rule}")

    def __reduce__(self):  # picklable across worker processes, keyword included
        return _rebuild, (self.field, self.value, self.rule, self.source)


def _rebuild(field, value, rule, source):
    return ConfigError(field, value, rule, source=source)


class UnknownExperimentError(KeyError):
    """An experiment id that is not registered."""

    def __str__(self) -> str:  # KeyError quotes its argument; keep the message readable
        return str(self.args[0])
