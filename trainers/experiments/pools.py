"""Worker pools for the comparison runner that can end a job: time-outs, dead workers and Ctrl-C.

joblib/loky cannot kill one hanging task, so the local pool owns its worker processes: each serves jobs
over its own pipe, and a job that exceeds its time-out (or a Ctrl-C) ends by terminating that worker and
starting a fresh one. A worker that dies (``os._exit``, a signal, the OOM killer) is noticed through its
process sentinel. The Ray pool does the same with ``ray.wait(timeout=...)`` and ``ray.cancel(force=True)``.

Both yield ``(task, outcome)`` as jobs end, where the outcome is the job's return value or a
:class:`JobFailure`; the caller writes each one down at once.
"""

from __future__ import annotations

import abc
import contextlib
import multiprocessing
import multiprocessing.connection
import os
import signal
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

#: How long a pool sleeps at most between checks of the time-outs (seconds).
_POLL = 0.5


@dataclass
class JobFailure:
    """A job that produced no result: ``kind`` is ``exception``, ``died`` or ``timeout``."""

    strategy: str
    seed: int
    kind: str
    error: str


Task = tuple[Any, ...]  # (config, strategy, seed, tb_dir): the arguments of ``run_job``


def _failure(task: Task, kind: str, error: str) -> JobFailure:
    return JobFailure(str(task[1]), int(task[2]), kind, " ".join(error.split())[:500])


def _describe_exception(err: BaseException) -> str:
    """``Type: message (file:line)`` of the innermost frame: one line for the summary."""
    frames = traceback.extract_tb(err.__traceback__)
    where = f" ({os.path.basename(frames[-1].filename)}:{frames[-1].lineno})" if frames else ""
    return f"{type(err).__name__}: {err}{where}"


class JobPool(abc.ABC):
    """Runs tasks ``function(*task)`` on ``size`` workers at a time."""

    def __init__(self, size: int, function: Callable[..., Any]) -> None:
        self.size, self.function = size, function

    def run(self, tasks: Sequence[Task], timeout: float | None) -> Iterator[tuple[Task, Any]]:
        """Yield ``(task, outcome)`` as each task ends; on any exit (Ctrl-C included) stop the workers."""
        pending = list(reversed(tasks))
        running: dict[Any, tuple[Task, float]] = {}
        try:
            while pending or running:
                while pending and len(running) < self.size:
                    task = pending.pop()
                    running[self._submit(task)] = (task, time.monotonic())
                for handle, outcome in self._collect(running, _POLL):
                    task, _ = running.pop(handle)
                    yield task, outcome
                yield from self._expire(running, timeout)
        finally:
            self._shutdown(running)

    def _expire(
        self, running: dict[Any, tuple[Task, float]], timeout: float | None
    ) -> Iterator[tuple[Task, Any]]:
        if timeout is None:
            return
        now = time.monotonic()
        for handle in [h for h, (_, begun) in running.items() if now - self._begun(h, begun) > timeout]:
            task, _ = running.pop(handle)
            self._kill(handle)
            yield task, _failure(task, "timeout", f"ended after exceeding the job timeout of {timeout:g} s")

    def _begun(self, handle: Any, submitted: float) -> float:
        """When the job really started (a worker's start-up does not count against its time-out)."""
        return submitted

    @abc.abstractmethod
    def _submit(self, task: Task) -> Any: ...

    @abc.abstractmethod
    def _collect(self, running: dict[Any, tuple[Task, float]], wait: float) -> list[tuple[Any, Any]]: ...

    @abc.abstractmethod
    def _kill(self, handle: Any) -> None: ...

    @abc.abstractmethod
    def _shutdown(self, running: dict[Any, tuple[Task, float]]) -> None: ...


