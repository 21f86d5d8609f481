"""The comparison runner: every strategy of a config × seeds, in parallel, without losing a finished run.

Outputs in ``out``:

- ``tb/``: one TensorBoard run per (strategy, seed), ``<strategy>_seed<N>_1``, ours and SB3's side by side;
- ``curves.csv``: :data:`~trainers.experiments.jobs.CSV_COLUMNS` — the reward of the policy mean after
  each update, update 0 being the initial policy mean (for every strategy, SB3 agents included);
  ``env_steps`` counts underlying environment steps (= rollouts on one-step envs), ``wall_time`` the
  seconds since the run started, worker start-up excluded; the policy mean's scores on a step env; the
  best sampled return so far. Each run's rows are appended in one locked write as soon as it finishes
  (:func:`~trainers.experiments.jobs.append_curve`, the one writer; ``plotting.read_curves`` the reader);
- ``failures.csv``: ``strategy, seed, kind, error`` of every job that raised, died or timed out;
- ``curves.png``: median and inter-quartile band per strategy (see :mod:`trainers.experiments.plotting`);
- ``summary.md``: per strategy, success count, final reward, rollouts and env steps to the threshold (of
  the policy mean, and rollouts of the best sample), wall time; then the
  failed jobs and, after an interruption, the runs still missing. Rewritten after every finished run;
- ``headline.md``: the same figures as one sentence and one table with no heading, the fragment README
  shows in a results block (``dreps-gym docs`` copies it there);
- ``run.json``: the config the folder was run with (``--resume`` checks it) and the reference rewards
  (optimum, demonstration) the figures draw, for ``plot``.

A folder that already holds these outputs is refused unless ``resume`` (skip the runs already in
``curves.csv``, redo the others) or ``overwrite`` (delete the old outputs first), so TensorBoard never
mixes two invocations' runs under different ``_<k>`` suffixes.

Jobs run in worker processes owned by the runner (``backend="local"``), which it can kill: a job over
``job_timeout`` seconds, or all of them on Ctrl-C. ``backend="ray"`` runs them as Ray tasks
(``RAY_ADDRESS``, else a local Ray) with the same timeout through ``ray.wait`` and ``ray.cancel``.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import io
import json
import math
import os
import resource
import shutil
import stat
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from trainers.experiments.folders import (
    append_rows,
    csv_text,
    output_folder,
    read_run_json,
    write_run_json,
)
from trainers.experiments.jobs import (
    RunResult,
    append_curve,
    panel_of,
    reference_record,
    rollouts_to,
    run_job,
    warm_up,
)
from trainers.experiments.plotting import Curve, plot_panels, read_curves
from trainers.experiments.pools import JobFailure, JobPool, make_pool, progress_bar
from trainers.experiments.resume import Expected, check_finished_rows, write_atomic

QUICK_SEEDS = 2
QUICK_UPDATES = 4
FAILURE_COLUMNS = ("strategy", "seed", "kind", "error")
OUTPUTS = ("tb", "curves.csv", "curves.png", "summary.md", "headline.md", "failures.csv", "run.json")
#: Held (``flock``) by the comparison writing into a folder: a second one given the same folder is refused.
LOCK_FILE = ".compare.lock"
#: The config keys a resumed folder must share with the config it is continued with.
_RUN_KEYS = ("env", "n_rollouts", "updates", "init_std", "init_mean", "threshold", "evaluation")


# ---------------------------------------------------------------------------------------------- runner
def quick_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """The config cut to a smoke test: few seeds and updates (what ``--quick`` and the tests use)."""
    quick = dict(config)
    quick["seeds"] = min(config["seeds"], QUICK_SEEDS)
    quick["updates"] = min(config["updates"], QUICK_UPDATES)
    return quick


def default_strategies(config: Mapping[str, Any]) -> list[str]:
    """The config's strategies minus the SB3 agents (opt-in: they cost minutes per run on the WAM tasks)."""
    from trainers.experiments.baselines import SB3_AGENTS

    return [name for name in config["strategies"] if name not in SB3_AGENTS]


