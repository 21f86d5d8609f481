"""What ``compare --resume`` keeps of a folder's ``curves.csv``: the runs whose rows are all valid.

A finished run's rows are appended in one locked write, so a run is either all there or absent; but the
file is plain text that anything can damage (a disk full, an editor, a merge of two folders). Resuming
trusts no row: every finished run must have a well-formed row per update, updates 0, 1, 2, ... without a
gap, rollouts that never decrease and finite rewards. A run with a bad row is removed from the file and
redone; a row that belongs to no run (garbage, too few columns to name one) is dropped. Each is said in
the summary.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import os
from pathlib import Path

from trainers.experiments.jobs import CSV_COLUMNS

Run = tuple[str, int]


def check_finished_rows(path: Path) -> tuple[set[Run], list[str]]:
    """The runs of ``path`` to keep, and one note per run redone or row dropped; ``path`` is rewritten
    (atomically) with the kept runs' rows only when something was wrong."""
    with path.open(newline="", encoding="utf-8", errors="replace") as handle:
        rows = list(csv.reader(handle))
    if not rows or tuple(rows[0]) != CSV_COLUMNS:
        header = ",".join(rows[0])[:80] if rows else "(empty)"
        _rewrite(path, [])
        return set(), [f"curves.csv had the header {header!r}, not {','.join(CSV_COLUMNS)}: every run redone"]
    runs: dict[Run, list[list[str]]] = {}
    problems: dict[Run, str] = {}
    dropped = 0
    for number, row in enumerate(rows[1:], start=2):
        run = _run_of(row)
        if run is None:
            dropped += 1
            continue
        runs.setdefault(run, []).append(row)
        problem = _row_problem(row)
        if problem and run not in problems:
            problems[run] = f"line {number}: {problem}"
    for run, run_rows in runs.items():
        if run not in problems:
            problem = _sequence_problem(run_rows)
            if problem:
                problems[run] = problem
    notes = [
        f"{name} seed {seed} redone: its rows in curves.csv were invalid ({why})"
        for (name, seed), why in sorted(problems.items())
    ]
    if dropped:
        notes.append(f"{dropped} row(s) of curves.csv that belong to no run were dropped")
    kept = {run for run in runs if run not in problems}
    if problems or dropped:
        _rewrite(path, [row for run, run_rows in runs.items() if run in kept for row in run_rows])
    return kept, notes


def _run_of(row: list[str]) -> Run | None:
    """The (strategy, seed) a row belongs to, when its first two fields can name one."""
    if len(row) < 2 or not row[0] or not row[1].isdigit() or len(row[1]) > 9:
        return None
    return row[0], int(row[1])


def _row_problem(row: list[str]) -> str | None:
    if len(row) != len(CSV_COLUMNS):
        return f"{len(row)} columns instead of {len(CSV_COLUMNS)}"
    values = dict(zip(CSV_COLUMNS, row, strict=True))
    for key in ("update", "rollouts", "env_steps"):
        if not values[key].isdigit() or len(values[key]) > 18:
            return f"{key} {values[key][:20]!r} is not a count"
    for key in ("reward", "wall_time"):
        try:
            number = float(values[key])
        except ValueError:
            return f"{key} {values[key][:20]!r} is not a number"
        if key == "reward" and not math.isfinite(number):
            return f"reward is {values[key]}"
    return None


def _sequence_problem(rows: list[list[str]]) -> str | None:
    """Updates 0..k (k >= 1), one row each, rollouts never decreasing."""
    updates = [int(row[2]) for row in rows]
    if sorted(updates) != list(range(len(updates))) or len(updates) < 2:
        return f"updates {sorted(updates)[:8]} are not 0, 1, 2, ... (at least two)"
    rollouts = [int(row[3]) for row in sorted(rows, key=lambda r: int(r[2]))]
    if any(later < earlier for earlier, later in itertools.pairwise(rollouts)):
        return "its rollouts decrease"
    return None


def _rewrite(path: Path, rows: list[list[str]]) -> None:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    writer.writerows(rows)
    write_atomic(path, buffer.getvalue())


def write_atomic(path: Path, text: str) -> None:
    """Replace ``path`` by ``text`` in one rename: a reader sees the old file or the new, never half."""
    temporary = path.with_name(f".{path.name}.tmp")
    temporary.write_text(text, encoding="utf-8")
    os.replace(temporary, path)
