"""Where independent tasks run: worker processes here, or a Dask cluster. Appendix A.

Training runs, closed-loop runs and dataset collections are independent, seeded tasks: each
gives the same bytes in any process, so the results depend neither on the executor nor on the
number of workers (tested). An :class:`Executor` maps a module-level function over tasks:

* :class:`LocalExecutor` (``local``, the default): spawned worker processes on this machine,
  nothing to start. With one worker the tasks run in the calling process.
* :class:`DaskExecutor` (``dask``): Dask distributed. ``scheduler="local"`` starts a
  ``LocalCluster`` sized to the machine; ``scheduler="tcp://host:8786"`` submits to a running
  cluster (``dask scheduler`` and ``dask worker tcp://host:8786``). Workers must see the same
  results folder (a shared file system): tasks read their datasets from it and write their
  results through it.

Both executors share one contract:

* results come back in the order of the tasks; a task that raises is retried ``retries`` times,
  then returned as a :class:`TaskFailure` (its error and traceback), and the other tasks go on;
* a task whose worker dies (killed, out of memory) is resubmitted, up to
  :data:`MAX_WORKER_DEATHS` times;
* Ctrl-C (``KeyboardInterrupt``) stops every worker within seconds and is raised again in the
  caller; a worker whose client is gone (the main process killed) stops before it writes
  anything more, so a rerun resumes from complete files only.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

__all__ = [
    "EXECUTORS",
    "MAX_WORKER_DEATHS",
    "DaskExecutor",
    "Executor",
    "LocalExecutor",
    "TaskError",
    "TaskFailure",
    "local_executor",
    "make_executor",
    "raise_failures",
    "shared_local_workers",
    "sigint_held",
]

EXECUTORS: tuple[str, ...] = ("local", "dask")
"""The executors :func:`make_executor` builds."""

MAX_WORKER_DEATHS: int = 3
"""Times a task is resubmitted after its worker died, before it counts as failed (Dask's
``distributed.scheduler.allowed-failures`` default, so both executors agree)."""

_POLL_SECONDS = 0.2
"""How often the local executor looks at its workers while it waits for results."""


@dataclass(frozen=True)
class TaskFailure:
    """A task that raised on every attempt (or whose workers kept dying).

    Attributes:
        index: Its position in the tasks.
        label: Its name (a run's name in the store, say).
        error: The exception on one line, ``Type: message``.
        traceback: The worker's traceback of the last attempt.
        attempts: How many times it ran.
    """

    index: int
    label: str
    error: str
    traceback: str
    attempts: int


class TaskError(RuntimeError):
    """Raised by :func:`raise_failures` when tasks failed; names the first and counts them.

    Its message is one line (the count, the first task's label and its error); the worker's
    traceback is :attr:`traceback`, which ``sfdqn --debug`` prints.
    """

    def __init__(self, message: str, traceback: str = "") -> None:
        super().__init__(message)
        self.traceback = traceback


def raise_failures(results: Sequence[Any], what: str) -> list[Any]:
    """``results`` unchanged if no task failed; else a :class:`TaskError` naming the first."""
    failures = [r for r in results if isinstance(r, TaskFailure)]
    if failures:
        first = failures[0]
        raise TaskError(
            f"{len(failures)} of {len(results)} {what} failed; first, {first.label}: {first.error}",
            first.traceback,
        )
    return list(results)


class Executor(Protocol):
    """Maps a module-level function over independent tasks (see the module docstring)."""

    name: str
    workers: int

    def map(
        self,
        fn: Callable[[Any], Any],
        tasks: Sequence[Any],
        *,
        labels: Sequence[str] | None = None,
        retries: int = 0,
        desc: str = "tasks",
        progress: bool = True,
    ) -> list[Any]:
        """``[fn(t) for t in tasks]``, each result or a :class:`TaskFailure`, in task order."""
        ...

    def close(self) -> None:
        """Release the workers (and a cluster this executor started)."""
        ...


def make_executor(
    kind: str = "local", *, workers: int | None = None, scheduler: str | None = None
) -> Executor:
    """The executor called ``kind``.

    Args:
        kind: ``local`` or ``dask``.
        workers: Processes at a time (local; default: the cores), or the workers of the
            ``LocalCluster`` (dask with ``scheduler="local"``; default: the cores). A remote
            cluster has the workers it was started with: pass None.
        scheduler: For ``dask``: ``local`` (the default) or a scheduler address
            ``tcp://host:port``. Not for ``local``.

    Raises:
        ValueError: An unknown kind, a bad worker count or scheduler address, or ``workers``
            with a remote scheduler.
    """
    check_executor(kind, workers=workers, scheduler=scheduler)
    if kind == "local":
        return LocalExecutor(os.cpu_count() or 1 if workers is None else workers)
    return DaskExecutor("local" if scheduler is None else scheduler, workers=workers)


def check_executor(kind: str, *, workers: int | None = None, scheduler: str | None = None) -> None:
    """Refuse what :func:`make_executor` would refuse, without starting anything.

    A command calls it before any work (and before finding its results current), so a bad
    ``--executor``, ``--workers`` or ``--scheduler`` is an error even when nothing would run.
    """
    if kind not in EXECUTORS:
        raise ValueError(f"unknown executor {kind!r}: choose one of {EXECUTORS}")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if kind == "local":
        if scheduler is not None:
            raise ValueError("--scheduler is for the dask executor; the local one needs none")
        return
    if scheduler is not None and not _scheduler_address(scheduler):
        raise ValueError(
            f"scheduler must be 'local' or an address like tcp://host:8786, got {scheduler!r}"
        )
    if scheduler not in (None, "local") and workers is not None:
        raise ValueError(
            "--workers sizes a LocalCluster; a running cluster has the workers it was "
            "started with (dask worker --nworkers)"
        )


def _scheduler_address(scheduler: object) -> bool:
    """``local``, or ``tcp://host:port`` (``tls://``, ``inproc://``) with a port in 1..65535."""
    if not isinstance(scheduler, str):
        return False
    if scheduler == "local":
        return True
    if scheduler.startswith("inproc://"):
        return True
    for prefix in ("tcp://", "tls://"):
        if scheduler.startswith(prefix):
            host, _, port = scheduler[len(prefix) :].rpartition(":")
            return bool(host) and port.isdigit() and 1 <= int(port) <= 65535
    return False


def _labelled(tasks: Sequence[Any], labels: Sequence[str] | None) -> tuple[list[Any], list[str]]:
    """The tasks as a list, and a label for each (its index by default)."""
    tasks = list(tasks)
    labels = [str(i) for i in range(len(tasks))] if labels is None else list(labels)
    if len(labels) != len(tasks):
        raise ValueError(f"{len(labels)} labels for {len(tasks)} tasks")
    return tasks, labels


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or "no message"
    return f"{type(exc).__name__}: {text}"


# ------------------------------------------------------------------------------- local
_SHARED: list[LocalExecutor] = []  # the innermost shared_local_workers executor last


@contextlib.contextmanager
def shared_local_workers(workers: int) -> Iterator[LocalExecutor]:
    """One warm :class:`LocalExecutor` of ``workers`` processes for every stage inside.

    While it is open, :func:`local_executor` with the same number of workers hands out this
    executor instead of starting new processes: a pipeline of stages (collections, training
    pools, closed-loop runs) then spawns its workers and imports their modules once. The tasks
    run the same either way (each is seeded and single-threaded).
    """
    executor = LocalExecutor(workers)
    _SHARED.append(executor)
    try:
        yield executor
    finally:
        _SHARED.remove(executor)
        executor.close()


@contextlib.contextmanager
def local_executor(workers: int) -> Iterator[LocalExecutor]:
    """The open :func:`shared_local_workers` executor of ``workers`` processes, else a new one.

    A new one is closed on exit; the shared one stays warm for the next stage.
    """
    if _SHARED and _SHARED[-1].workers == workers:
        yield _SHARED[-1]
        return
    with LocalExecutor(workers) as executor:
        yield executor


class LocalExecutor:
    """Spawned worker processes on this machine (one task each at a time); see the module.

    Workers ignore SIGINT (the terminal sends it to the whole process group): the main process
    alone decides, terminating every worker on ``KeyboardInterrupt``. A terminated worker
    raises ``SystemExit`` where it is, so a file it was writing atomically is removed, not left
    half-written. Each worker also watches its parent and ends the same way when the parent is
    gone, so no worker goes on writing results after the main process was killed. The workers
    start with the first :meth:`map` that needs them and serve every later one (their imports
    and datasets stay warm) until :meth:`close`; use the executor as a context manager.
    """

    name = "local"

    def __init__(self, workers: int = 1) -> None:
        """``workers`` processes at a time; one runs every task in the calling process."""
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be a positive integer, got {workers!r}")
        self.workers = workers
        self._pool: _Pool | None = None

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """End the worker processes (they finish no task: call it between maps)."""
        if self._pool is not None:
            pool, self._pool = self._pool, None
            pool.stop()

    def __del__(self) -> None:
        self.close()

    def map(
        self,
        fn: Callable[[Any], Any],
        tasks: Sequence[Any],
        *,
        labels: Sequence[str] | None = None,
        retries: int = 0,
        desc: str = "tasks",
        progress: bool = True,
    ) -> list[Any]:
        """``[fn(t) for t in tasks]`` (results or :class:`TaskFailure`) in task order."""
        tasks, labels = _labelled(tasks, labels)
        workers = min(self.workers, len(tasks))
        if workers <= 1:
            return self._serial(fn, tasks, labels, retries, desc, progress)
        if self._pool is None:
            self._pool = _Pool(self.workers)
        try:
            return self._pool.run(fn, tasks, labels, retries, desc, progress)
        except BaseException:  # Ctrl-C, or an error of the pool itself: no worker goes on
            self.close()
            raise

    @staticmethod
    def _serial(fn, tasks, labels, retries, desc, progress) -> list[Any]:  # type: ignore[no-untyped-def]
        from tqdm.auto import tqdm

        out: list[Any] = []
        for i, task in enumerate(tqdm(tasks, desc=desc, disable=not progress)):
            for attempt in range(1, retries + 2):
                try:
                    out.append(fn(task))
                    break
                except Exception as exc:
                    if attempt > retries:
                        tb = traceback.format_exc()
                        out.append(TaskFailure(i, labels[i], _one_line(exc), tb, attempt))
        return out


def _raise_exit(signum: int, frame: object) -> None:  # SIGTERM in a worker: unwind, clean up
    raise SystemExit(128 + signum)


def _exit_again(unraisable: Any) -> None:
    """A worker's ``sys.unraisablehook``: a SIGTERM's exit that a C callback swallowed, asked again.

    Python runs a signal handler between bytecodes, also those of Python code that C calls back
    (Numba's compiler, through llvmlite's ctypes callbacks): there :func:`_raise_exit`'s
    SystemExit cannot unwind, ctypes prints it as "Exception ignored" with a traceback, and the
    worker goes on. Here it is sent again instead, quietly, a moment later from another thread
    (sent now, it would be handled inside this hook), to be raised in Python code that can
    unwind; any other unraisable exception is reported as Python would.
    """
    exc = unraisable.exc_value
    if isinstance(exc, SystemExit) and exc.code == 128 + signal.SIGTERM:
        threading.Timer(_EXIT_AGAIN_SECONDS, os.kill, (os.getpid(), signal.SIGTERM)).start()
        return
    sys.__unraisablehook__(unraisable)


_EXIT_AGAIN_SECONDS = 0.01
"""How long :func:`_exit_again` waits before it asks for the exit again (the C call that
swallowed it has returned by then, or swallows it once more and is asked again)."""


def _watch_parent(parent: int) -> None:
    """End this worker (as if terminated) once its parent process is gone."""
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:
            os.kill(os.getpid(), signal.SIGTERM)
            return


def _thread_lock_for_progress_bars() -> None:
    """Give tqdm a thread lock in this worker instead of the process lock it would create.

    tqdm's default lock is a ``multiprocessing`` semaphore, registered with the resource tracker
    the workers share with the main process: a worker that must be killed would leave it behind,
    and the tracker warns at exit. Bars in a worker need no lock across processes.
    """
    from tqdm import tqdm

    tqdm.set_lock(threading.RLock())


@contextlib.contextmanager
def sigint_held() -> Iterator[None]:
    """A Ctrl-C during the block is held and raised (``KeyboardInterrupt``) when it ends.

    For what must run whole: a worker's start (an interrupted spawn handshake leaves a
    half-started child that prints its own traceback) and torch's import (its C++ start-up
    calls back into Python, where a ``KeyboardInterrupt`` becomes a C++ exception that aborts
    the process). Python runs signal handlers in the main thread only, so the hold is made
    there by a handler that notes the signal; elsewhere, and where SIGINT is ignored, it does
    nothing.
    """
    previous = signal.getsignal(signal.SIGINT)
    if threading.current_thread() is not threading.main_thread() or previous in (
        signal.SIG_IGN,
        None,
    ):
        yield
        return
    caught: list[int] = []
    signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught:  # now, as it would have been
            signal.raise_signal(signal.SIGINT)


def _worker_main(conn: Any, parent: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _thread_lock_for_progress_bars()
    signal.signal(signal.SIGTERM, _raise_exit)
    sys.unraisablehook = _exit_again
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    while True:
        try:
            item = conn.recv()
        except EOFError:  # the main process closed the pipe
            return
        if item is None:
            return
        attempt_id, fn, task = item
        try:
            result = fn(task)
        except Exception as exc:
            conn.send(("error", attempt_id, _one_line(exc), traceback.format_exc()))
        else:
            conn.send(("done", attempt_id, result))


@dataclass
class _Worker:
    proc: Any
    conn: Any
    attempt: int | None = None  # the attempt it is running


class _Pool:
    """The worker processes of one :meth:`LocalExecutor.map`: its bookkeeping in one place.

    Each worker has its own pipe, and the main process hands a task to a worker only when it
    is idle: it always knows which task a worker holds, so a worker that dies has its task
    resubmitted, never lost.
    """

    def __init__(self, workers: int) -> None:
        import multiprocessing as mp

        self.ctx = mp.get_context("spawn")
        self.size = workers
        self.workers: list[_Worker] = []
        self.attempts: dict[int, tuple[int, int, int]] = {}  # id -> (task, try, deaths)
        self.pending: list[int] = []  # attempt ids not handed out yet, in order
        self.next_id = 0

    def _start_worker(self) -> None:
        ours, theirs = self.ctx.Pipe()
        proc = self.ctx.Process(target=_worker_main, args=(theirs, os.getpid()), daemon=True)
        # Ctrl-C waits until the worker is started: a KeyboardInterrupt inside the spawn
        # handshake would leave a half-started child that prints its own traceback
        with sigint_held():
            proc.start()
        theirs.close()
        self.workers.append(_Worker(proc, ours))

    def _submit(self, index: int, tries: int, deaths: int) -> None:
        self.attempts[self.next_id] = (index, tries, deaths)
        self.pending.append(self.next_id)
        self.next_id += 1

    def _dispatch(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> None:
        for worker in self.workers:
            if worker.attempt is None and self.pending:
                attempt_id = self.pending.pop(0)
                worker.conn.send((attempt_id, fn, tasks[self.attempts[attempt_id][0]]))
                worker.attempt = attempt_id

    def run(self, fn, tasks, labels, retries, desc, progress) -> list[Any]:  # type: ignore[no-untyped-def]
        """Every task to an idle worker; the results (or failures) in task order."""
        from multiprocessing.connection import wait

        from tqdm.auto import tqdm

        results: dict[int, Any] = {}
        self.attempts.clear()
        self.pending.clear()
        bar = tqdm(total=len(tasks), desc=desc, disable=not progress)
        try:
            self._reap(labels, results, bar)  # a worker that died since the last map
            while len(self.workers) < min(self.size, len(tasks)):  # no idle process started
                self._start_worker()
            for i in range(len(tasks)):
                self._submit(i, 1, 0)
            while len(results) < len(tasks):
                self._dispatch(fn, tasks)
                busy = {w.conn: w for w in self.workers if w.attempt is not None}
                for conn in wait(list(busy), timeout=_POLL_SECONDS):
                    worker = busy[conn]
                    try:
                        kind, attempt_id, *rest = conn.recv()
                    except (EOFError, OSError):  # it died: _reap resubmits its task
                        continue
                    worker.attempt = None
                    index, tries, _ = self.attempts.pop(attempt_id)
                    if kind == "done":
                        results[index] = rest[0]
                    elif tries <= retries:
                        self._submit(index, tries + 1, 0)
                        continue
                    else:
                        results[index] = TaskFailure(index, labels[index], rest[0], rest[1], tries)
                    bar.update(1)
                self._reap(labels, results, bar)
        finally:
            bar.close()
        return [results[i] for i in range(len(tasks))]

    def _reap(self, labels, results, bar) -> None:  # type: ignore[no-untyped-def]
        """Resubmit the task of every worker that died, and start one in its place."""
        for worker in [w for w in self.workers if w.proc.exitcode is not None]:
            self.workers.remove(worker)
            worker.conn.close()
            if worker.attempt is not None:
                index, tries, deaths = self.attempts.pop(worker.attempt)
                code = worker.proc.exitcode
                if deaths + 1 >= MAX_WORKER_DEATHS:
                    error = f"WorkerDied: its worker process ended {deaths + 1} times"
                    results[index] = TaskFailure(
                        index, labels[index], error, f"last exit code {code}", tries
                    )
                    bar.update(1)
                else:
                    print(
                        f"sfdqn: a worker died (exit code {code}) running {labels[index]}: "
                        "resubmitting it",
                        file=sys.stderr,
                        flush=True,
                    )
                    self.attempts[self.next_id] = (index, tries, deaths + 1)
                    self.pending.insert(0, self.next_id)
                    self.next_id += 1
            self._start_worker()

    def stop(self) -> None:
        """End every worker: idle ones at once; busy ones terminated (they unwind)."""
        for worker in self.workers:
            if worker.attempt is None and worker.proc.exitcode is None:
                with contextlib.suppress(OSError):
                    worker.conn.send(None)
        for worker in self.workers:
            if worker.attempt is None:
                worker.proc.join(timeout=2)
        for worker in self.workers:
            if worker.proc.exitcode is None:
                worker.proc.terminate()
        deadline = time.monotonic() + 5.0
        for worker in self.workers:
            worker.proc.join(timeout=max(0.0, deadline - time.monotonic()))
            if worker.proc.exitcode is None:
                worker.proc.kill()
                worker.proc.join()
            worker.conn.close()
        self.workers.clear()


# -------------------------------------------------------------------------------- dask
class RunCancelled(BaseException):
    """Raised inside a Dask task whose client no longer wants it (cancelled, or gone)."""


def _async_raise(thread_id: int, exc_type: type[BaseException]) -> None:
    import ctypes

    ctypes.pythonapi.PyThreadState_SetAsyncExc(
        ctypes.c_ulong(thread_id), ctypes.py_object(exc_type)
    )


def _watch_task(worker: Any, key: str, thread_id: int, done: threading.Event) -> None:
    """Stop the task's thread (:class:`RunCancelled`) once the scheduler released its key."""
    while not done.wait(0.5):
        state = worker.state.tasks.get(key)
        if state is None or state.state in ("cancelled", "released", "forgotten"):
            _async_raise(thread_id, RunCancelled)
            return


def _dask_task(fn: Callable[[Any], Any], task: Any) -> Any:
    """Run ``fn(task)`` on a Dask worker, stopped if its client cancels it or goes away.

    A running Dask task cannot be killed from outside: a watchdog thread raises
    :class:`RunCancelled` in it once the scheduler has released its key, so that it unwinds
    (removing the temporary file it was writing) instead of finishing and writing results
    nobody asked for.
    """
    from distributed import get_worker
    from distributed.gc import disable_gc_diagnosis

    _thread_lock_for_progress_bars()
    try:
        worker = get_worker()
        key = worker.get_current_task()
    except ValueError:  # not on a worker (a synchronous scheduler): nothing to watch
        return fn(task)
    # Dask's GC diagnostics run a callback in whichever thread collects garbage: the watchdog's
    # exception could land there ("Exception ignored in ... _gc_callback") instead of in the
    # task. They only log slow collections; this worker runs tasks of ours alone.
    disable_gc_diagnosis(force=True)
    done = threading.Event()
    watch = threading.Thread(
        target=_watch_task, args=(worker, key, threading.get_ident(), done), daemon=True
    )
    watch.start()
    try:
        return fn(task)
    finally:
        done.set()


def dask_setup(worker: Any) -> None:
    """Dask preload of the ``LocalCluster``'s workers: leave Ctrl-C to the client.

    A terminal sends SIGINT to its whole foreground process group, the cluster's worker
    processes included; each would die with a traceback of its own while the client closes the
    cluster in order. Called by Dask in each worker process (``preload=["sfdqn.executors"]``).
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


class DaskExecutor:
    """Dask distributed: a ``LocalCluster`` it starts, or a running cluster's scheduler.

    Tasks are submitted with ``retries`` (Dask reruns a task that raised) and the scheduler
    reruns a task whose worker died (up to :data:`MAX_WORKER_DEATHS`). Ctrl-C cancels every
    future and closes the client (and the ``LocalCluster``, which ends its worker processes); a
    worker of a remote cluster stops its task as soon as the scheduler releases it.
    """

    name = "dask"

    def __init__(self, scheduler: str = "local", *, workers: int | None = None) -> None:
        """Start a ``LocalCluster`` (``scheduler="local"``) or connect to ``tcp://host:port``."""
        import logging

        if not _scheduler_address(scheduler):
            raise ValueError(
                f"scheduler must be 'local' or an address like tcp://host:8786, got {scheduler!r}"
            )
        if scheduler != "local" and workers is not None:
            raise ValueError(
                "--workers sizes a LocalCluster; a running cluster has the workers it was "
                "started with (dask worker --nworkers)"
            )
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - in the lock
            raise ValueError(
                "the dask executor needs dask[distributed]: pip install 'sfdqn[dask]'"
            ) from exc
        self.scheduler = scheduler
        self._cluster = None
        if scheduler == "local":
            import dask

            n = os.cpu_count() or 1 if workers is None else workers
            # the workers' statistical profiler samples the task threads 100 times a second:
            # a cost of its own on a small machine, for a dashboard nobody opens here
            with dask.config.set({"distributed.worker.profile.enabled": False}):
                self._cluster = LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,  # one task per process: runs are single-threaded
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.CRITICAL,  # a failed task is reported by map()
                    preload=["sfdqn.executors"],  # dask_setup: the workers ignore Ctrl-C
                )
            self._client = Client(self._cluster)
        else:
            try:
                self._client = Client(scheduler, timeout="10s")
            except OSError as exc:
                raise ValueError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from exc
        self.workers = len(self._client.scheduler_info()["workers"])

    def __enter__(self) -> DaskExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the client, and the ``LocalCluster`` this executor started."""
        with contextlib.suppress(Exception):
            self._client.close()
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()

    def map(
        self,
        fn: Callable[[Any], Any],
        tasks: Sequence[Any],
        *,
        labels: Sequence[str] | None = None,
        retries: int = 0,
        desc: str = "tasks",
        progress: bool = True,
    ) -> list[Any]:
        """``[fn(t) for t in tasks]`` (results or :class:`TaskFailure`) in task order."""
        import uuid

        from distributed import as_completed
        from tqdm.auto import tqdm

        tasks, labels = _labelled(tasks, labels)
        batch = uuid.uuid4().hex[:8]
        futures = [
            self._client.submit(
                _dask_task,
                fn,
                task,
                key=f"sfdqn-{batch}-{i}",
                pure=False,
                retries=retries,
            )
            for i, task in enumerate(tasks)
        ]
        index = {f.key: i for i, f in enumerate(futures)}
        results: dict[int, Any] = {}
        try:
            with tqdm(total=len(tasks), desc=desc, disable=not progress) as bar:
                for future in as_completed(futures):
                    i = index[future.key]
                    if future.status == "finished":
                        results[i] = future.result()
                    else:
                        results[i] = self._failure(future, i, labels[i], retries)
                    bar.update(1)
        except BaseException:
            self._client.cancel(futures, force=True)
            self.close()
            raise
        return [results[i] for i in range(len(tasks))]

    @staticmethod
    def _failure(future: Any, index: int, label: str, retries: int) -> TaskFailure:
        exc = future.exception()
        tb = future.traceback()
        text = "".join(traceback.format_tb(tb)) if tb is not None else ""
        return TaskFailure(index, label, _one_line(exc), text, retries + 1)
