"""Ctrl-C while ``python -m dreps_gym`` is still importing: exit 130, as the command line does later.

Python imports a package before it runs the package's ``__main__``, so for ``python -m dreps_gym`` the core
(numpy, scipy, the env registrations: about half a second) loads before the command line can install its
own handler, and a Ctrl-C in that window would end in a traceback and exit 1. While the module named by
``-m`` is being located, ``sys.argv[0]`` is ``"-m"``; only then does the package install this handler,
which the command line's entry point replaces as its first statement. A program that imports the core
never sees it.
"""

from __future__ import annotations

import os
import signal
from typing import Any


def exit_130_on_ctrl_c() -> None:
    """Until the command line installs its own, a SIGINT ends the process with 130 and one line."""

    def interrupted(signum: int, frame: Any) -> None:
        try:
            os.write(2, b"dreps-gym: interrupted\n")
        finally:
            os._exit(130)

    signal.signal(signal.SIGINT, interrupted)
