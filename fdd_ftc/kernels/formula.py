"""``@formula``: one plain-arithmetic definition that serves Python floats, numpy arrays and numba kernels.

A formula is an ordinary Python function (no numba types, no loops over arrays) that may call other
formulas. Called from Python it runs as written, so on floats or element-wise on arrays; called from a
compiled kernel numba compiles the same source, inlined (``numba.extending.overload`` with
``inline="always"``, the documented way to make a Python function callable from nopython code).
"""

from __future__ import annotations

import functools

from numba.extending import overload

_JIT_OPTIONS = {"error_model": "numpy", "fastmath": False}  # as the kernels (`fdd_ftc.kernels`)


def formula(f):
    """Register ``f`` so compiled kernels can call it; returns ``f`` unchanged for Python callers."""

    @functools.wraps(f)  # the typing function must carry f's signature (numba checks it against f)
    def typer(*args):
        return f

    overload(f, inline="always", jit_options=_JIT_OPTIONS)(typer)
    return f
