"""The executors (sfdqn.executors): order, retries, dead workers, Ctrl-C, a lost parent."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import executor_tasks as tasks
from sfdqn.executors import (
    DaskExecutor,
    LocalExecutor,
    TaskError,
    TaskFailure,
    make_executor,
    raise_failures,
)
from unit_helpers import ctrl_c_able

TESTS = Path(__file__).parent


@pytest.mark.parametrize("workers", [1, 2])
def test_local_results_in_order_failures_reported(workers):
    out = LocalExecutor(workers).map(tasks.square, [0, 1, 2, 3, 4, 5], progress=False)
    assert out[:3] == [0, 1, 4]
    assert out[4:] == [16, 25]
    failure = out[3]
    assert isinstance(failure, TaskFailure)
    assert failure.index == 3
    assert failure.label == "3"
    assert failure.error == "ValueError: three is refused"
    assert "square" in failure.traceback
    assert failure.attempts == 1


@pytest.mark.parametrize("workers", [1, 2])
def test_local_retries_a_task_that_raised(workers, tmp_path):
    args = [str(tmp_path / "a"), str(tmp_path / "b")]
    out = LocalExecutor(workers).map(tasks.flaky, args, retries=1, progress=False)
    assert out == ["second attempt", "second attempt"]
    out = LocalExecutor(workers).map(tasks.square, [3], retries=2, progress=False)
    assert out[0].attempts == 3


def test_local_resubmits_the_task_of_a_dead_worker(tmp_path, capfd):
    args = [(str(tmp_path), v) for v in range(4)]
    out = LocalExecutor(2).map(tasks.dies_once, args, progress=False)
    assert out == [0, 1, 2, 3]
    assert "a worker died" in capfd.readouterr().err


def test_local_workers_serve_every_map_until_closed():
    with LocalExecutor(2) as ex:
        first = ex.map(tasks.pid, [0, 1, 2, 3], progress=False)
        second = ex.map(tasks.pid, [0, 1, 2, 3], progress=False)
        assert set(second) <= set(first)  # the same processes
        assert os.getpid() not in first
    assert all(not _alive(p) for p in first)


def test_local_starts_no_more_workers_than_tasks():
    """Six workers asked for, two tasks: two processes, grown when a later map needs more."""
    with LocalExecutor(6) as ex:
        assert len(set(ex.map(tasks.pid, [0, 1], progress=False))) <= 2
        assert len(ex._pool.workers) == 2
        ex.map(tasks.pid, [0, 1, 2], progress=False)
        assert len(ex._pool.workers) == 3


def test_local_gives_up_on_a_task_whose_workers_keep_dying():
    # two tasks: with one, the executor runs it in this process (which it would kill)
    out = LocalExecutor(2).map(tasks.always_dies, [0, 1], labels=["a", "b"], progress=False)
    assert [f.label for f in out] == ["a", "b"]
    assert all(f.error.startswith("WorkerDied: its worker process ended 3 times") for f in out)


def test_raise_failures_names_the_first():
    ok = raise_failures([1, 2], "runs")
    assert ok == [1, 2]
    tb = 'Traceback (most recent call last):\n  File "w.py", line 1\nValueError: bad\n'
    failure = TaskFailure(1, "run-b", "ValueError: bad", tb, 2)
    with pytest.raises(TaskError, match=r"1 of 2 runs failed; first, run-b: ValueError: bad") as e:
        raise_failures([1, failure], "runs")
    assert str(e.value) == "1 of 2 runs failed; first, run-b: ValueError: bad"  # one line
    assert e.value.traceback == tb  # kept for --debug


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kind": "ray"}, "unknown executor 'ray'"),
        ({"kind": "local", "workers": 0}, "workers must be a positive integer"),
        ({"kind": "local", "workers": True}, "workers must be a positive integer"),
        ({"kind": "local", "scheduler": "tcp://x:1"}, "--scheduler is for the dask executor"),
        ({"kind": "dask", "scheduler": "http://x:1"}, "scheduler must be 'local' or an address"),
        ({"kind": "dask", "scheduler": "tcp://x:1", "workers": 2}, "--workers sizes a Local"),
    ],
)
def test_make_executor_refuses_bad_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_executor(**kwargs)


@pytest.mark.slow
def test_dask_local_cluster_keeps_the_contract(tmp_path):
    with DaskExecutor("local", workers=2) as ex:
        assert ex.workers == 2
        out = ex.map(tasks.square, [0, 1, 2, 3, 4], progress=False)
        assert out[:3] == [0, 1, 4]
        assert out[4] == 16
        assert isinstance(out[3], TaskFailure)
        assert out[3].error == "ValueError: three is refused"
        assert out[3].attempts == 1
        out = ex.map(tasks.flaky, [str(tmp_path / "a")], retries=1, progress=False)
        assert out == ["second attempt"]
        out = ex.map(tasks.dies_once, [(str(tmp_path), 7)], progress=False)  # resubmitted
        assert out == [7]


def _script(body: str, folder: Path) -> subprocess.Popen:
    code = textwrap.dedent(
        f"""
        import sys
        sys.path.insert(0, {str(TESTS)!r})
        import executor_tasks as tasks
        from sfdqn.executors import LocalExecutor, DaskExecutor
        if __name__ == "__main__":
        """
    ) + textwrap.indent(textwrap.dedent(body), "    ")
    script = folder / "main.py"
    script.write_text(code)
    return subprocess.Popen(
        [sys.executable, str(script)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, like a terminal's foreground job
        preexec_fn=ctrl_c_able,
    )


def _wait_for(paths, timeout=60.0):
    deadline = time.monotonic() + timeout
    while not all(p.exists() for p in paths):
        assert time.monotonic() < deadline, f"waited {timeout} s for {paths}"
        time.sleep(0.1)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie still answers kill(0): read its state
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["local", "dask"])
def test_ctrl_c_stops_every_worker_at_once(kind, tmp_path):
    make = "LocalExecutor(2)" if kind == "local" else "DaskExecutor('local', workers=2)"
    proc = _script(
        f"""
        ex = {make}
        try:
            ex.map(tasks.slow_write, [({str(tmp_path)!r}, i, 30) for i in range(2)],
                   progress=False)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            sys.exit(130)
        finally:
            ex.close()
        """,
        tmp_path,
    )
    pids = [tmp_path / "pid-0", tmp_path / "pid-1"]
    _wait_for(pids)
    started = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
    out, err = proc.communicate(timeout=30)
    assert time.monotonic() - started < 15
    assert proc.returncode == 130, err
    assert out.strip() == "interrupted"
    assert "Traceback" not in err
    for pid in (int(p.read_text()) for p in pids):
        assert not _alive(pid)
    assert not list(tmp_path.glob("result-*"))


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["local", "dask"])
def test_no_worker_writes_after_its_parent_is_killed(kind, tmp_path):
    make = "LocalExecutor(2)" if kind == "local" else "DaskExecutor('local', workers=2)"
    proc = _script(
        f"""
        ex = {make}
        ex.map(tasks.slow_write, [({str(tmp_path)!r}, i, 4) for i in range(2)], progress=False)
        """,
        tmp_path,
    )
    pids = [tmp_path / "pid-0", tmp_path / "pid-1"]
    _wait_for(pids)
    proc.kill()  # SIGKILL: no cleanup runs in the main process
    proc.communicate(timeout=30)
    time.sleep(6)  # longer than the tasks would have taken
    for pid in (int(p.read_text()) for p in pids):
        assert not _alive(pid)
    assert not list(tmp_path.glob("result-*"))


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_a_remote_workers_run_stops_when_its_client_is_killed(tmp_path):
    """``dask scheduler`` and ``dask worker`` as the docs start them; the client is SIGKILLed."""
    bin_dir = Path(sys.executable).parent
    address = f"tcp://127.0.0.1:{_free_port()}"
    env = {**os.environ, "PYTHONPATH": str(TESTS)}  # the tasks' module, as on a real cluster
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
    port = address.rsplit(":", 1)[1]
    scheduler = subprocess.Popen(
        [bin_dir / "dask", "scheduler", "--host", "127.0.0.1", "--port", port, "--no-dashboard"],
        **quiet,
    )
    worker = subprocess.Popen(
        [bin_dir / "dask", "worker", address, "--nworkers", "1", "--nthreads", "1"], **quiet
    )
    try:
        proc = _script(
            f"""
            ex = DaskExecutor({address!r})
            ex.map(tasks.slow_write, [({str(tmp_path)!r}, 0, 5)], progress=False)
            """,
            tmp_path,
        )
        _wait_for([tmp_path / "pid-0"])
        proc.kill()
        proc.communicate(timeout=30)
        time.sleep(8)  # longer than the task would have taken
        assert not list(tmp_path.glob("result-*"))  # stopped before it wrote
        assert _alive(int((tmp_path / "pid-0").read_text()))  # the worker lives on
    finally:
        for p in (worker, scheduler):
            p.terminate()
            p.wait(timeout=30)


def test_shared_local_workers_serve_every_stage_inside():
    from sfdqn.executors import local_executor, shared_local_workers

    with shared_local_workers(2) as shared:
        with local_executor(2) as first:
            assert first is shared
            assert first.map(tasks.square, [1, 2, 4], progress=False) == [1, 4, 16]
            pool = shared._pool
        with local_executor(2) as again:
            assert again is shared
            assert again._pool is pool  # still warm: the workers were not restarted
            assert again.map(tasks.square, [4], progress=False) == [16]
        with local_executor(1) as other:  # another size: its own executor
            assert other is not shared
    assert shared._pool is None  # closed with the block
    with local_executor(2) as alone:
        assert alone is not shared


def test_sigint_held_delivers_the_ctrl_c_after_its_block():
    """What starts a worker or loads torch runs whole; the Ctrl-C comes right after."""
    import os
    import signal

    from sfdqn.executors import sigint_held

    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # even if run in background
    reached = []

    def held_block() -> None:
        with sigint_held():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
            reached.append(True)  # the block ran to its end

    try:
        with pytest.raises(KeyboardInterrupt):
            held_block()
        assert reached
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
        with sigint_held():  # no Ctrl-C: nothing raised
            pass
    finally:
        signal.signal(signal.SIGINT, before)


def test_a_sigterm_inside_a_c_callback_still_ends_the_worker_quietly():
    """Numba's compiler calls back into Python through ctypes; a SIGTERM there must still end
    the worker, and without the "Exception ignored" traceback ctypes prints for it."""
    code = textwrap.dedent(
        """
        import ctypes, os, signal, sys
        from sfdqn.executors import _exit_again, _raise_exit
        signal.signal(signal.SIGTERM, _raise_exit)
        if sys.argv[1] == "hook":
            sys.unraisablehook = _exit_again
        def inside():
            os.kill(os.getpid(), signal.SIGTERM)  # handled here, in the callback
            for _ in range(1000):
                pass
        ctypes.CFUNCTYPE(None)(inside)()
        for _ in range(10**7):
            pass
        print("went on")
        """
    )
    quiet = subprocess.run(
        [sys.executable, "-c", code, "hook"], capture_output=True, text=True, timeout=60
    )
    assert quiet.returncode == 128 + signal.SIGTERM, quiet.stderr
    assert "Traceback" not in quiet.stderr
    assert "went on" not in quiet.stdout
    loud = subprocess.run(  # Python's own hook: the exit is printed and lost
        [sys.executable, "-c", code, "plain"], capture_output=True, text=True, timeout=60
    )
    assert "Exception ignored" in loud.stderr
    assert "went on" in loud.stdout


def test_exit_again_reports_every_other_unraisable(monkeypatch):
    import types

    from sfdqn import executors

    seen, sent = [], []
    monkeypatch.setattr(executors.sys, "__unraisablehook__", seen.append)
    monkeypatch.setattr(executors.os, "kill", lambda pid, sig: sent.append(sig))
    monkeypatch.setattr(executors, "_EXIT_AGAIN_SECONDS", 0.0)
    other = types.SimpleNamespace(exc_value=ValueError("x"))
    executors._exit_again(other)
    assert seen == [other]
    assert sent == []
    executors._exit_again(types.SimpleNamespace(exc_value=SystemExit(128 + signal.SIGTERM)))
    deadline = time.monotonic() + 10
    while not sent and time.monotonic() < deadline:  # sent from a timer thread
        time.sleep(0.01)
    assert sent == [signal.SIGTERM]
    assert seen == [other]
