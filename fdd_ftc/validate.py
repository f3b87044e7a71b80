"""The validation layer shared by every public entry point (CLI, TOML, dataclasses, filter and optimiser
settings): each check raises :class:`fdd_ftc.errors.ConfigError` naming the field, the shortened value and
what is allowed, and returns the value normalised (a Python ``float``/``int``/``tuple``), so that
``numpy`` scalars and arrays are accepted wherever a number or a list of numbers is, while booleans,
strings and complex numbers are refused (``True`` is not a mass, ``"5"`` is not a gain).

Sizes are checked before anything is allocated: :func:`require_memory` refuses a request that would not fit
in the machine's memory (or in ``FDD_FTC_MAX_BYTES`` when set), with the estimate in the message.
Paths are checked before any work is done: :func:`output_folder`, :func:`output_file` and
:func:`read_text_file`.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np

from .errors import ConfigError

MEMORY_SHARE = 0.8  # refuse an allocation above this share of the physical memory
BYTES_PER_SEED = 40  # a Python int in a tuple: 8 B pointer + 28-32 B object
MAX_TEXT_FILE_BYTES = 16 << 20  # a scenario file is a few hundred bytes; this refuses /dev/zero and binaries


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


def require_memory(nbytes: float, field: str, value: object, what: str = "this request", *,
                   hint: str = "use fewer seeds or a shorter horizon") -> None:
    """Refuse (ConfigError on ``field``) when ``nbytes`` exceeds :func:`memory_limit`, before allocating."""
    limit = memory_limit()
    try:
        nbytes = float(nbytes)
    except OverflowError:  # an int estimate beyond any float
        nbytes = math.inf
    if not nbytes <= limit:  # also refuses an estimate that overflowed to inf or nan
        need = f"about {format_bytes(nbytes)}" if math.isfinite(nbytes) else "more memory than any machine has"
        raise ConfigError(
            field, value,
            f"{what} needs {need}, more than the {format_bytes(limit)} allowed "
            f"(80 % of this machine's memory, or FDD_FTC_MAX_BYTES); {hint}",
        )


# -- numbers -------------------------------------------------------------------------------------------
def is_real(value: object) -> bool:
    """A real number: Python/numpy int or float, but not a bool (``True`` is no mass) nor a string."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def is_integer(value: object) -> bool:
    """A Python/numpy integer, not a bool and not an integral float (an index or a seed is never ``1.0``)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def real(value, field: str, rule: str, *, low: float | None = None, high: float | None = None,
         low_open: bool = False, high_open: bool = False) -> float:
    """``value`` as a finite float within ``[low, high]`` (ends open when asked), else ConfigError(rule)."""
    if not is_real(value) or not math.isfinite(value):
        raise ConfigError(field, value, rule)
    v = float(value)
    if low is not None and (v < low or (low_open and v == low)):
        raise ConfigError(field, value, rule)
    if high is not None and (v > high or (high_open and v == high)):
        raise ConfigError(field, value, rule)
    return v


def integer(value, field: str, rule: str, *, choices: tuple[int, ...] | None = None, low: int | None = None) -> int:
    """``value`` as a Python int (numpy integers accepted; floats, even ``1.0``, and bools refused)."""
    if not is_integer(value):
        raise ConfigError(field, value, rule)
    v = int(value)
    if (choices is not None and v not in choices) or (low is not None and v < low):
        raise ConfigError(field, value, rule)
    return v


def choice(value, field: str, options: tuple[str, ...]) -> str:
    """One of the string ``options`` (checked as a string first: a numpy array never compares ambiguously)."""
    if not isinstance(value, str) or value not in options:
        raise ConfigError(field, value, f"must be one of {tuple(options)}")
    return value


def real_vector(value, n: int, field: str, rule: str | None = None) -> tuple[float, ...]:
    """A flat list, tuple or 1-D numpy array of ``n`` finite real numbers, as a tuple of floats."""
    rule = rule or f"must be a list of {n} finite numbers"
    if isinstance(value, np.ndarray):
        if value.shape != (n,) or value.dtype.kind not in "iuf" or not np.all(np.isfinite(value)):
            raise ConfigError(field, value, rule)
        return tuple(float(v) for v in value)
    if not isinstance(value, (list, tuple)) or len(value) != n or not all(is_real(v) and math.isfinite(v) for v in value):
        raise ConfigError(field, value, rule)
    return tuple(float(v) for v in value)


def numeric_array(value, field: str, rule: str = "must be a number or an array of numbers") -> np.ndarray:
    """``np.array(value, dtype=float)`` for numeric input only: bools, strings, complex and objects refused."""
    if isinstance(value, (str, bytes)):
        raise ConfigError(field, value, rule)
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting, unconvertible objects
        raise ConfigError(field, value, rule) from None
    if raw.dtype.kind not in "iuf":
        raise ConfigError(field, value, rule + " (not booleans, strings or complex numbers)")
    return np.array(raw, dtype=float)


def text(value, field: str, *, max_chars: int = 200) -> str:
    """A non-empty, printable, single-line string of at most ``max_chars`` characters."""
    if not isinstance(value, str) or not value or len(value) > max_chars or not value.isprintable():
        raise ConfigError(field, value, f"must be a non-empty printable one-line string of at most {max_chars} characters")
    return value


# -- seeds ---------------------------------------------------------------------------------------------
def seeds(value, field: str = "seeds") -> tuple[int, ...]:
    """Seeds as a tuple of distinct ints >= 0, from a count ``n`` (-> ``0..n-1``) or a list / range / array.

    A non-integer seed is refused (never truncated): a seed names a random stream, so ``1.5`` has no meaning.
    The memory the tuple takes is checked before it is built (``seeds = 10**12`` is refused at once).
    """
    rule = "must be a count > 0 or a non-empty list of distinct integers >= 0"
    if is_integer(value):
        if value <= 0:
            raise ConfigError(field, value, "a seed count must be > 0")
        require_memory(int(value) * BYTES_PER_SEED, field, value, "the seed list", hint="use fewer seeds")
        return tuple(range(int(value)))
    if isinstance(value, np.ndarray):
        if value.ndim != 1 or value.dtype.kind not in "iu":
            raise ConfigError(field, value, rule)
        value = value.tolist()
    elif isinstance(value, range):
        try:
            n = len(value)
        except OverflowError:  # longer than any list can be
            n = math.inf
        require_memory(n * BYTES_PER_SEED, field, value, "the seed list", hint="use fewer seeds")
    elif not isinstance(value, (list, tuple)):
        raise ConfigError(field, value, rule)
    out = tuple(value)
    if not out or not all(is_integer(s) and s >= 0 for s in out):
        raise ConfigError(field, value, rule)
    out = tuple(int(s) for s in out)
    if len(set(out)) != len(out):
        raise ConfigError(field, value, "must not repeat a seed")
    return out


# -- paths ---------------------------------------------------------------------------------------------
def _as_path(value, field: str) -> Path:
    if not isinstance(value, (str, os.PathLike)) or not str(value):
        raise ConfigError(field, value, "must be a non-empty path")
    return Path(value)


def _writable_folder(folder: Path, field: str, value) -> None:
    """``folder`` (existing) accepts new files: proven by creating and dropping an unnamed temporary file."""
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise ConfigError(field, str(value), f"cannot write in {folder} ({exc.strerror or exc})") from None


def _nearest_existing(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def output_folder(value, field: str = "--out") -> Path:
    """A folder that exists or can be created, and can be written in. Nothing is created here."""
    path = _as_path(value, field)
    if path.exists() and not path.is_dir():
        raise ConfigError(field, str(value), "is an existing file; give a folder")
    base = _nearest_existing(path)
    if not base.is_dir():
        raise ConfigError(field, str(value), f"{base} is a file, so the folder cannot be created")
    _writable_folder(base, field, value)
    return path


def output_file(value, field: str = "--out", *, suffix: str | None = None) -> Path:
    """A file path whose folder exists or can be created and is writable; an existing file is replaced."""
    path = _as_path(value, field)
    if suffix is not None and path.suffix != suffix:
        raise ConfigError(field, str(value), f"must end in {suffix}")
    if path.is_dir():
        raise ConfigError(field, str(value), "is an existing folder; give a file name")
    output_folder(path.parent, field)
    return path


def read_text_file(value, field: str, *, max_bytes: int = MAX_TEXT_FILE_BYTES) -> str:
    """The UTF-8 text (a byte-order mark is allowed) of a regular file of at most ``max_bytes``."""
    path = _as_path(value, field)
    try:
        if not path.exists():
            raise ConfigError(field, str(value), "does not exist")
        if path.is_dir():
            raise ConfigError(field, str(value), "is a folder, not a file")
        if not path.is_file():
            raise ConfigError(field, str(value), "is not a regular file")
        size = path.stat().st_size
        if size > max_bytes:
            raise ConfigError(field, str(value), f"is {format_bytes(size)}; at most {format_bytes(max_bytes)} allowed")
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(field, str(value), f"cannot be read ({exc.strerror or exc})") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(field, str(value), f"is not UTF-8 text (byte {data[exc.start]:#04x} at offset {exc.start})") from None


def read_toml_file(value, field: str) -> dict:
    """The table of the TOML file ``value`` (read as :func:`read_text_file`); ConfigError naming ``field`` and the
    file when it is not valid TOML (nested too deeply included)."""
    import tomllib

    text = read_text_file(value, field)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(field, str(value), f"is not valid TOML ({exc})") from None
    except RecursionError:
        raise ConfigError(field, str(value), "is not valid TOML (nested too deeply)") from None


def build_from_toml_file(path, build):
    """``build(table)`` of the TOML scenario file ``path``; a ConfigError it raises names the file too."""
    data = read_toml_file(path, "scenario file")
    try:
        return build(data)
    except ConfigError as exc:
        raise ConfigError(exc.field, exc.value, exc.rule, source=Path(path).name) from None
