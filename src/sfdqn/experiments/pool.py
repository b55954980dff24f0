"""The missing training runs of every chapter, on an executor. Chapters 5-8.

A training run (Algorithm 2, Sec. III-D, with the schedule of Sec. IV-C) is bit-identical in a
worker process and in the main one, so the results depend neither on the executor
(:mod:`sfdqn.executors`: local processes or a Dask cluster), nor on the number of workers, nor on
the order of the runs. The order is chosen for speed only: the longest runs start first, so that
the cores stay busy to the end. How long a run takes is estimated from its network's arithmetic
(:func:`run_cost`); the estimate orders the runs and nothing else.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sfdqn.experiments.stages import TrainingRun, get_split, train_run
from sfdqn.experiments.store import Store, TrainRecord, load_record

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.dqn import DQNConfig
    from sfdqn.executors import Executor
    from sfdqn.networks import NetworkConfig
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "Spec",
    "TrainTask",
    "forward_macs",
    "parallel_map",
    "remember_split",
    "run_cost",
    "run_pool",
    "train_many",
    "train_task",
]

Spec = tuple["DQNConfig", int, str]
"""One training run: its configuration, seed and name in the store."""

_PASSES_PER_UNIT = 4
"""Forward-pass equivalents per sampled unit of a timeStep: the update's forward and backward
pass (about 3) and the unit's TD target (1)."""


def forward_macs(network: NetworkConfig) -> int:
    """Multiply-adds of one forward pass of the Q-network of Fig. 5 for one state.

    The conv layers of :func:`sfdqn.networks.conv_specs` on the 48x64 image, the joint branch
    and the two dense layers (their weights: one multiply-add each).
    """
    from sfdqn.actions import NUM_ACTIONS
    from sfdqn.dataset import IMAGE_SHAPE, NUM_JOINT_FEATURES
    from sfdqn.networks import conv_specs

    (height, width), channels, macs = IMAGE_SHAPE, 1, 0
    for spec in conv_specs(network.model):
        height = (height + 2 * spec.padding - spec.kernel) // spec.stride + 1
        width = (width + 2 * spec.padding - spec.kernel) // spec.stride + 1
        macs += height * width * spec.out_channels * channels * spec.kernel**2
        channels = spec.out_channels
    features = height * width * channels + network.joint_units
    macs += NUM_JOINT_FEATURES * network.joint_units
    macs += features * network.hidden_units + network.hidden_units * NUM_ACTIONS
    return macs


def run_cost(dqn: DQNConfig, num_test_states: int) -> float:
    """Estimated arithmetic of a run, in forward passes' multiply-adds: its scheduling weight.

    M timeSteps of T units (about 4 passes each: the update's forward and backward pass and
    the unit's TD target) and M / E evaluations of ``num_test_states`` states, times
    :func:`forward_macs`. Per-call overheads, which dominate the smallest networks, are left
    out: the estimate only orders the runs (longest first) and never enters a result.
    """
    per_step = dqn.units_per_step * _PASSES_PER_UNIT
    per_eval = num_test_states
    passes = dqn.num_steps * per_step + dqn.num_steps // dqn.eval_every * per_eval
    return float(passes * forward_macs(dqn.network))


@dataclass(frozen=True)
class TrainTask:
    """One training run as a worker receives it: what to train, and where its data lie.

    A worker reads the dataset from the results folder (a shared path for a cluster's
    workers), once per process, and splits it as the client did; the checksums of the client's
    D_train and D_test are carried along, so a worker that sees other data refuses to train.
    The datasets travel by path rather than inside each task (tens of MB, a copy per task) or
    scattered from the client (its memory, and an upload to every worker): every worker must see
    the results folder anyway, to write its run there. A split that is not the one of a file in
    the store (a caller's own datasets) travels inside the task, as ``data``. The run's key
    travels too: a worker whose run has another key (other data, another engine) refuses it.
    """

    cfg: ReproduceConfig
    store_root: str
    dataset: str  # name in the store, without .npz
    train_checksum: str
    test_checksum: str
    dqn: DQNConfig
    seed: int
    name: str
    key: str
    data: tuple[OfflineDataset, OfflineDataset] | None = None


_SPLITS: dict[tuple[str, str, str], tuple[OfflineDataset, OfflineDataset]] = {}
"""This process's datasets, split: (path, D_train's and D_test's checksums) -> (D_train, D_test)."""

_MAX_SPLITS = 8


def _split_of(task: TrainTask) -> tuple[OfflineDataset, OfflineDataset]:
    """D_train and D_test of ``task``'s dataset, read and split once per process."""
    from sfdqn.dataset import OfflineDataset

    if task.data is not None:
        return task.data
    path = str(Path(task.store_root) / f"{task.dataset}.npz")
    key = (path, task.train_checksum, task.test_checksum)
    if key not in _SPLITS:
        train_ds, test_ds = get_split(task.cfg, OfflineDataset.load(path))
        if (train_ds.checksum(), test_ds.checksum()) != key[1:]:
            raise ValueError(
                f"{path}: this worker's dataset differs from the client's (is the results "
                "folder shared, and the same version of sfdqn installed?)"
            )
        if len(_SPLITS) >= _MAX_SPLITS:
            _SPLITS.pop(next(iter(_SPLITS)))
        _SPLITS[key] = (train_ds, test_ds)
    return _SPLITS[key]


