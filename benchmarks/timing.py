"""Timing helpers shared by the benchmark scripts (run them from the repository root)."""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TextIO

import numpy as np


def call_times(function: Callable[[], object], repeats: int) -> list[float]:
    """Wall times (s) of ``repeats`` calls, after one untimed warm-up call."""
    function()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return times


def best_time(function: Callable[[], object], repeats: int) -> float:
    """Best wall time of ``repeats`` calls (seconds): the least disturbed by other processes."""
    return min(call_times(function, repeats))


def median_time(function: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``repeats`` calls (seconds)."""
    return float(np.median(call_times(function, repeats)))


class _Tee(io.TextIOBase):
    def __init__(self, *streams: TextIO) -> None:
        self.streams = streams

    def write(self, text: str) -> int:
        for stream in self.streams:
            stream.write(text)
        return len(text)


@contextlib.contextmanager
def report(out: str | Path | None) -> Iterator[None]:
    """Print as usual and, with ``out``, also write what was printed there: the Markdown fragment that
    README shows in a results block (``python -m dreps_gym docs`` copies it in)."""
    buffer = io.StringIO()
    with contextlib.redirect_stdout(_Tee(sys.stdout, buffer)):
        yield
    if out is not None:
        path = Path(out)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(buffer.getvalue().strip("\n") + "\n", encoding="utf-8")
        print(f"wrote {path}")


def out_argument(parser: argparse.ArgumentParser) -> None:
    """``--out FILE.md``: where :func:`report` writes the printed table."""
    parser.add_argument("--out", type=Path, help="also write the printed Markdown here (docs/results/...)")


def run_report(doc: str | None, main: Callable[[], None]) -> None:
    """The command line of a script whose only option is ``--out``: parse it, then run ``main`` under
    :func:`report`."""
    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    out_argument(parser)
    with report(parser.parse_args().out):
        main()
