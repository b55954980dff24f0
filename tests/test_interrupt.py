"""Ctrl-C on a running smoke reproduce and smoke sweep: status 130 in seconds, one line, no
partial file, and a rerun that completes with the results of an uninterrupted run; and a
reproduce killed outright (SIGKILL) that resumes from what it had finished."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sfdqn.executors import LocalExecutor
from sfdqn.experiments.sweep import run_sweep
from unit_helpers import ctrl_c_able, sweep_table_science

pytestmark = pytest.mark.slow

# long enough (a few seconds a run) to be caught in the middle; two runs, one per worker
SPEC = """preset = "smoke"
seeds = [0]
[grid]
"dqn.gamma" = [0.0, 0.9]
"dqn.num_steps" = [300]
"dqn.network.model" = ["deep"]
"""


def hashes(root: Path, pattern: str) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob(pattern))
    }


def start(args, data_dir: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "sfdqn.cli", *args, "--quiet"],
        env={**os.environ, "SFDQN_DATA_DIR": str(data_dir)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a terminal's foreground job
        preexec_fn=ctrl_c_able,
    )


def interrupt_when(proc: subprocess.Popen, ready, timeout: float = 180.0) -> tuple[str, float]:
    """Send SIGINT to the group (a terminal's Ctrl-C) once ``ready()``; its stderr, seconds."""
    deadline = time.monotonic() + timeout
    while not ready():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "never got there"
        time.sleep(0.05)
    sent = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    return err, time.monotonic() - sent


def check_stopped(proc, err: str, seconds: float, command: str, root: Path) -> None:
    assert proc.returncode == 130, err
    assert seconds < 15, seconds
    assert "Traceback" not in err, err
    assert err.strip().splitlines()[-1] == (
        f"sfdqn {command}: interrupted; run the same command again to resume "
        "(finished work is kept)"
    )
    assert not list(root.rglob(".*.tmp"))  # no half-written file


def test_ctrl_c_then_a_kill_on_reproduce_and_the_reruns(smoke_reference, tmp_path):
    """Ctrl-C in the first training runs, SIGKILL a little later in the rerun, then a rerun to
    the end: the complete stages are reused, and the policies are an uninterrupted run's."""
    smoke = tmp_path / "smoke"
    train = smoke / "train"
    proc = start(["reproduce", "--preset", "smoke"], tmp_path)
    err, seconds = interrupt_when(proc, lambda: train.is_dir() and any(train.glob("*.npz")))
    check_stopped(proc, err, seconds, "reproduce", tmp_path)
    assert not (smoke / "results.json").exists()
    dataset = smoke / "dataset.npz"
    stamp = dataset.stat().st_mtime_ns
    done = set(train.rglob("*"))

    killed = start(["reproduce", "--preset", "smoke"], tmp_path)
    deadline = time.monotonic() + 180
    while not set(train.rglob("*")) - done:  # it went on from where it was stopped
        assert killed.poll() is None, killed.communicate()
        assert time.monotonic() < deadline, "the rerun never trained"
        time.sleep(0.05)
    os.killpg(killed.pid, signal.SIGKILL)
    killed.communicate(timeout=60)
    assert not (smoke / "results.json").exists()

    rerun = start(["reproduce", "--preset", "smoke"], tmp_path)
    out, err = rerun.communicate(timeout=600)
    assert rerun.returncode == 0, err
    assert "results:" in out
    assert dataset.stat().st_mtime_ns == stamp  # the complete stage was reused twice
    results = json.loads((smoke / "results.json").read_text())
    assert set(results["learning_curves"]) == {"shallow", "deep"}
    assert set(results["input_scaling"]) == {"standardised (default)", "raw inputs"}
    stored = {p: p.stat().st_mtime_ns for p in smoke.rglob("*") if p.is_file()}
    stored.pop(smoke / "results.json")
    again = start(["reproduce", "--preset", "smoke"], tmp_path)
    _, err = again.communicate(timeout=600)
    assert again.returncode == 0, err
    assert {p: p.stat().st_mtime_ns for p in stored} == stored  # everything reused
    second = json.loads((smoke / "results.json").read_text())
    for key in ("learning_curves", "closed_loop", "ablations"):  # NaN-aware: compare the JSON
        assert json.dumps(second[key], sort_keys=True) == json.dumps(results[key], sort_keys=True)
    assert hashes(tmp_path, "*.pt") == hashes(smoke_reference, "*.pt")


@pytest.fixture(scope="module")
def reference_sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    spec = root / "interrupt.toml"
    spec.write_text(SPEC)
    result = run_sweep(spec, data_dir=root, executor=LocalExecutor(2), progress=False)
    return spec, root, sweep_table_science(result.table_path)


@pytest.mark.parametrize(
    "executor", [["--executor", "local", "--workers", "2"], ["--executor", "dask"]]
)
def test_ctrl_c_on_a_sweep_and_the_rerun(reference_sweep, executor, tmp_path):
    spec, root, table = reference_sweep
    runs = tmp_path / "smoke" / "sweep" / "runs"
    proc = start(["sweep", str(spec), *executor], tmp_path)
    err, seconds = interrupt_when(proc, lambda: runs.is_dir() and any(runs.glob("*.ckpt.pt")))
    check_stopped(proc, err, seconds, "sweep", tmp_path)
    rerun = start(["sweep", str(spec), *executor], tmp_path)
    _, err = rerun.communicate(timeout=300)
    assert rerun.returncode == 0, err
    assert sweep_table_science(tmp_path / "smoke" / "sweep" / "interrupt.csv") == table
    assert hashes(tmp_path, "runs/*.pt") == hashes(root, "runs/*.pt")
