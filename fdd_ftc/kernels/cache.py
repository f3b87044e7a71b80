"""numba's on-disk cache for this package's kernels, invalidated by any edit of a kernel or formula source.

numba stamps a cached kernel with a hash of the file it is defined in only, but a kernel here inlines
formulas from other files (`fdd_ftc.arm.analytic` through :func:`fdd_ftc.kernels.formula`, and
``torque_kernel`` from `fdd_ftc.control.ntsc`): after an edit of a formula, the stale machine code would
be loaded. :class:`SourceSetLocator` wraps the locator numba would choose (same directory, same file
names) for every function defined inside this package and replaces its source stamp with one hash over
*all* the package's kernel sources (:func:`kernel_sources`), so an edit of any of them recompiles every
kernel of the package on next use, and nothing else is affected: functions outside the package keep
numba's own locators.

The locator is inserted at the front of numba's locator list (``CacheImpl._locator_classes``; the class
is ``_CacheImpl`` before numba 0.64) when `fdd_ftc.kernels` is imported, which every kernel module does
before it defines a kernel.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

from numba.core import caching

PACKAGE_DIR = Path(__file__).resolve().parent.parent  # fdd_ftc/
_MARKERS = ("numba", "@formula")  # a module that compiles kernels, or defines formulas kernels inline


def kernel_sources(package_dir: Path = PACKAGE_DIR) -> tuple[Path, ...]:
    """Every module of the package that compiles kernels or defines formulas (its text names ``numba``
    or ``@formula``), sorted: the set a kernel's cache stamp covers."""
    out = []
    for path in sorted(package_dir.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        if any(m in text for m in _MARKERS):
            out.append(path)
    return tuple(out)


@functools.lru_cache(maxsize=8)
def _stamp(key: tuple) -> str:
    h = hashlib.sha256()
    for path, _, _ in key:
        h.update(str(Path(path).relative_to(PACKAGE_DIR)).encode())
        h.update(Path(path).read_bytes())
    return h.hexdigest()


def source_stamp() -> str:
    """SHA-256 over the names and contents of :func:`kernel_sources` (memoised on their mtimes and sizes)."""
    key = tuple((str(p), st.st_mtime_ns, st.st_size) for p in kernel_sources() for st in [p.stat()])
    return _stamp(key)


def _impl_class():
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    if impl is None or not isinstance(getattr(impl, "_locator_classes", None), list):
        raise ImportError(f"fdd_ftc.kernels.cache: this numba ({caching.__name__}) has no cache locator list")
    return impl


class SourceSetLocator(caching._CacheLocator):
    """numba's own locator for the function, with the stamp of the whole kernel source set (module doc)."""

    def __init__(self, inner):
        self._inner = inner
        self._stamp = (inner.get_source_stamp(), source_stamp())

    @classmethod
    def from_function(cls, py_func, py_file):
        try:
            inside = Path(py_file).resolve().is_relative_to(PACKAGE_DIR)
        except OSError:
            return None
        if not inside:
            return None
        for other in _impl_class()._locator_classes:
            if other is not cls:
                inner = other.from_function(py_func, py_file)
                if inner is not None:
                    return cls(inner)
        return None

    def ensure_cache_path(self):
        self._inner.ensure_cache_path()

    def get_cache_path(self):
        return self._inner.get_cache_path()

    def get_source_stamp(self):
        return self._stamp

    def get_disambiguator(self):
        return self._inner.get_disambiguator()


def install() -> None:
    """Put :class:`SourceSetLocator` first in numba's locator list (idempotent)."""
    locators = _impl_class()._locator_classes
    if SourceSetLocator not in locators:
        locators.insert(0, SourceSetLocator)
