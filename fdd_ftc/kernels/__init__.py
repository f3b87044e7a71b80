"""Compiled (numba) kernels for the hot paths. Each mirrors a pure-numpy reference that the tests
compare it against; the numpy code stays the definition, the kernel is only faster.

Set ``FDD_FTC_NO_NUMBA=1`` to run the pure-numpy reference everywhere. Every kernel is compiled with
``error_model="numpy"``: a division by zero gives inf/nan as in the numpy reference (a diverged filter in
the loop is counted, not raised), instead of numba's default ZeroDivisionError.

Formulas shared by the numpy references and the kernels (`fdd_ftc.arm.analytic`) are plain functions
marked with :func:`formula`: they run on Python floats, on numpy arrays, and inside compiled kernels.
A kernel inlines them from another file, which numba's on-disk cache would not notice; the cache
locator of :mod:`fdd_ftc.kernels.cache` (installed here, before any kernel is compiled) stamps every
cached kernel of the package with a hash of all its kernel and formula sources instead.
"""

import os

from .cache import install as _install_cache_locator
from .formula import formula

ENABLED = os.environ.get("FDD_FTC_NO_NUMBA", "") not in ("1", "true", "yes")

_install_cache_locator()

__all__ = ["ENABLED", "formula"]