def compare(
    config: Mapping[str, Any],
    out: str | Path,
    seeds: int | None = None,
    jobs: int = 2,
    backend: str = "local",
    progress: bool = True,
    strategies: Iterable[str] | None = None,
    job_timeout: float | None = None,
    resume: bool = False,
    overwrite: bool = False,
) -> list[RunResult]:
    """Run every (strategy, seed) job of ``config`` not yet in ``out`` and write the outputs into ``out``.

    ``strategies`` defaults to every strategy of the config (the CLI leaves out the SB3 agents). On
    Ctrl-C the workers are stopped, the summary and figure of what finished are written, and the
    ``KeyboardInterrupt`` is raised again. Returns the runs finished by this call.
    """
    names = _check_strategies(config, strategies)
    n_seeds = _positive_int(config["seeds"] if seeds is None else seeds, "seeds")
    jobs = _positive_int(jobs, "jobs")
    if job_timeout is not None and not (isinstance(job_timeout, (int, float)) and job_timeout > 0):
        raise ValueError(f"job_timeout must be a positive number of seconds, got {job_timeout!r}")
    out = Path(out)
    with _exclusive(out):
        return _compare(config, out, names, n_seeds, jobs, backend, progress, job_timeout, resume, overwrite)


def _compare(
    config: Mapping[str, Any],
    out: Path,
    names: list[str],
    n_seeds: int,
    jobs: int,
    backend: str,
    progress: bool,
    job_timeout: float | None,
    resume: bool,
    overwrite: bool,
) -> list[RunResult]:
    done, notes = _prepare_out(out, config, resume, overwrite, n_seeds)
    # seed-major order: every strategy gets runs early (an interruption leaves comparable data) and the
    # progress bar's rate mixes cheap and costly strategies
    tasks = [(name, seed) for seed in range(n_seeds) for name in names if (name, seed) not in done]
    for name, seed in tasks:  # leftovers of an interrupted attempt would shift the TensorBoard suffix
        for stale in (out / "tb").glob(f"{name}_seed{seed}_*"):
            shutil.rmtree(stale)
    runner = _Runner(config, out, names, jobs, progress, notes)
    try:
        runner.run(tasks, make_pool(backend, jobs, run_job, warm_up), job_timeout)
    except KeyboardInterrupt:
        runner.finish(interrupted=True)
        raise
    runner.finish(interrupted=False)
    return sorted(runner.results, key=lambda r: (names.index(r.strategy), r.seed))


def _positive_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def _check_strategies(config: Mapping[str, Any], strategies: Iterable[str] | None) -> list[str]:
    names = list(config["strategies"]) if strategies is None else list(dict.fromkeys(strategies))
    unknown = sorted(set(names) - set(config["strategies"]))
    if unknown:
        raise ValueError(f"strategies not in the config: {', '.join(unknown)}")
    if not names:
        raise ValueError("strategies must name at least one strategy of the config")
    return names


def _run_record(config: Mapping[str, Any]) -> dict[str, Any]:
    record = {"name": config["name"], **{key: config.get(key) for key in _RUN_KEYS}}
    return {**record, "strategies": dict(config["strategies"])}


def _changed_key(before: Mapping[str, Any], now: Mapping[str, Any]) -> str | None:
    """The first setting a resumed folder was run with that the config now changes, if any."""
    changed = [key for key in _RUN_KEYS if before.get(key) != now[key]]
    old = before.get("strategies") or {}
    changed += [
        f"strategies.{name}"
        for name in now["strategies"]
        if name in old and old[name] != now["strategies"][name]
    ]
    return changed[0] if changed else None


def _prepare_out(
    out: Path, config: Mapping[str, Any], resume: bool, overwrite: bool, n_seeds: int
) -> tuple[set[tuple[str, int]], list[str]]:
    """Make ``out`` ready; return the (strategy, seed) runs already done there (only with ``resume``)
    and what resuming had to say about the rows it found (see :func:`check_finished_rows`): runs of
    the config's strategies and seeds ``0..n_seeds-1`` only."""
    if resume and overwrite:
        raise ValueError("resume and overwrite exclude each other")
    existing = [name for name in OUTPUTS if (out / name).exists()]
    if existing and not (resume or overwrite):
        raise ValueError(
            f"out: {out} already holds a comparison ({', '.join(existing)}); pass --resume to continue it "
            "or --overwrite to replace it"
        )
    if overwrite:
        for name in existing:
            path = out / name
            shutil.rmtree(path) if path.is_dir() else path.unlink()
    out.mkdir(parents=True, exist_ok=True)
    record = _run_record(config)
    meta = out / "run.json"
    if resume and meta.is_file():
        before = read_run_json(meta)
        changed = _changed_key(before, json.loads(json.dumps(record)))  # as JSON: tuples become lists
        if changed:
            raise ValueError(f"resume: {out} was run with a different {changed!r}; use another --out")
        record["strategies"] = {**before.get("strategies", {}), **record["strategies"]}  # keep the others'
    record.update(reference_record(config))
    write_run_json(meta, record)
    csv_path = out / "curves.csv"
    if not resume or not csv_path.is_file():
        return set(), []
    _drop_torn_line(csv_path)
    budget = config["n_rollouts"] * config["updates"]
    return check_finished_rows(csv_path, Expected(frozenset(config["strategies"]), n_seeds, budget))


