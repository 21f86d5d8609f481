"""``compare`` loses nothing: a job that raises, exits, hangs, or a Ctrl-C midway leaves every finished run
on disk and says in ``summary.md`` what failed.

Faults come from a strategy registered through the config's ``plugins`` key (this module is the plugin),
the way a user adds a strategy: no runner internals are patched.
"""

from __future__ import annotations

import contextlib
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

from trainers.experiments.jobs import CSV_COLUMNS
from trainers.strategies import STRATEGIES
from trainers.strategies.base import Strategy

ROOT = Path(__file__).resolve().parents[1]
FAULTS = ("none", "raise", "exit", "hang", "slow", "swallow")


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
        if self.fault == "swallow":  # a library eating Ctrl-C (an ``except BaseException`` in a loop)
            Path(os.environ["FAULTY_MARKER"]).write_text("swallowing", encoding="utf-8")
            for _ in range(600):
                with contextlib.suppress(BaseException):
                    time.sleep(1.0)
        self.n_updates += 1
        self._policy = type(self._policy)(thetas[int(np.argmax(rewards))], self._policy.cov)
        return {}


STRATEGIES.setdefault("faulty", FaultyStrategy)


def fault_config(faults: list[str], seeds: int, updates: int = 2) -> dict[str, Any]:
    return {
        "name": "faults",
        "plugins": [__name__],
        "env": {"id": "dreps_gym/Multimodal2D-v0", "kwargs": {}},
        "n_rollouts": 10,
        "updates": updates,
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

    config = validate_config(fault_config(["none", "raise", "exit", "hang"], seeds=4), allow_plugins=True)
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


#: How the ``dreps-gym`` script starts the command line (the console script pip writes runs this).
SCRIPT = ["-c", "import sys; from trainers.cli import entry; sys.argv[0] = 'dreps-gym'; entry()"]


def _compare_process(
    tmp_path: Path, faults: list[str], command: str = "compare", script: bool = False, updates: int = 2
) -> tuple[subprocess.Popen, Path]:
    """``python -m dreps_gym compare`` (or ``train``; the ``dreps-gym`` script with ``script``) of a fault
    config, started now; returns it and its --out."""
    config = tmp_path / "faults.yaml"
    config.write_text(yaml.safe_dump(fault_config(faults, len(faults), updates)), encoding="utf-8")
    out = tmp_path / "out"
    paths = [str(ROOT), str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
    start = SCRIPT if script else ["-m", "dreps_gym"]
    options = ["--no-progress"] if command == "compare" else ["--strategy", "faulty"]
    argv = [sys.executable, *start, command, str(config), "--out", str(out), "--allow-plugins", *options]
    process = subprocess.Popen(argv, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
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
    """During the imports (the core takes ~0.6 s, torch and SB3 more): 130, no traceback. The ``dreps-gym``
    script's handler is in place a few milliseconds after Python starts; ``python -m dreps_gym`` imports
    the core (which installs no handler) before its entry point runs, so it is tested past that."""
    process, _ = _compare_process(tmp_path, ["slow"] * 2, script=True)
    started = time.monotonic()
    stderr = _interrupt_when(process, lambda: time.monotonic() - started >= delay, poll=0.01)
    assert process.returncode == 130, stderr.decode()[-2000:]
    assert b"Traceback" not in stderr


def _loading_numpy(process: subprocess.Popen) -> bool:
    """True once the process has mapped numpy: ``python -m dreps_gym`` is importing the core."""
    try:
        return "numpy" in Path(f"/proc/{process.pid}/maps").read_text(errors="replace")
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/maps").is_file(), reason="reads /proc/PID/maps (Linux)")
def test_sigint_while_python_m_imports_the_core_exits_130_without_a_traceback(tmp_path: Path) -> None:
    """``python -m dreps_gym`` imports the core before its entry point runs; a Ctrl-C there is 130 too."""
    process, _ = _compare_process(tmp_path, ["slow"] * 2)
    stderr = _interrupt_when(process, lambda: _loading_numpy(process), poll=0.002)
    assert process.returncode == 130, stderr.decode()[-2000:]
    assert b"Traceback" not in stderr and stderr.decode().strip() == "dreps-gym: interrupted"


def test_sigint_during_train_keeps_the_model_and_curve_of_the_finished_updates(tmp_path: Path) -> None:
    """Each update of ``faulty`` (fault "slow") takes a second: interrupted after a few, the run folder
    holds model.zip and curves.csv of those, and the one line says where."""
    process, out = _compare_process(tmp_path, ["slow"], command="train", updates=8)
    run_dir = out / "faults" / "faulty_seed0_1"
    first_update = time.monotonic() + 300.0

    def ready() -> bool:
        nonlocal first_update
        if first_update > time.monotonic() + 200 and any(run_dir.glob("events.out.tfevents.*")):
            first_update = time.monotonic()  # the first update's TensorBoard dump
        return time.monotonic() > first_update + 2.5

    stderr = _interrupt_when(process, ready, poll=0.05).decode()
    assert process.returncode == 130, stderr[-2000:]
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr[-2000:]
    assert lines[0].startswith("dreps-gym: interrupted; what faulty finished") and str(run_dir) in lines[0]
    from trainers.trainer import EpisodicTrainer

    model = EpisodicTrainer.load(run_dir / "model.zip")
    rows = read_rows(run_dir / "curves.csv")
    assert 2 <= model.n_updates < 6 and len(rows) == model.n_updates + 1
    assert [int(r["update"]) for r in rows] == list(range(len(rows)))
    assert int(rows[-1]["rollouts"]) == 10 * model.n_updates
    assert (run_dir / "curve.png").is_file() and (run_dir / "run.json").is_file()


def test_a_swallowed_sigint_still_ends_the_process_with_130(tmp_path: Path) -> None:
    """The strategy catches the ``KeyboardInterrupt`` and goes on; the grace timer (3 s here, 60 s by
    default) ends the process with 130 and one line."""
    config = tmp_path / "faults.yaml"
    config.write_text(yaml.safe_dump(fault_config(["swallow"], seeds=1)), encoding="utf-8")
    marker = tmp_path / "marker"
    paths = [str(ROOT), str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths), "FAULTY_MARKER": str(marker)}
    start = SCRIPT[1].replace("from trainers.cli import entry;", "from trainers import cli;")
    start = start.replace("entry()", "cli.INTERRUPT_GRACE_SECONDS = 3.0; cli.entry()")
    argv = [sys.executable, "-c", start, "train", str(config), "--out", str(tmp_path / "out")]
    argv += ["--allow-plugins", "--strategy", "faulty"]
    process = subprocess.Popen(argv, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    started = time.monotonic()
    stderr = _interrupt_when(process, marker.is_file, poll=0.05).decode()
    assert process.returncode == 130, stderr[-2000:]
    assert stderr.strip().splitlines() == [
        "dreps-gym: interrupted, and still running 3 s later; exiting now"
    ], stderr[-2000:]
    assert time.monotonic() - started < 100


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

    config = validate_config(
        {**fault_config([], seeds=1), "strategies": {"reps": {}, "random": {}}}, allow_plugins=True
    )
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

    config = validate_config(
        {**fault_config([], seeds=2), "strategies": {"reps": {}, "random": {}}}, allow_plugins=True
    )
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
    assert f"2 columns instead of {len(CSV_COLUMNS)}" in summary and "reward is nan" in summary
    assert "1 row(s) of curves.csv that belong to no run were dropped" in summary
    assert compare(config, tmp_path, jobs=1, progress=False, resume=True) == []  # all valid now


def test_a_second_compare_on_the_same_folder_is_refused(tmp_path: Path) -> None:
    """The first holds ``.compare.lock``; the second gets one line and exit 2, and no row is mixed."""
    config = tmp_path / "faults.yaml"
    config.write_text(yaml.safe_dump(fault_config(["slow"] * 4, seeds=4)), encoding="utf-8")
    out = tmp_path / "out"
    paths = [str(ROOT), str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
    command = [
        sys.executable,
        "-m",
        "dreps_gym",
        "compare",
        str(config),
        "--out",
        str(out),
        "--no-progress",
        "--allow-plugins",
    ]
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


HEADER = ",".join(CSV_COLUMNS)
#: Empty score cells after the seven curve columns (the score columns are carried along unchecked).
TAIL = "," * (len(CSV_COLUMNS) - 7)


def _run_rows(name: str, seed: int, rollouts: list[int], walls: list[str] | None = None) -> list[str]:
    """The curves.csv rows of one run: update k at ``rollouts[k]``, wall times ``walls``."""
    walls = walls or [f"{0.1 * k:.4f}" for k in range(len(rollouts))]
    return [
        f"{name},{seed},{k},{r},{-20.0 + k:.10g},{r},{wall}{TAIL}"
        for k, (r, wall) in enumerate(zip(rollouts, walls, strict=True))
    ]


def test_resume_keeps_only_finished_runs_of_this_comparison(tmp_path: Path) -> None:
    """Budget 20 rollouts (10 × 2 updates), strategies reps/random/dreps, seeds 0 and 1."""
    from trainers.experiments.resume import Expected, check_finished_rows

    good = _run_rows("reps", 0, [0, 10, 20])
    rows = [
        *good,
        *_run_rows("reps", 1, [0, 10]),  # cut at a line boundary: update 2 missing
        *_run_rows("ghost", 0, [0, 10, 20]),  # a strategy the config does not have
        *_run_rows("reps", 5, [0, 10, 20]),  # a seed outside --seeds 2
        *_run_rows("random", 0, [0, 10, 20], ["0.0000", "nan", "0.2000"]),
        *_run_rows("random", 1, [0, 10, 20], ["0.0000", "-0.5000", "0.2000"]),
        *_run_rows("dreps", 0, [0, 10, 999999999999999999]),
        *_run_rows("dreps", 1, [0, 10, 20], ["0.0000", "0.3000", "0.2000"]),
    ]
    path = tmp_path / "curves.csv"
    path.write_text("\n".join([HEADER, *rows, ""]), encoding="utf-8")
    kept, notes = check_finished_rows(path, Expected(frozenset({"reps", "random", "dreps"}), 2, 20))
    assert kept == {("reps", 0)}
    text = "\n".join(notes)
    assert "reps seed 1 redone" in text and "not with the update reaching the budget of 20" in text
    assert "random seed 0 redone" in text and "wall_time is nan" in text
    assert "random seed 1 redone" in text and "wall_time is -0.5000" in text
    assert "dreps seed 0 redone" in text and "grow by one batch per update" in text
    assert "dreps seed 1 redone" in text and "its wall_time decreases" in text
    assert "6 row(s) of curves.csv of runs outside this comparison" in text
    assert "'ghost' seed 0" in text and "'reps' seed 5" in text
    assert path.read_text(encoding="utf-8").splitlines() == [HEADER, *good]


def test_resume_redoes_a_run_truncated_at_a_line_boundary(tmp_path: Path) -> None:
    """Through compare: the last row of a finished run is cut off; resuming redoes that run."""
    from trainers.experiments.compare import compare
    from trainers.experiments.config import validate_config

    config = validate_config({**fault_config([], seeds=1), "strategies": {"reps": {}}}, allow_plugins=True)
    (first,) = compare(config, tmp_path, jobs=1, progress=False)
    path = tmp_path / "curves.csv"
    path.write_text("\n".join(path.read_text().splitlines()[:-1]) + "\n")  # updates 0 and 1 remain
    (redone,) = compare(config, tmp_path, jobs=1, progress=False, resume=True)
    assert redone.curve == first.curve and len(read_rows(path)) == 3
    assert "reps seed 0 redone" in (tmp_path / "summary.md").read_text()


def test_summary_escapes_a_pipe_in_a_strategy_name() -> None:
    import re

    from trainers.experiments.compare import headline_markdown, summary_markdown
    from trainers.experiments.plotting import Curve

    columns = {
        "update": np.array([0.0, 1.0]),
        "rollouts": np.array([0.0, 10.0]),
        "reward": np.array([-20.0, -11.0]),
        "wall_time": np.array([0.0, 0.5]),
    }
    curves = [Curve("a|b", 0, columns)]
    config = {**fault_config([], seeds=1), "strategies": {"a|b": {}}}
    for text in (summary_markdown(curves, config, 1.0, 1), headline_markdown(curves, config, 1.0, 1.0, 1)):
        tables = [block.splitlines() for block in text.split("\n\n") if block.startswith("|")]
        assert tables
        for table in tables:  # every row has its header's number of cells: the name is one cell
            assert {len(re.split(r"(?<!\\)\|", line)) for line in table} == {len(re.split(r"\|", table[0]))}
        assert "| a\\|b |" in text


def test_write_atomic_never_writes_through_a_planted_link(tmp_path: Path) -> None:
    from trainers.experiments.resume import write_atomic

    victim = tmp_path / "victim.txt"
    victim.write_text("precious", encoding="utf-8")
    (tmp_path / ".summary.md.tmp").symlink_to(victim)
    write_atomic(tmp_path / "summary.md", "new")
    assert victim.read_text() == "precious" and (tmp_path / "summary.md").read_text() == "new"
