"""Imported by the local workers' fork server (`fdd_ftc.parallel.WORKER_PRELOAD`): every experiment module,
so that a forked worker unpickles any task without importing anything."""

from .registry import all_experiments

all_experiments()