@contextlib.contextmanager
def _exclusive(out: Path) -> Iterator[None]:
    """Hold ``out``'s lock file for the whole comparison; refuse if another process holds it."""
    output_folder(out, "out")
    with _open_lock(out / LOCK_FILE) as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            raise ValueError(
                f"out: {out} is in use by another comparison ({holder}, lock {out / LOCK_FILE}); wait for it "
                "to finish or choose another --out"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()}\n")
        handle.flush()
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _open_lock(path: Path) -> io.TextIOWrapper:
    """The lock file, opened without following a link (``O_NOFOLLOW``) and only when it is a plain file:
    the pid written into it must never land in a file a link points to.

    ``O_EXCL`` is not used: the file outlives the comparison that made it (a killed run cannot remove
    it), and the ``flock`` on it, not its existence, is the lock.
    """
    try:
        descriptor = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK, 0o644)
    except OSError as err:
        if err.errno == errno.ELOOP:
            raise ValueError(
                f"out: the lock file {path} is a symbolic link, never followed; remove it"
            ) from None
        raise ValueError(f"out: cannot open the lock file {path} ({err.strerror})") from None
    if not stat.S_ISREG(os.fstat(descriptor).st_mode):
        os.close(descriptor)
        raise ValueError(f"out: the lock file {path} is not a plain file; remove it")
    return io.TextIOWrapper(io.FileIO(descriptor, "r+"), encoding="utf-8")


def _drop_torn_line(path: Path) -> None:
    """Cut a half-written last line (a run killed mid-append cannot happen, a disk full can)."""
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with path.open("r+b") as handle:
            handle.truncate(data.rfind(b"\n") + 1)


class _Runner:
    """Schedules the jobs on a pool and writes each outcome the moment it arrives."""

    def __init__(
        self,
        config: Mapping[str, Any],
        out: Path,
        names: list[str],
        jobs: int,
        progress: bool,
        notes: list[str],
    ) -> None:
        self.config, self.out, self.names, self.jobs, self.progress = config, out, names, jobs, progress
        self.notes = notes
        self.results: list[RunResult] = []
        self.failures: list[JobFailure] = []
        self.missing: list[tuple[str, int]] = []
        self.started, self.cpu_started = time.perf_counter(), cpu_seconds()
        self.tb_dir = str(out / "tb")
        (out / "failures.csv").write_text(csv_text([], FAILURE_COLUMNS), encoding="utf-8")

    def run(self, tasks: list[tuple[str, int]], pool: JobPool, job_timeout: float | None) -> None:
        rollouts_per_job = self.config["n_rollouts"] * self.config["updates"]
        bar = progress_bar(len(tasks) * rollouts_per_job, self.progress, "rollout")
        self.missing = list(tasks)
        outcomes = pool.run([(self.config, name, seed, self.tb_dir) for name, seed in tasks], job_timeout)
        try:
            for task, outcome in outcomes:
                self.missing.remove((task[1], task[2]))
                self._record(outcome)
                if bar is not None:
                    bar.update(rollouts_per_job)
                    bar.set_postfix_str(f"{len(self.results)} done, {len(self.failures)} failed")
        finally:
            outcomes.close()  # stops the workers now, also when the interrupt came while recording
            if bar is not None:
                bar.close()

    def _record(self, outcome: RunResult | JobFailure) -> None:
        if isinstance(outcome, JobFailure):
            self.failures.append(outcome)
            append_rows(self.out / "failures.csv", _failure_rows(outcome))
        else:
            self.results.append(outcome)
            append_curve(self.out / "curves.csv", outcome)
        self._write_summary()

    def _write_summary(self, interrupted: bool = False) -> list[Curve]:
        path = self.out / "curves.csv"
        curves = read_curves(path) if path.is_file() else []
        text = summary_markdown(
            curves,
            self.config,
            time.perf_counter() - self.started,
            self.jobs,
            failures=self.failures,
            missing=self.missing if interrupted else (),
            notes=self.notes,
        )
        write_atomic(self.out / "summary.md", text)
        return curves

    def finish(self, interrupted: bool) -> None:
        """summary.md, then (the workers have stopped, so their CPU time is known) headline.md, curves.png."""
        curves = self._write_summary(interrupted)
        if curves:
            times = (time.perf_counter() - self.started, cpu_seconds() - self.cpu_started)
            write_atomic(self.out / "headline.md", headline_markdown(curves, self.config, *times, self.jobs))
            meta = read_run_json(self.out / "run.json")
            panel = panel_of(self.config["name"], curves, meta)
            plot_panels([panel], self.out / "curves.png", order=self.names)


