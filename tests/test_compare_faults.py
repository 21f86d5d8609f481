"""``compare`` loses nothing: a job that raises, exits, hangs, or a Ctrl-C midway leaves every finished run
on disk and says in ``summary.md`` what failed.

Faults come from a strategy registered through the config's ``plugins`` key (this module is the plugin),
the way a user adds a strategy: no runner internals are patched.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest
import yaml

from trainers.strategies import STRATEGIES
from trainers.strategies.base import Strategy

ROOT = Path(__file__).resolve().parents[1]
FAULTS = ("none", "raise", "exit", "hang", "slow")


class FaultyStrategy(Strategy):
    """Random search whose run with seed ``k`` does ``faults[k]`` at its first update (test only)."""

    name = "faulty"
    defaults: ClassVar[dict[str, Any]] = {"faults": []}

    def __init__(self, mean: np.ndarray, cov: np.ndarray, seed: int | None = None, **params: Any) -> None:
        super().__init__(mean, cov, seed)
        faults = list(params.get("faults", []))
        if not all(f in FAULTS for f in faults):
            raise ValueError(f"faults must be a list of {FAULTS}, got {faults!r}")
        self.fault = faults[seed] if seed is not None and seed < len(faults) else "none"

    def tell(self, thetas: np.ndarray, rewards: np.ndarray) -> dict[str, Any]:
        if self.fault == "raise":
            raise RuntimeError("injected failure")
        if self.fault == "exit":
            os._exit(3)
        if self.fault == "hang":
            time.sleep(600)
        if self.fault == "slow":
            time.sleep(1.0)
        self.n_updates += 1
        self._policy = type(self._policy)(thetas[int(np.argmax(rewards))], self._policy.cov)
        return {}


STRATEGIES.setdefault("faulty", FaultyStrategy)


def fault_config(faults: list[str], seeds: int) -> dict[str, Any]:
    return {
        "name": "faults",
        "plugins": [__name__],
        "env": {"id": "dreps_gym/Multimodal2D-v0", "kwargs": {}},
        "n_rollouts": 10,
        "updates": 2,
        "seeds": seeds,
        "threshold": -11.53,
        "strategies": {"reps": {"n_reuse": 0}, "faulty": {"faults": faults}},
    }


def read_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def test_a_job_that_raises_exits_or_hangs_is_recorded_and_the_others_go_on(tmp_path: Path) -> None:
    from trainers.experiments.compare import compare
    from trainers.experiments.config import validate_config

    config = validate_config(fault_config(["none", "raise", "exit", "hang"], seeds=4))
    results = compare(config, tmp_path, jobs=2, progress=False, job_timeout=8.0)
    assert sorted((r.strategy, r.seed) for r in results) == [("faulty", 0), *(("reps", s) for s in range(4))]
    rows = read_rows(tmp_path / "curves.csv")
    assert sorted({(r["strategy"], r["seed"]) for r in rows}) == sorted(
        [("faulty", "0"), *(("reps", str(s)) for s in range(4))]
    )
    assert len(rows) == 5 * 3
    failures = {(r["seed"], r["kind"]): r["error"] for r in read_rows(tmp_path / "failures.csv")}
    assert set(failures) == {("1", "exception"), ("2", "died"), ("3", "timeout")}
    assert "RuntimeError: injected failure" in failures["1", "exception"]
    assert "exited with code 3" in failures["2", "died"]
    summary = (tmp_path / "summary.md").read_text()
    assert "## failures" in summary and "| faulty | 1 | exception | RuntimeError: injected failure" in summary
    assert "| faulty | 3 | timeout |" in summary and "| reps | 4 |" in summary
    assert (tmp_path / "curves.png").stat().st_size > 10_000


def _compare_process(tmp_path: Path, faults: list[str]) -> tuple[subprocess.Popen, Path]:
    """``python -m dreps_gym compare`` of a fault config, started now; returns it and its --out."""
    config = tmp_path / "faults.yaml"
    config.write_text(yaml.safe_dump(fault_config(faults, seeds=len(faults))), encoding="utf-8")
    out = tmp_path / "out"
    paths = [str(ROOT), str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
    command = [sys.executable, "-m", "dreps_gym", "compare", str(config), "--out", str(out), "--no-progress"]
    process = subprocess.Popen(command, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    return process, out


def _interrupt_when(process: subprocess.Popen, ready: Callable[[], bool], poll: float) -> bytes:
    """Send SIGINT once ``ready()`` (or after 120 s), wait for the process; its stderr."""
    try:
        deadline = time.monotonic() + 120
        while not ready() and time.monotonic() < deadline:
            time.sleep(poll)
        process.send_signal(signal.SIGINT)
        return process.communicate(timeout=60)[1]
    finally:
        process.kill()


@pytest.mark.parametrize("delay", [0.3, 1.0, 2.5])
def test_sigint_early_exits_130_without_a_traceback(delay: float, tmp_path: Path) -> None:
    """During the imports (``import dreps_gym`` takes ~1 s, torch and SB3 more): 130, one line."""
    process, _ = _compare_process(tmp_path, ["slow"] * 2)
    started = time.monotonic()
    stderr = _interrupt_when(process, lambda: time.monotonic() - started >= delay, poll=0.01)
    assert process.returncode == 130, stderr.decode()[-2000:]
    assert b"Traceback" not in stderr


def test_sigint_late_exits_130_or_finishes(tmp_path: Path) -> None:
    """After the last run is written (the summary and the figure are being made): 130, or 0 if it was
    already done; never killed by the signal, never a traceback."""
    process, out = _compare_process(tmp_path, ["none"] * 2)
    stderr = _interrupt_when(process, lambda: _has_rows(out / "curves.csv", 4), poll=0.05)
    assert process.returncode in (0, 130), stderr.decode()[-2000:]
    assert b"Traceback" not in stderr
    assert len(read_rows(out / "curves.csv")) == 4 * 3


def test_sigint_midway_stops_cleanly_and_keeps_what_finished(tmp_path: Path) -> None:
    process, out = _compare_process(tmp_path, ["slow"] * 6)
    stderr = _interrupt_when(process, lambda: _has_rows(out / "curves.csv", 2), poll=0.2)
    assert process.returncode == 130, stderr.decode()[-2000:]
    assert b"Traceback" not in stderr and b"interrupted" in stderr
    finished = {(r["strategy"], r["seed"]) for r in read_rows(out / "curves.csv")}
    assert finished and len(finished) < 12
    summary = (out / "summary.md").read_text()
    assert "**Interrupted**" in summary and "--resume" in summary
    assert (out / "curves.png").is_file()


def _has_rows(path: Path, runs: int) -> bool:
    return (
        path.is_file()
        and len({tuple(r[:2]) for r in csv.reader(path.open())} - {("strategy", "seed")}) >= runs
    )


def test_resume_skips_finished_runs_and_a_used_folder_is_refused(tmp_path: Path) -> None:
    from trainers.experiments.compare import compare
    from trainers.experiments.config import validate_config

    config = validate_config({**fault_config([], seeds=1), "strategies": {"reps": {}, "random": {}}})
    first = compare(config, tmp_path, jobs=1, progress=False, strategies=["reps"])
    with pytest.raises(ValueError, match="--resume"):
        compare(config, tmp_path, jobs=1, progress=False)
    second = compare(config, tmp_path, jobs=1, progress=False, resume=True)
    assert [r.strategy for r in second] == ["random"]
    rows = read_rows(tmp_path / "curves.csv")
    assert sorted({r["strategy"] for r in rows}) == ["random", "reps"] and len(rows) == 6
    assert sorted(p.name for p in (tmp_path / "tb").iterdir()) == ["random_seed0_1", "reps_seed0_1"]
    again = compare(config, tmp_path, jobs=1, progress=False, overwrite=True, strategies=["reps"])
    assert [r.curve for r in again] == [r.curve for r in first]  # same seed, same numbers
    assert {r["strategy"] for r in read_rows(tmp_path / "curves.csv")} == {"reps"}
    with pytest.raises(ValueError, match="different 'updates'"):
        compare({**config, "updates": 3}, tmp_path, jobs=1, progress=False, resume=True)
    changed = {**config, "strategies": {"reps": {"epsilon": 0.3}, "random": {}}}
    with pytest.raises(ValueError, match=r"different 'strategies\.reps'"):
        compare(changed, tmp_path, jobs=1, progress=False, resume=True)


def test_resume_redoes_runs_whose_rows_are_invalid_and_says_so(tmp_path: Path) -> None:
    """A garbage row, a 2-column row and a NaN reward: those runs are redone, the others kept."""
    from trainers.experiments.compare import compare
    from trainers.experiments.config import validate_config

    config = validate_config({**fault_config([], seeds=2), "strategies": {"reps": {}, "random": {}}})
    first = {(r.strategy, r.seed): r.curve for r in compare(config, tmp_path, jobs=1, progress=False)}
    path = tmp_path / "curves.csv"
    lines = path.read_text().splitlines()
    reps0 = next(i for i, line in enumerate(lines) if line.startswith("reps,0,1,"))
    random1 = next(i for i, line in enumerate(lines) if line.startswith("random,1,2,"))
    lines[reps0] = "reps,0"
    fields = lines[random1].split(",")
    lines[random1] = ",".join([*fields[:4], "nan", *fields[5:]])
    path.write_text("\n".join([*lines, "%%garbage%%,,,", ""]))
    redone = compare(config, tmp_path, jobs=1, progress=False, resume=True)
    assert sorted((r.strategy, r.seed) for r in redone) == [("random", 1), ("reps", 0)]
    assert all(r.curve == first[r.strategy, r.seed] for r in redone)  # same seed, same numbers
    rows = read_rows(path)
    assert len(rows) == 4 * 3 and all(row["reward"] != "nan" for row in rows)
    summary = (tmp_path / "summary.md").read_text()
    assert "## resumed" in summary
    assert "reps seed 0 redone: its rows in curves.csv were invalid (line" in summary
    assert "2 columns instead of 7" in summary and "reward is nan" in summary
    assert "1 row(s) of curves.csv that belong to no run were dropped" in summary
    assert compare(config, tmp_path, jobs=1, progress=False, resume=True) == []  # all valid now


def test_a_second_compare_on_the_same_folder_is_refused(tmp_path: Path) -> None:
    """The first holds ``.compare.lock``; the second gets one line and exit 2, and no row is mixed."""
    config = tmp_path / "faults.yaml"
    config.write_text(yaml.safe_dump(fault_config(["slow"] * 4, seeds=4)), encoding="utf-8")
    out = tmp_path / "out"
    paths = [str(ROOT), str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
    command = [sys.executable, "-m", "dreps_gym", "compare", str(config), "--out", str(out), "--no-progress"]
    first = subprocess.Popen(command, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        lock = out / ".compare.lock"
        while not (lock.is_file() and lock.read_text().startswith("pid")) and time.monotonic() < deadline:
            time.sleep(0.1)
        second = subprocess.run(
            [*command, "--resume"], cwd=tmp_path, env=env, capture_output=True, timeout=120
        )
        _, stderr = first.communicate(timeout=240)
    finally:
        first.kill()
    lines = second.stderr.decode().strip().splitlines()
    assert second.returncode == 2 and len(lines) == 1, second.stderr.decode()[-2000:]
    assert "is in use by another comparison" in lines[0] and ".compare.lock" in lines[0]
    assert first.returncode == 0, stderr.decode()[-2000:]
    rows = read_rows(out / "curves.csv")
    assert len(rows) == 8 * 3 and len({(r["strategy"], r["seed"], r["update"]) for r in rows}) == 24
