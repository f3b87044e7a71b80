"""Where contenders come from (issue 16): three ways in, one list out.

1. an entry point of the group ``fdd_ftc.contenders`` in an installed package (its value ``module:factory``);
2. ``--contender SPEC`` on ``fdd-ftc reproduce``: a shipped short name (:data:`SHIPPED`: ``ukf``, ``cmaes``)
   or ``module:factory``;
3. :func:`register` in Python (a notebook), before building the ``RunContext``.

A factory is called without arguments and returns one contender or a sequence of them
(`fdd_ftc.contenders.protocols`). :func:`collect` gives every contender of the three sources, checked and with
unique names; ``RunContext(contenders=None)`` uses it, so a registered or installed contender enters every
comparison of its kind. With none, the experiments' tables are the paper's, byte for byte.
"""

from __future__ import annotations

import importlib
import sys
from importlib import metadata

from ..errors import ConfigError
from .protocols import check_contender

GROUP = "fdd_ftc.contenders"
SHIPPED = {
    "ukf": "fdd_ftc.contenders.ukf:UKFContender",  # filterpy's UnscentedKalmanFilter (E1-E3)
    "cmaes": "fdd_ftc.contenders.cma:CMAESContender",  # CMA-ES of the `cmaes` package (E6, E7)
}

_REGISTERED: dict[str, object] = {}


def _instances(made, where: str) -> list:
    items = list(made) if isinstance(made, (list, tuple)) else [made]
    return [check_contender(c, where) for c in items]


def resolve(spec: str) -> list:
    """The contender(s) a ``--contender`` value names: a key of :data:`SHIPPED` or ``module:factory``."""
    if not isinstance(spec, str) or not spec:
        raise ConfigError("--contender", spec, f"a shipped name ({', '.join(SHIPPED)}) or module:factory")
    target = SHIPPED.get(spec, spec)
    module, sep, attr = target.partition(":")
    if not sep or not module or not attr:
        raise ConfigError("--contender", spec, f"a shipped name ({', '.join(SHIPPED)}) or module:factory")
    try:
        factory = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise ConfigError("--contender", spec, f"an importable module:factory ({type(exc).__name__}: {exc})") from None
    try:
        made = factory()
    except Exception as exc:  # a factory that cannot build is the user's error, said in one line
        raise ConfigError("--contender", spec, f"a factory that builds (it raised {type(exc).__name__}: {exc})") from None
    return _instances(made, f"--contender {spec}")


def register(*contenders) -> None:
    """Add contenders (objects, or ``--contender``-style strings) for every later ``RunContext``."""
    for c in contenders:
        for obj in (resolve(c) if isinstance(c, str) else _instances(c, "register()")):
            _REGISTERED[obj.name] = obj


def unregister(name: str) -> None:
    _REGISTERED.pop(name, None)


def clear() -> None:
    """Forget every contender :func:`register` added (entry points stay: they belong to installed packages)."""
    _REGISTERED.clear()


def entry_point_contenders() -> list:
    """The contenders of installed packages' ``fdd_ftc.contenders`` entry points, sorted by entry-point name.

    One that cannot be loaded is skipped with a warning on stderr: an installed package never stops the paper's
    methods from running."""
    found = []
    for ep in sorted(metadata.entry_points(group=GROUP), key=lambda e: (e.name, e.value)):
        try:
            found += _instances(ep.load()(), f"entry point {ep.name} = {ep.value}")
        except Exception as exc:
            print(f"fdd-ftc: warning: contender entry point {ep.name} = {ep.value} skipped ({type(exc).__name__}: {exc})",
                  file=sys.stderr)
    return found


def collect(specs=()) -> tuple:
    """Entry-point contenders, then registered ones, then ``specs`` (``--contender`` values); names unique."""
    out: dict[str, object] = {}
    for c in [*entry_point_contenders(), *_REGISTERED.values(), *(x for s in specs for x in resolve(s))]:
        if c.name in out and out[c.name] is not c:
            if type(out[c.name]) is type(c):
                continue  # the same contender named twice (an entry point and --contender): once is enough
            raise ConfigError("contender.name", c.name, "unique: two different contenders have this name")
        out[c.name] = c
    return tuple(out.values())


def of_kind(contenders, kind: str) -> list:
    return [c for c in contenders or () if c.kind == kind]
