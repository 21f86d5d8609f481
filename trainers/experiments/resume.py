"""What ``compare --resume`` keeps of a folder's ``curves.csv``: the finished runs whose rows are all valid.

A finished run's rows are appended in one locked write, so a run is either all there or absent; but the
file is plain text that anything can damage (a disk full, an editor, a merge of two folders). Resuming
trusts no row. A run is kept only when it is a run of this comparison (a strategy of the config, a seed
below ``seeds``) and finished: one well-formed row per update, updates 0, 1, 2, ... without a gap,
rollouts starting at 0 and growing by at most one batch (:data:`MAX_POPULATION`) per update, every row
but the last below the run's budget (``n_rollouts × updates``) and the last at or past it, env steps and
wall times that never decrease, finite rewards and finite wall times that are not negative. A run with a
bad row is removed from the file and redone; a row that belongs to no run of this comparison (garbage,
too few columns to name one, another strategy or seed) is dropped. Each is said in the summary.

Columns are found by name in the header, which must be :data:`CSV_COLUMNS`; a file written before the
``best_sample`` column existed (:data:`PREVIOUS_COLUMNS`) is upgraded, its rows getting an empty
``best_sample`` (not observed), so an older folder resumes without redoing its runs. The evaluation
columns are carried along unchecked; a ``best_sample`` must be empty or a number below +inf (-inf before
the first batch).
"""

from __future__ import annotations

import contextlib
import csv
import itertools
import math
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from dreps_gym.limits import MAX_POPULATION
from trainers.experiments.folders import csv_text
from trainers.experiments.jobs import BEST_COLUMN, CSV_COLUMNS, PREVIOUS_COLUMNS

Run = tuple[str, int]
#: A count column: ASCII digits only (``str.isdigit`` also takes "²", which ``int`` refuses), 18 at most.
_COUNT = re.compile(r"[0-9]{1,18}")
_COUNTS = ("update", "rollouts", "env_steps")


@dataclass(frozen=True)
class Expected:
    """What a finished run of the comparison being resumed looks like."""

    strategies: frozenset[str]
    n_seeds: int
    budget: int  # rollouts of one run: n_rollouts × updates

    def belongs(self, run: Run) -> bool:
        return run[0] in self.strategies and 0 <= run[1] < self.n_seeds


def check_finished_rows(path: Path, expected: Expected) -> tuple[set[Run], list[str]]:
    """The runs of ``path`` to keep, and one note per run redone or kind of row dropped; ``path`` is
    rewritten (atomically) with the kept runs' rows only when something was wrong."""
    with path.open(newline="", encoding="utf-8", errors="replace") as handle:
        rows = list(csv.reader(handle))
    upgraded = bool(rows) and tuple(rows[0]) == PREVIOUS_COLUMNS
    if upgraded:
        rows = _upgrade(rows)
    if not rows or tuple(rows[0]) != CSV_COLUMNS:
        header = ",".join(rows[0])[:80] if rows else "(empty)"
        _rewrite(path, [])
        return set(), [f"curves.csv had the header {header!r}, not {','.join(CSV_COLUMNS)}: every run redone"]
    runs: dict[Run, list[tuple[int, list[str]]]] = {}
    garbage: list[int] = []
    foreign: dict[Run, int] = {}
    for number, row in enumerate(rows[1:], start=2):
        run = _run_of(row)
        if run is None:
            garbage.append(number)
        elif not expected.belongs(run):
            foreign[run] = foreign.get(run, 0) + 1
        else:
            runs.setdefault(run, []).append((number, row))
    problems = {run: why for run, run_rows in runs.items() if (why := _run_problem(run_rows, expected))}
    notes = [
        f"{name} seed {seed} redone: its rows in curves.csv were invalid ({why})"
        for (name, seed), why in sorted(problems.items())
    ]
    if garbage:
        notes.append(f"{len(garbage)} row(s) of curves.csv that belong to no run were dropped")
    if foreign:
        notes.append(_foreign_note(foreign, expected))
    if upgraded:
        notes.append(f"curves.csv predates the {BEST_COLUMN} column: it was added, empty for the runs kept")
    kept = {run for run in runs if run not in problems}
    if problems or garbage or foreign or upgraded:
        _rewrite(path, [row for run, run_rows in runs.items() if run in kept for _, row in run_rows])
    return kept, notes


def _upgrade(rows: list[list[str]]) -> list[list[str]]:
    """The rows of a file in :data:`PREVIOUS_COLUMNS` under :data:`CSV_COLUMNS`: an empty best sample
    each (a row of another length stays as it is, and is then found invalid)."""
    width = len(PREVIOUS_COLUMNS)
    return [list(CSV_COLUMNS)] + [[*row, ""] if len(row) == width else row for row in rows[1:]]


