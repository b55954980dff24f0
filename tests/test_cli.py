"""The ``sfdqn`` command, run as a subprocess in the smoke preset."""

import json
import os
import subprocess
import sys

import pytest

from unit_helpers import run_cli as run

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("sub", ["collect", "train", "evaluate", "reproduce"])
def test_help(sub, capsys):
    """In this process (the commands' own runs below are subprocesses)."""
    from sfdqn.cli import main

    with pytest.raises(SystemExit) as done:
        main([sub, "--help"])
    assert done.value.code in (0, None)
    assert "--preset" in capsys.readouterr().out


def test_collect_train_evaluate(tmp_path):
    out = run("collect", "--preset", "smoke", "--quiet", data_dir=tmp_path).stdout
    assert "units" in out
    assert (tmp_path / "smoke" / "dataset.npz").is_file()
    out = run("train", "--preset", "smoke", "--quiet", "--steps", "20", data_dir=tmp_path).stdout
    result = json.loads(out)
    assert 0.0 <= result["best_precision"] <= 1.0
    out = run(
        "evaluate",
        result["policy"],
        "--preset",
        "smoke",
        "--steps",
        "5",
        "--surfaces",
        "sine",
        data_dir=tmp_path,
    ).stdout
    rows = json.loads(out)
    assert rows[0]["surface"] == "sine"
    assert rows[0]["steps"] == 5


def test_bad_input_is_a_clear_error(tmp_path):
    proc = run(
        "evaluate",
        str(tmp_path / "missing.pt"),
        "--preset",
        "smoke",
        data_dir=tmp_path,
        check=False,
    )
    assert proc.returncode == 2
    assert "no policy file" in proc.stderr
    proc = run("train", "--preset", "nope", data_dir=tmp_path, check=False)
    assert proc.returncode == 2
    assert "invalid choice" in proc.stderr


def one_line_error(proc, match):
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert match in lines[0], lines[0]
    return lines[0]


def test_every_error_is_one_line_and_status_2(tmp_path):
    data = tmp_path / "data"
    proc = run("train", "--preset", "smoke", "--steps", "5", data_dir=data, check=False)
    one_line_error(proc, "--steps 5 is shorter than one evaluation period")
    assert not data.exists()  # refused before any dataset was collected
    proc = run("train", "--preset", "smoke", "--steps", "-5", data_dir=data, check=False)
    one_line_error(proc, "argument --steps: must be a positive integer, got -5")
    proc = run("train", "--preset", "nope", data_dir=data, check=False)
    one_line_error(proc, "invalid choice")

    import torch

    from sfdqn.fileio import with_digest
    from sfdqn.networks import NetworkConfig, build_q_net
    from sfdqn.policy import POLICY_FORMAT, SFDQNPolicy

    torch.manual_seed(0)
    policy = SFDQNPolicy(build_q_net(NetworkConfig(image_input="raw")))
    good = tmp_path / "good.policy.pt"
    policy.save(good)
    proc = run("evaluate", str(good), "--preset", "smoke", "--steps", "0", data_dir=data,
               check=False)  # fmt: skip
    one_line_error(proc, "argument --steps: must be a positive integer, got 0")

    state = {k: v.clone() for k, v in policy.q_net.state_dict().items()}
    state["head.2.bias"][:] = float("nan")
    nan = tmp_path / "nan.policy.pt"
    network = {"model": "shallow", "joint_units": 32, "hidden_units": 64}
    torch.save(
        with_digest(
            {"format": POLICY_FORMAT, "network": network, "contact": {}, "state_dict": state}
        ),
        nan,
    )
    proc = run("evaluate", str(nan), "--preset", "smoke", data_dir=data, check=False)
    one_line_error(proc, f"{nan}: policy file is damaged: weights hold NaN or infinite values")

    flipped = tmp_path / "flipped.policy.pt"
    raw = bytearray(good.read_bytes())
    at = raw.find(policy.q_net.state_dict()["head.2.bias"].numpy().tobytes())
    raw[at + 3] ^= 0x80
    flipped.write_bytes(bytes(raw))
    proc = run("evaluate", str(flipped), "--preset", "smoke", data_dir=data, check=False)
    one_line_error(proc, f"{flipped}: policy file fails its checksum")

    a_file = tmp_path / "a-file"
    a_file.write_text("not a folder")
    proc = run("reproduce", "--preset", "smoke", "--data-dir", str(a_file), data_dir=data,
               check=False)  # fmt: skip
    one_line_error(proc, f"{a_file} is a file, not a folder")