# ---------------------------------------------------------------------------------------------- local
def _serve(
    connection: multiprocessing.connection.Connection,
    function: Callable[..., Any],
    warm_up: Callable[[], None] | None,
) -> None:
    """A worker: ignore Ctrl-C (the runner decides), warm up, then run the tasks sent until ``None``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # a worker has nothing to say on stdout, and C code (PyBullet's connect: "argv[0]=") writes there
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
    if warm_up is not None:
        with contextlib.suppress(ImportError):  # a missing extra fails the jobs needing it, with its message
            warm_up()
    with contextlib.suppress(EOFError, OSError):  # the runner went away: nothing left to report to
        while (task := connection.recv()) is not None:
            connection.send(("started", time.monotonic()))
            try:
                outcome = ("ok", function(*task))
            except Exception as err:  # any error of a job is recorded; the pool goes on
                outcome = ("error", _describe_exception(err))
            connection.send(outcome)


#: BLAS thread variables a worker starts with: the jobs are single-threaded numpy on small matrices,
#: which threaded BLAS only slows (3-8x measured on 2 cores: the workers' threads contend), as loky does.
_WORKER_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def _single_threaded_children() -> Iterator[None]:
    """Processes started inside inherit one BLAS thread each (unless the user set a count)."""
    added = [name for name in _WORKER_THREADS if name not in os.environ]
    os.environ.update(dict.fromkeys(added, "1"))
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


class _Worker:
    def __init__(
        self, context: Any, function: Callable[..., Any], warm_up: Callable[[], None] | None
    ) -> None:
        self.connection, child = context.Pipe()
        self.process = context.Process(target=_serve, args=(child, function, warm_up), daemon=True)
        with _single_threaded_children():
            self.process.start()
        child.close()
        self.started_at: float | None = None
        self.stopped = False

    def stop(self, force: bool) -> None:
        self.stopped = True
        if force:
            self.process.kill()
        else:
            try:
                self.connection.send(None)
            except (BrokenPipeError, OSError):
                self.process.kill()
        self.process.join(timeout=5)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.connection.close()

    def exit_reason(self) -> str:
        code = self.process.exitcode
        if code is not None and code < 0:
            return f"the worker process was killed by signal {signal.Signals(-code).name}"
        return f"the worker process exited with code {code}"


class LocalPool(JobPool):
    """Worker processes owned by the pool (``spawn``: no inherited threads or locks), reused across jobs."""

    def __init__(
        self, size: int, function: Callable[..., Any], warm_up: Callable[[], None] | None = None
    ) -> None:
        super().__init__(size, function)
        self._warm_up = warm_up
        self._context = multiprocessing.get_context("spawn")
        self._idle: list[_Worker] = []
        self._all: list[_Worker] = []  # also those between two states when a Ctrl-C arrives

    def _worker(self) -> _Worker:
        if self._idle:
            return self._idle.pop()
        self._all.append(_Worker(self._context, self.function, self._warm_up))
        return self._all[-1]

    def _submit(self, task: Task) -> _Worker:
        worker = self._worker()
        worker.started_at = None
        worker.connection.send(task)
        return worker

    def _begun(self, handle: _Worker, submitted: float) -> float:
        return handle.started_at if handle.started_at is not None else time.monotonic()

    def _collect(self, running: dict[Any, tuple[Task, float]], wait: float) -> list[tuple[Any, Any]]:
        workers: list[_Worker] = list(running)
        waitables = [w.connection for w in workers] + [w.process.sentinel for w in workers]
        ready = set(multiprocessing.connection.wait(waitables, timeout=wait))
        done = []
        for worker in workers:
            outcome = self._read(worker, running[worker][0], ready)
            if outcome is not None:
                done.append((worker, outcome))
        return done

    def _read(self, worker: _Worker, task: Task, ready: set[Any]) -> Any:
        while worker.connection in ready and worker.connection.poll():
            try:
                kind, value = worker.connection.recv()
            except (EOFError, OSError):
                break
            if kind == "started":
                worker.started_at = value
                continue
            self._idle.append(worker)
            return value if kind == "ok" else _failure(task, "exception", value)
        if worker.process.sentinel in ready or not worker.process.is_alive():
            worker.process.join(timeout=5)
            reason = worker.exit_reason()
            worker.stop(force=True)
            return _failure(task, "died", reason)
        return None

    def _kill(self, handle: _Worker) -> None:
        handle.stop(force=True)

    def _shutdown(self, running: dict[Any, tuple[Task, float]]) -> None:
        for worker in self._all:
            if not worker.stopped:
                worker.stop(force=worker not in self._idle)
        self._idle.clear()
        self._all.clear()


# ---------------------------------------------------------------------------------------------- ray
class RayPool(JobPool):
    """Ray tasks (``RAY_ADDRESS``, else a local Ray with ``size`` CPUs), at most ``size`` in flight."""

    def __init__(self, size: int, function: Callable[..., Any]) -> None:
        super().__init__(size, function)
        import ray

        if not ray.is_initialized():
            address = os.environ.get("RAY_ADDRESS")
            ray.init(address=address, num_cpus=None if address else size, include_dashboard=False)
        self._ray = ray
        self._remote = ray.remote(max_retries=0)(function)

    def _submit(self, task: Task) -> Any:
        return self._remote.remote(*task)

    def _collect(self, running: dict[Any, tuple[Task, float]], wait: float) -> list[tuple[Any, Any]]:
        ready, _ = self._ray.wait(list(running), num_returns=len(running), timeout=wait)
        return [(ref, self._get(ref, running[ref][0])) for ref in ready]

    def _get(self, ref: Any, task: Task) -> Any:
        from ray.exceptions import RayTaskError, TaskCancelledError, WorkerCrashedError

        try:
            return self._ray.get(ref)
        except RayTaskError as err:
            cause = err.cause if isinstance(err.cause, BaseException) else err
            return _failure(task, "exception", f"{type(cause).__name__}: {cause}")
        except (WorkerCrashedError, TaskCancelledError) as err:
            return _failure(task, "died", f"the Ray worker died ({type(err).__name__})")

    def _kill(self, handle: Any) -> None:
        self._ray.cancel(handle, force=True)

    def _shutdown(self, running: dict[Any, tuple[Task, float]]) -> None:
        for ref in running:
            self._ray.cancel(ref, force=True)


BACKENDS = ("local", "ray")


def make_pool(
    backend: str, size: int, function: Callable[..., Any], warm_up: Callable[[], None] | None = None
) -> JobPool:
    """The pool of ``backend`` running ``function`` (a module-level function, so that workers can import
    it); a local worker first calls ``warm_up`` (imports a job needs, so that a worker's start-up is not
    charged to its first job's wall time). ``loky`` is the old name of ``local``."""
    if backend in ("local", "loky"):
        return LocalPool(size, function, warm_up)
    if backend == "ray":
        return RayPool(size, function)
    raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")


def progress_bar(total: int, enabled: bool, unit: str) -> Any:
    """A tqdm bar over ``total`` units (the comparison runner counts rollouts, not jobs, so that its rate
    and ETA do not depend on which strategies finished first); None when disabled or empty."""
    if not enabled or total == 0:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=f"{unit}s", unit=unit, unit_scale=True, smoothing=0.05)