def _foreign_note(foreign: Mapping[Run, int], expected: Expected) -> str:
    shown = ", ".join(f"{name[:40]!r} seed {seed}" for name, seed in sorted(foreign)[:5])
    more = f" and {len(foreign) - 5} more" if len(foreign) > 5 else ""
    return (
        f"{sum(foreign.values())} row(s) of curves.csv of runs outside this comparison (strategies "
        f"{', '.join(sorted(expected.strategies))}, seeds 0..{expected.n_seeds - 1}) were dropped: "
        f"{shown}{more}"
    )


def _run_of(row: list[str]) -> Run | None:
    """The (strategy, seed) a row belongs to, when its first two fields can name one."""
    if len(row) < 2 or not row[0] or not re.fullmatch(r"[0-9]{1,9}", row[1]):
        return None
    return row[0], int(row[1])


def _run_problem(rows: list[tuple[int, list[str]]], expected: Expected) -> str | None:
    """Why a run's (line number, row)s are not those of a finished run (the first flaw found), or None."""
    for number, row in rows:
        problem = _row_problem(row)
        if problem:
            return f"line {number}: {problem}"
    return _sequence_problem([_named(row) for _, row in rows], expected.budget)


def _named(row: list[str]) -> dict[str, str]:
    return dict(zip(CSV_COLUMNS, row, strict=True))


def _row_problem(row: list[str]) -> str | None:
    if len(row) != len(CSV_COLUMNS):
        return f"{len(row)} columns instead of {len(CSV_COLUMNS)}"
    values = _named(row)
    for key in _COUNTS:
        if not _COUNT.fullmatch(values[key]):
            return f"{key} {values[key][:20]!r} is not a count"
    for key in ("reward", "wall_time"):
        try:
            number = float(values[key])
        except ValueError:
            return f"{key} {values[key][:20]!r} is not a number"
        if not math.isfinite(number) or (key == "wall_time" and number < 0):
            return f"{key} is {values[key][:20]}"
    return _best_problem(values[BEST_COLUMN])


def _best_problem(cell: str) -> str | None:
    """Why a ``best_sample`` cell is invalid: empty (not observed) and -inf (nothing sampled yet) are not."""
    if cell == "":
        return None
    try:
        number = float(cell)
    except ValueError:
        return f"{BEST_COLUMN} {cell[:20]!r} is not a number"
    return None if number < math.inf else f"{BEST_COLUMN} is {cell[:20]}"


def _sequence_problem(rows: list[dict[str, str]], budget: int) -> str | None:
    """Updates 0..k (k >= 1), one row each; rollouts from 0, each update adding 1..MAX_POPULATION, the
    budget reached by the last row only; env steps and wall times never decreasing."""
    rows = sorted(rows, key=lambda row: int(row["update"]))
    updates = [int(row["update"]) for row in rows]
    if updates != list(range(len(updates))) or len(updates) < 2:
        return f"updates {updates[:8]} are not 0, 1, 2, ... (at least two)"
    rollouts = [int(row["rollouts"]) for row in rows]
    steps = [int(row["rollouts"]) - int(before["rollouts"]) for before, row in itertools.pairwise(rows)]
    if rollouts[0] != 0 or not all(1 <= step <= MAX_POPULATION for step in steps):
        return f"its rollouts {rollouts[:8]} do not start at 0 and grow by one batch per update"
    if rollouts[-2] >= budget or rollouts[-1] < budget:
        return f"it ends at {rollouts[-1]:,} rollouts, not with the update reaching the budget of {budget:,}"
    for key in ("env_steps", "wall_time"):
        if _decreases(float(row[key]) for row in rows):
            return f"its {key} decreases"
    return None


def _decreases(values: Iterable[float]) -> bool:
    return any(later < earlier for earlier, later in itertools.pairwise(values))


def _rewrite(path: Path, rows: list[list[str]]) -> None:
    write_atomic(path, csv_text(rows, CSV_COLUMNS))


def write_atomic(path: Path, text: str) -> None:
    """Replace ``path`` by ``text`` in one rename: a reader sees the old file or the new, never half.

    The temporary file is created anew (``O_EXCL | O_NOFOLLOW``): a leftover, or a link planted under its
    name, is removed rather than written through.
    """
    temporary = path.with_name(f".{path.name}.tmp")
    with contextlib.suppress(FileNotFoundError):
        temporary.unlink()
    descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
    with os.fdopen(descriptor, "w", encoding="utf-8") as handle:
        handle.write(text)
    os.replace(temporary, path)
