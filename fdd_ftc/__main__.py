"""``python -m fdd_ftc``: the ``fdd-ftc`` command line (`fdd_ftc.cli`)."""

from .cli import run

if __name__ == "__main__":
    run()