def remember_split(
    cfg: ReproduceConfig,
    store: Store,
    dataset: str,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
) -> bool:
    """Give this process's tasks the split the caller holds (no second read of the file).

    Returns whether the store's file ``dataset`` splits into it (then workers may read it).
    """
    from sfdqn.dataset import OfflineDataset

    path = store.path(f"{dataset}.npz")
    key = (str(path), train_ds.checksum(), test_ds.checksum())
    if key not in _SPLITS:
        try:
            split = get_split(cfg, OfflineDataset.load(path))
        except (FileNotFoundError, ValueError):
            return False
        if (split[0].checksum(), split[1].checksum()) != key[1:]:
            return False
        _SPLITS[key] = (train_ds, test_ds)
    return True


def train_task(task: TrainTask) -> str:
    """Run (or reuse) ``task``'s training run in this process; returns its name.

    Raises:
        ValueError: The run this process makes of the task has another key than the client's.
    """
    train_ds, test_ds = _split_of(task)
    run = TrainingRun.of(
        task.cfg, train_ds, test_ds, task.dqn, seed=task.seed, name=task.name, dataset=task.dataset
    )
    if run.key != task.key:
        raise ValueError(
            f"{task.name}: this worker's run has key {run.key}, the client's {task.key} (the "
            "same data, the same version of sfdqn and the same engines?)"
        )
    train_run(run, Store(Path(task.store_root)), progress=False)
    return task.name


def run_pool(
    cfg: ReproduceConfig,
    store: Store,
    runs: Sequence[TrainingRun],
    *,
    progress: bool = True,
    executor: Executor | None = None,
) -> list[str]:
    """Train the ``runs`` that are not complete and current, on ``executor``.

    The default executor is ``cfg.workers`` single-threaded local processes
    (:class:`sfdqn.executors.LocalExecutor`). The missing runs go longest first
    (:func:`run_cost`), so that the workers stay busy to the end; each run is bit-identical to
    a run in the main process, so the results depend neither on the executor, nor on the number
    of workers, nor on the order. Returns the names trained.

    Raises:
        TaskError: A run failed; the message names it and carries its traceback. The other
            runs completed and are stored.
    """
    from sfdqn.executors import local_executor, raise_failures

    missing = [run for run in runs if load_record(store, run.name, run.key) is None]
    missing.sort(key=lambda run: -run_cost(run.dqn, np.unique(run.test_ds.obs_index).size))
    tasks = []
    for run in missing:
        stored = remember_split(cfg, store, run.dataset, run.train_ds, run.test_ds)
        sums = run.train_ds.checksum(), run.test_ds.checksum()
        data = None if stored else (run.train_ds, run.test_ds)  # not a file's: inside the task
        tasks.append(
            TrainTask(
                cfg, str(store.root), run.dataset, *sums, run.dqn, run.seed, run.name, run.key, data
            )
        )
    with contextlib.ExitStack() as stack:
        if executor is None:
            workers = max(1, min(cfg.workers, os.cpu_count() or 1))
            executor = stack.enter_context(local_executor(workers))
        results = executor.map(
            train_task,
            tasks,
            labels=[t.name for t in tasks],
            desc="training runs",
            progress=progress,
        )
    raise_failures(results, "training runs")
    return [t.name for t in tasks]


def train_many(
    cfg: ReproduceConfig,
    store: Store,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    specs: list[Spec],
    *,
    dataset: str = "dataset",
    progress: bool = True,
) -> list[TrainRecord]:
    """Several training runs ``(dqn, seed, name)`` on one split, the missing ones in parallel.

    ``dataset`` is the split's dataset's name in the store. Each run is made once
    (:meth:`~sfdqn.experiments.stages.TrainingRun.of`: its data and key); see :func:`run_pool`.
    Returns the records in the order of ``specs``.
    """
    runs = [
        TrainingRun.of(cfg, train_ds, test_ds, d, seed=s, name=n, dataset=dataset)
        for d, s, n in specs
    ]
    run_pool(cfg, store, runs, progress=progress)
    return [train_run(run, store, progress=progress) for run in runs]


def parallel_map(
    fn: Callable[[Any], Any],
    tasks: Sequence[Any],
    workers: int,
    *,
    desc: str,
    progress: bool = True,
) -> list[Any]:
    """``[fn(t) for t in tasks]`` in up to ``workers`` spawned processes, in the order of tasks.

    ``fn`` must be a module-level function and the tasks picklable; each task must give the
    same result in any process (seeded, single-threaded), so the results do not depend on the
    number of workers.
    """
    from sfdqn.executors import local_executor, raise_failures

    workers = max(1, min(workers, os.cpu_count() or 1))
    with local_executor(workers) as executor:
        results = executor.map(fn, list(tasks), desc=desc, progress=progress)
    return raise_failures(results, desc)
