"""Fixtures shared by test files: one smoke ``reproduce`` for the whole session.

Several files compare their own run against an uninterrupted smoke ``reproduce`` (the store's
healing, Ctrl-C and its rerun). It is made once per test session, by whichever pytest-xdist
worker asks first, under a file lock; the others wait and read it. No test writes into it: a
test that damages a store damages a copy. It lies in the session's base temporary folder
(``smoke-reference/``), which ``make test`` names (``--basetemp``) so that the notebooks, run
under nbval after the tests, read the same store instead of running the smoke ``reproduce``
a second time.
"""

import os
from pathlib import Path

import pytest
from filelock import FileLock


@pytest.fixture(scope="session")
def smoke_reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A data folder holding ``smoke/``: a complete smoke ``reproduce`` and the smoke sample of
    ``sfdqn lookahead`` (read-only)."""
    from sfdqn.experiments.ceiling import LookaheadConfig, lookahead_study
    from sfdqn.experiments.store import Store
    from sfdqn.presets import ReproduceConfig
    from sfdqn.reproduce import reproduce

    shared = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):  # a worker's own folder, gw0, ...: the session's
        shared = shared.parent  # the same for every xdist worker
    root = shared / "smoke-reference"
    done = root / ".complete"
    with FileLock(str(shared / "smoke-reference.lock")):
        if not done.is_file():
            cfg, store = ReproduceConfig.smoke(), Store.for_preset("smoke", root)
            reproduce(cfg, store, progress=False)
            # chapter 9's long lookahead on the smoke sample: the notebooks read it (nbval)
            lookahead_study(cfg, store, LookaheadConfig.for_preset("smoke"), progress=False)
            done.touch()
    return root


LONGEST_FIRST: tuple[str, ...] = (
    "test_interrupt.py",
    "test_cli.py",
    "test_store_heals.py",
    "test_sweep.py",
    "test_cli_config.py",
    "test_inputs.py",
    "test_executors.py",
    "test_policy_export.py",
)
"""The test files that take longest (minutes of subprocesses and training), in that order.

pytest-xdist (``--dist loadfile``) hands out files in the order they are collected; started
first, the long files no longer finish alone on one worker while the other waits. Every other
file keeps its place after them.
"""


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable
