"""Which job each vector-env worker is running, and since when: a small file mapped into memory.

A worker of the episodic wrapper's vector env runs its whole share of a round (several θ) in one call,
so the pipe says nothing until the share is done. When a worker dies or hangs, the wrapper must still
name the θ it was running, not the first one of its share, and tell a hung worker from a slow share.
Each worker writes ``(job index, start time)`` into its slot before each job; the wrapper reads the slots.
Writing two floats costs nothing next to an episode, and no message is added to the vector env's protocol.
A memory-mapped temporary file rather than ``multiprocessing.shared_memory``, whose resource tracker
warns of "leaked" blocks that a worker merely attached to.

Times are ``time.monotonic()``, one clock for every process of the machine (the vector env's workers
always run on the wrapper's machine).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
import weakref
from typing import Any

import numpy as np

#: Floats per slot: the job index (-1 before the first job of a round) and its start time.
_FIELDS = 2


class ProgressBoard:
    """``n`` slots in a mapped file, made by the wrapper; :meth:`slot` gives each worker its own."""

    def __init__(self, n: int) -> None:
        handle, self.path = tempfile.mkstemp(prefix="dreps_gym_progress_")
        os.close(handle)
        self._slots = np.memmap(self.path, dtype=np.float64, mode="w+", shape=(n, _FIELDS))
        self._remove = weakref.finalize(self, _remove, self.path)  # also for an env never closed
        self.clear()

    def slot(self, index: int) -> ProgressSlot:
        """What worker ``index`` writes to (picklable: it travels to the worker by path)."""
        return ProgressSlot(self.path, index, len(self._slots))

    def clear(self) -> None:
        """Before a round: no job started yet, every clock starting now."""
        self._slots[:, 0] = -1.0
        self._slots[:, 1] = time.monotonic()

    def job(self, index: int) -> int:
        """The job worker ``index`` started last in this round (0 if it started none)."""
        return max(0, int(self._slots[index, 0]))

    def running_for(self, index: int) -> float:
        """Seconds since worker ``index`` started its current job (or since the round began)."""
        return time.monotonic() - float(self._slots[index, 1])

    def close(self) -> None:
        """Remove the file (the workers' mappings end with their processes)."""
        self._remove()


def _remove(path: str) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)


class ProgressSlot:
    """One worker's slot: maps the board's file on first use, inside the worker."""

    def __init__(self, path: str, index: int, n: int) -> None:
        self.path, self.index, self.n = path, index, n
        self._slots: np.memmap | None = None

    def __getstate__(self) -> dict[str, Any]:
        return {"path": self.path, "index": self.index, "n": self.n}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.path, self.index, self.n = state["path"], state["index"], state["n"]
        self._slots = None

    def start(self, job: int) -> None:
        """Record that job ``job`` of this round's share starts now."""
        if self._slots is None:
            self._slots = np.memmap(self.path, dtype=np.float64, mode="r+", shape=(self.n, _FIELDS))
        self._slots[self.index] = (float(job), time.monotonic())
