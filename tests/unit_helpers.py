"""Shared inputs of the engine tests (test_engines), the CLI runner, and the Ctrl-C helper."""

import signal

import numpy as np
import torch

from sfdqn.dataset import synthetic_dataset
from sfdqn.networks import QNetwork, build_q_net

LOSS_SETTINGS = [
    ("squared", 1.0, 0.0),
    ("huber", 0.5, 0.0),
    ("huber", 50.0, 0.0),
    ("squared", 1.0, 0.7),
]
"""(loss, huber_delta, cql_alpha): both Huber branches and the CQL penalty."""


def small_split():
    """D_train and D_test of a 300-unit synthetic dataset."""
    ds = synthetic_dataset(300, np.random.default_rng(0))
    return ds.split(0.25, np.random.default_rng(1), block_units=25)


def random_unit(seed: int):
    """A scaled image, joints, an action and a TD target, each a batch of one."""
    g = torch.Generator().manual_seed(seed)
    image = torch.rand(1, 1, 48, 64, generator=g)
    joints = torch.randn(1, 10, generator=g)
    action = torch.randint(9, (1,), generator=g)
    target = torch.randn(1, generator=g) * 3
    return image, joints, action, target


def standardised_net(model: str) -> QNetwork:
    """A network with input statistics set, one joint that never moves (only centred)."""
    net = build_q_net(model)
    g = torch.Generator().manual_seed(1)
    images = torch.randint(90, 160, (64, 48, 64), dtype=torch.uint8, generator=g)
    joints = torch.randn(64, 10, generator=g) * 0.01 + 1.0
    joints[:, 0] = 0.6
    net.set_input_stats(images, joints)
    assert net.joint_gain[0].item() == 1.0
    assert net.image_gain.item() > 1.0
    return net


def run_cli(*args, data_dir, timeout=300, check=True):
    """``sfdqn <args>`` as a subprocess writing under ``data_dir``; fails unless it exits 0."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "SFDQN_DATA_DIR": str(data_dir)}
    proc = subprocess.run(
        [sys.executable, "-m", "sfdqn.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
        check=False,
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"{args} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    return proc


def ctrl_c_able() -> None:
    """A ``preexec_fn``: SIGINT at its default in the child, as in a terminal's foreground job.

    A test runner started in the background without job control (``make test &`` in a script)
    ignores SIGINT, and its children would inherit that: Python then installs no
    KeyboardInterrupt handler and a test's Ctrl-C would do nothing.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def sweep_table_science(path) -> str:
    """A sweep table's text without its ``record_sha256`` column.

    Each row names its training record by SHA-256, and a record holds its run's wall time, so
    that column differs between two runs of the same sweep; every other cell must not.
    """
    import csv
    import io

    rows = list(csv.reader(io.StringIO(path.read_text(encoding="utf-8"))))
    drop = rows[0].index("record_sha256")
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerows(
        [cell for i, cell in enumerate(row) if i != drop] for row in rows
    )
    return out.getvalue()
