"""The validation layer shared by every public entry point (CLI, TOML, dataclasses, filter and optimiser
settings): each check raises :class:`fdd_ftc.errors.ConfigError` naming the field, the shortened value and
what is allowed.

Sizes are checked before anything is allocated: :func:`require_memory` refuses a request that would not fit
in the machine's memory (or in ``FDD_FTC_MAX_BYTES`` when set), with the estimate in the message.
"""

from __future__ import annotations

import os

from .errors import ConfigError

MEMORY_SHARE = 0.8  # refuse an allocation above this share of the physical memory


def memory_limit() -> int:
    """Bytes one request may take: ``FDD_FTC_MAX_BYTES`` if set, else 80 % of the physical memory."""
    env = os.environ.get("FDD_FTC_MAX_BYTES")
    if env:
        try:
            return int(float(env))
        except ValueError:
            raise ConfigError("FDD_FTC_MAX_BYTES", env, "must be a number of bytes") from None
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not POSIX: no limit we can read
        return 1 << 62
    return int(MEMORY_SHARE * total)


def format_bytes(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000.0
    return f"{n:.3g} PB"  # pragma: no cover


def require_memory(nbytes: float, field: str, value: object, what: str = "this request") -> None:
    """Refuse (ConfigError on ``field``) when ``nbytes`` exceeds :func:`memory_limit`, before allocating."""
    limit = memory_limit()
    if nbytes > limit:
        raise ConfigError(
            field, value,
            f"{what} needs about {format_bytes(nbytes)}, more than the {format_bytes(limit)} allowed "
            "(80 % of this machine's memory, or FDD_FTC_MAX_BYTES); use fewer seeds or a shorter horizon",
        )
