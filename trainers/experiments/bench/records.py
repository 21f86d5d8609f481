"""What the harness keeps of each run: one :class:`RunRecord` per (problem, strategy, seed).

Runs are appended to ``runs.jsonl`` (one JSON line each) and their curves to ``curves.csv`` the moment
they finish, so an interrupted benchmark loses nothing and ``resume`` skips what is there.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

#: A run has collapsed when its largest std is below this fraction of the initial largest std.
COLLAPSE_RATIO = 1e-8
CURVE_COLUMNS = ("problem", "strategy", "seed", "update", "rollouts", "mean_reward", "best_reward", "max_std")


@dataclass
class RunRecord:
    """Everything the tables need from one (problem, strategy, seed) run (a line of ``runs.jsonl``)."""

    problem: str
    group: str
    dim: int
    strategy: str
    seed: int
    budget: int
    spent: int = 0
    updates: int = 0
    stop: str = "budget"
    targets: list[tuple[str, float]] = field(default_factory=list)
    hits_mean: list[int | None] = field(default_factory=list)
    hits_best: list[int | None] = field(default_factory=list)
    initial_reward: float = math.nan
    final_mean_reward: float = math.nan
    best_reward: float = -math.inf
    collapsed: bool = False
    guards: dict[str, int] = field(default_factory=dict)
    wall_seconds: float = 0.0
    cpu_seconds: float = 0.0

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.problem, self.strategy, self.seed)


@dataclass
class RunCurve:
    """(update, rollouts spent, mean reward, best reward, largest std) after every update."""

    rows: list[tuple[int, int, float, float, float]] = field(default_factory=list)

    def add(self, update: int, spent: int, mean: float, best: float, std: float) -> None:
        self.rows.append((update, spent, mean, best, std))


def append_record(store: Path, curves: Path, record: RunRecord, rows: Sequence[tuple]) -> None:
    """Append one finished run to ``runs.jsonl`` and its curve to ``curves.csv``."""
    with store.open("a", encoding="utf-8") as handle:
        handle.write(json.dumps(asdict(record)) + "\n")
    with curves.open("a", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        for update, spent, mean, best, std in rows:
            writer.writerow([record.problem, record.strategy, record.seed, update, spent,
                             f"{mean:.10g}", f"{best:.10g}", f"{std:.6g}"])  # fmt: skip


def load_records(path: Path) -> list[RunRecord]:
    """The runs stored in ``runs.jsonl`` (a torn last line from an interrupted run is dropped)."""
    if not path.exists():
        return []
    records = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            data = json.loads(line)
        except json.JSONDecodeError:
            continue
        data["targets"] = [tuple(t) for t in data["targets"]]
        records.append(RunRecord(**data))
    return records
