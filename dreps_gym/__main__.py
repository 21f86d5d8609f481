"""``python -m dreps_gym``: the command line (see :mod:`trainers.cli`)."""

from __future__ import annotations

from trainers.cli import entry, main

__all__ = ["main"]

if __name__ == "__main__":
    entry()
