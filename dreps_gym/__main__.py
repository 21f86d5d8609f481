"""``python -m dreps_gym``: the command line (see :mod:`dreps_gym.cli`)."""

from __future__ import annotations

from dreps_gym.cli import main

__all__ = ["main"]

if __name__ == "__main__":
    raise SystemExit(main())
