"""A stand-in for numpy's Generator that hands out chosen draws, so an optimiser step can be checked by hand."""

import numpy as np


class ScriptedRNG:
    """Returns the arrays it was given, in order, checking each draw's kind and shape.

    ``ScriptedRNG(("u", uniforms), ("n", normals), ...)``: ``"u"`` answers ``random(shape)``, ``"n"``
    ``standard_normal(shape)``; a draw out of script order or of another shape fails the test.
    """

    def __init__(self, *draws):
        self.draws = [("random" if kind == "u" else "standard_normal", np.asarray(a, dtype=float)) for kind, a in draws]

    def _next(self, kind, shape):
        assert self.draws, f"unexpected draw {kind}{shape}"
        want, a = self.draws.pop(0)
        assert (want, a.shape) == (kind, tuple(shape)), f"drew {kind}{shape}, script has {want}{a.shape}"
        return a.copy()

    def random(self, shape):
        return self._next("random", shape)

    def standard_normal(self, shape):
        return self._next("standard_normal", shape)