def test_debug_shows_the_traceback(tmp_path):
    args = ("evaluate", str(tmp_path / "missing.pt"), "--preset", "smoke")
    one_line_error(run(*args, data_dir=tmp_path, check=False), "no policy file")
    proc = run(*args, "--debug", data_dir=tmp_path, check=False)
    assert proc.returncode == 1
    assert "Traceback" in proc.stderr
    assert "FileNotFoundError" in proc.stderr


def test_collect_units_writes_its_own_dataset_that_train_reads(tmp_path):
    out = run("collect", "--preset", "smoke", "--units", "150", "--quiet", data_dir=tmp_path).stdout
    store = tmp_path / "smoke"
    assert (store / "dataset-n150-s0.npz").is_file()
    assert not (store / "dataset.npz").exists()  # the preset's dataset is left alone
    assert "--units 150 --data-seed 0" in out
    out = run(
        "train", "--preset", "smoke", "--units", "150", "--data-seed", "0", "--steps", "20",
        "--quiet", data_dir=tmp_path,
    ).stdout  # fmt: skip
    assert json.loads(out)["run"] == "train/shallow-per_unit-s0-m20-dataset-n150-s0"
    assert not (store / "dataset.npz").exists()  # trained on the named one, nothing recollected


def test_the_leftover_of_a_killed_write_goes_on_the_next_run(tmp_path):
    """A SIGKILL mid-write leaves .<name>.<pid>.<random>.tmp; the next lock holder removes it."""

    from sfdqn.experiments.store import Store
    from sfdqn.fileio import atomic_write

    store = Store(tmp_path / "smoke")
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    dead = int(gone.stdout)
    (tmp_path / "smoke" / "train").mkdir(parents=True)
    leftover = tmp_path / "smoke" / "train" / f".run.ckpt.pt.{dead}.k3j2.tmp"
    leftover.write_bytes(b"half")
    old_style = tmp_path / "smoke" / ".results.json.abc123.tmp"
    old_style.write_bytes(b"half")
    mine = tmp_path / "smoke" / f".x.npz.{os.getpid()}.q9.tmp"  # a write of this process
    mine.write_bytes(b"in flight")
    with store.lock():
        assert not leftover.exists()
        assert not old_style.exists()
        assert mine.exists()
    written = atomic_write(tmp_path / "smoke" / "y.txt", lambda h: h.write("ok"), text=True)
    assert written.read_text() == "ok"
    assert not list((tmp_path / "smoke").glob(".y.txt.*"))


def test_a_second_reproduce_on_one_folder_waits(tmp_path):
    from sfdqn.experiments.store import Store

    store = Store(tmp_path / "smoke")
    probe = (
        "import sys; from pathlib import Path; from sfdqn.experiments.store import Store\n"
        "try:\n"
        f"    with Store(Path({str(store.root)!r})).lock(wait=False): print('got it')\n"
        "except RuntimeError as exc: print(exc); sys.exit(3)\n"
    )

    with store.lock():
        held = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert held.returncode == 3
    assert f"sfdqn reproduce (pid {os.getpid()}) is using this folder" in held.stdout
    with store.lock(command="sweep"):
        held = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert f"sfdqn sweep (pid {os.getpid()}) is using this folder" in held.stdout
    free = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert free.returncode == 0, free.stderr
    assert free.stdout.strip() == "got it"


def test_a_waiting_lock_says_so_unless_told_not_to(tmp_path):
    """The CLI's wait is said on stderr; the book's chapters (no progress) wait without a word."""
    import time

    from sfdqn.experiments.store import Store

    store = Store(tmp_path / "smoke")
    waiter = (
        "import sys; from pathlib import Path; from sfdqn.experiments.store import Store\n"
        "store = Store(Path(sys.argv[2]))\n"
        "print('trying', flush=True)\n"
        "with store.lock(announce=sys.argv[1] == 'yes'): print('got it')\n"
    )
    for announce in ("yes", "no"):
        with store.lock():
            proc = subprocess.Popen(
                [sys.executable, "-c", waiter, announce, str(store.root)],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            )  # fmt: skip
            assert proc.stdout.readline().strip() == "trying"  # imported: it asks for the lock
            time.sleep(1.0)
            assert proc.poll() is None  # it cannot end while the lock is held
        out, err = proc.communicate(timeout=60)
        assert out.strip() == "got it"
        said = f"sfdqn reproduce (pid {os.getpid()}) is using this folder; waiting" in err
        assert said == (announce == "yes"), err
