"""Optimisation: benchmark functions (Table 2), SBO and IT2FSBO (Eqs. 30-37), baselines, ``minimize`` and ask/tell."""

from fdd_ftc.optim.ask_tell import AskTell, ask_tell
from fdd_ftc.optim.baselines import Implementation, implementation, library_of
from fdd_ftc.optim.functions import FUNCTIONS, BenchmarkFunction, get_function, table2
from fdd_ftc.optim.it2fs import IntervalType2FLS, karnik_mendel
from fdd_ftc.optim.minimize import METHODS, minimize
from fdd_ftc.optim.result import History, OptimizeResult

__all__ = [
    "FUNCTIONS",
    "METHODS",
    "AskTell",
    "BenchmarkFunction",
    "History",
    "Implementation",
    "IntervalType2FLS",
    "OptimizeResult",
    "ask_tell",
    "get_function",
    "implementation",
    "karnik_mendel",
    "library_of",
    "minimize",
    "table2",
]