# ---------------------------------------------------------------------------------------------- outputs
def _failure_rows(failure: JobFailure) -> list[list[Any]]:
    return [[failure.strategy, failure.seed, failure.kind, failure.error]]


def summary_markdown(
    curves: Sequence[Curve],
    config: Mapping[str, Any],
    elapsed: float,
    jobs: int,
    failures: Sequence[JobFailure] = (),
    missing: Sequence[tuple[str, int]] = (),
    notes: Sequence[str] = (),
) -> str:
    """The Markdown summary of the runs in ``curves`` (all of the folder's, resumed ones included);
    ``notes`` (what ``--resume`` found and redid) close it."""
    threshold = config.get("threshold")
    lines = [
        f"# {config['name']}: comparison",
        "",
        f"{config['n_rollouts']} rollouts per update, {config['updates']} updates, "
        f"env `{config['env']['id']}` {config['env']['kwargs'] or ''}; "
        + _scoring(
            curves,
            config,
            "success = final {what} ≥ {threshold}.",
            "no success threshold: compare the final {what}s and the curves.",
        ),
        f"Wall time of this invocation {elapsed:.1f} s with {jobs} parallel jobs; per run it excludes worker "
        "start-up.",
        "",
        f"| strategy | runs | success | final {_what(curves)} (median [IQR]) "
        f"| final {_what(curves)} (mean ± std) "
        "| median rollouts to threshold | median env steps to threshold "
        "| median rollouts to threshold, best sample | wall time per run (s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    groups = _grouped(curves, list(config["strategies"]))
    lines += [_summary_row(name, runs, threshold) for name, runs in groups.items()]
    lines += _unsuccessful_lines(groups, threshold)
    lines += _failure_lines(failures, missing)
    if notes:
        lines += ["", "## resumed", "", *(f"- {note}" for note in notes)]
    return "\n".join([*lines, ""])


def _what(curves: Sequence[Curve]) -> str:
    """What the figures of a folder are: scores on a step env, rewards of the policy mean elsewhere."""
    return "score" if curves and all(curve.evaluated for curve in curves) else "reward"


def _scoring(curves: Sequence[Curve], config: Mapping[str, Any], with_threshold: str, without: str) -> str:
    """The success rule's words: on the reward of the policy mean, or on its score when it was evaluated
    on a step env (then also how: episodes and interval)."""
    threshold = config.get("threshold")
    if not curves or not all(curve.evaluated for curve in curves):
        what = "reward of the policy mean"
        return (with_threshold if threshold is not None else without).format(what=what, threshold=threshold)
    plan = config.get("evaluation") or {}
    how = (
        f"a score is the policy mean's mean return over {plan.get('n_episodes')} evaluation episodes "
        f"every {plan.get('every')} rollouts, {plan.get('final_episodes')} for the last policy; "
    )
    return how + (with_threshold if threshold is not None else without).format(
        what="score", threshold=threshold
    )


def _grouped(curves: Iterable[Curve], order: Sequence[str]) -> dict[str, list[Curve]]:
    """Runs per strategy, strategies in ``order`` (then any others), runs by seed."""
    groups: dict[str, list[Curve]] = {}
    for curve in curves:
        groups.setdefault(curve.strategy, []).append(curve)
    ranked = sorted(groups, key=lambda name: order.index(name) if name in order else len(order))
    return {name: sorted(groups[name], key=lambda c: c.seed) for name in ranked}


def _summary_row(name: str, runs: list[Curve], threshold: float | None) -> str:
    cells = _cells(runs, threshold)
    return (
        f"| {markdown_cell(name)} | {len(runs)} | " + " | ".join(cells[key] for key in _SUMMARY_CELLS) + " |"
    )


def markdown_cell(text: str) -> str:
    """``text`` as one table cell: a ``|`` (a plugin may name a strategy so) would start another cell,
    a line break end the row."""
    return " ".join(str(text).split()).replace("|", "\\|")


_SUMMARY_CELLS = ("success", "median", "mean", "rollouts", "steps", "best", "wall")
_HEADLINE_CELLS = ("success", "median", "rollouts", "wall")


def _cells(runs: list[Curve], threshold: float | None) -> dict[str, str]:
    """A strategy's figures over its runs, formatted: summary.md and headline.md show them alike.

    On a step env every figure is of the scores (evaluation means, :meth:`Curve.scored`), but the best
    sample's, which is of every update's samples."""
    best = _median_to(runs, "best_sample", "rollouts", threshold)
    runs = [run.scored() for run in runs]
    finals = np.array([run.reward[-1] for run in runs])
    success = f"{int(np.sum(finals >= threshold))}/{len(runs)}" if threshold is not None else "–"
    walls = [run.columns["wall_time"][-1] for run in runs if "wall_time" in run.columns]
    q1, median, q3 = np.percentile(finals, [25, 50, 75])
    return {
        "success": success,
        "median": f"{median:.4g} [{q1:.4g}, {q3:.4g}]",
        "mean": f"{finals.mean():.4g} ± {finals.std():.2g}",
        "rollouts": _median_to(runs, "reward", "rollouts", threshold),
        "steps": _median_to(runs, "reward", "env_steps", threshold),
        "best": best,
        "wall": f"{np.mean(walls):.2f}" if walls else "–",
    }


def _median_to(runs: list[Curve], key: str, x: str, threshold: float | None) -> str:
    """The median over ``runs`` of column ``x`` where column ``key`` first reaches ``threshold``
    (∞ when that median run never reached it), formatted; "–" without a threshold or when a run lacks
    either column (an SB3 agent has no best sample, an old file no env steps)."""
    if threshold is None or not all(key in run.columns and x in run.columns for run in runs):
        return "–"
    if not all(np.any(~np.isnan(run.columns[key])) for run in runs):
        return "–"
    hits = [rollouts_to(run.columns[x].tolist(), run.columns[key].tolist(), threshold) for run in runs]
    median = float(np.median(hits))
    return "∞" if math.isinf(median) else f"{median:g}"


def cpu_seconds() -> float:
    """CPU time of this process and of its finished child processes (the local pool's workers)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def headline_markdown(
    curves: Sequence[Curve], config: Mapping[str, Any], elapsed: float, cpu: float, jobs: int
) -> str:
    """README's view of a comparison (``headline.md``): one sentence of settings and times, one table.

    No heading, so that README can show it verbatim in a results block (``dreps-gym docs``).
    """
    threshold = config.get("threshold")
    groups = _grouped(curves, list(config["strategies"]))
    seeds = len({curve.seed for curve in curves})
    success = _scoring(curves, config, "success: final {what} ≥ {threshold}", "no success threshold")
    lines = [
        f"`{config['name']}`: {seeds} seeds, {config['n_rollouts']} rollouts per update, {config['updates']} "
        f"updates, env `{config['env']['id']}`; {success}. Wall time {elapsed:.0f} s with {jobs} parallel "
        f"job{'s' * (jobs != 1)} on {os.cpu_count()} cores; CPU time {cpu:.0f} s (this process and its local "
        "worker processes, start-up included).",
        "",
        f"| strategy | success | final {_what(curves)}, median [IQR] | median rollouts to the threshold "
        "| wall time per run (s) |",
        "|---|---|---|---|---|",
    ]
    for name, runs in groups.items():
        cells = _cells(runs, threshold)
        lines.append(f"| {markdown_cell(name)} | " + " | ".join(cells[key] for key in _HEADLINE_CELLS) + " |")
    return "\n".join([*lines, ""])


def _unsuccessful_lines(groups: Mapping[str, list[Curve]], threshold: float | None) -> list[str]:
    """Mean final reward of the runs below the threshold (the paper quotes it for the bottle task)."""
    if threshold is None:
        return []
    lines = ["", "| strategy | unsuccessful runs | mean final reward of those |", "|---|---|---|"]
    for name, runs in groups.items():
        finals = [run.scored().reward[-1] for run in runs]
        below = [final for final in finals if not final >= threshold]
        mean = f"{np.mean(below):.3f}" if below else "–"
        lines.append(f"| {markdown_cell(name)} | {len(below)} | {mean} |")
    return lines


def _failure_lines(failures: Sequence[JobFailure], missing: Sequence[tuple[str, int]]) -> list[str]:
    lines = ["", "## failures", ""]
    if not failures:
        lines.append("No job failed.")
    else:
        lines += ["| strategy | seed | kind | error |", "|---|---|---|---|"]
        lines += [
            f"| {markdown_cell(f.strategy)} | {f.seed} | {f.kind} | {f.error.replace('|', '/')} |"
            for f in failures
        ]
    if missing:
        shown = ", ".join(f"{name} seed {seed}" for name, seed in missing)
        lines += ["", f"**Interrupted**: {len(missing)} runs not finished ({shown}); continue with --resume."]
    return lines
