"""The missing training runs of every chapter, in parallel processes. Chapters 5-8.

A training run (Algorithm 2, Sec. III-D, with the schedule of Sec. IV-C) is bit-identical in a
worker process and in the main one, so the results depend neither on the number of workers nor on
the order of the runs. The order is chosen for speed only: the longest runs start first, so that
the cores stay busy to the end. How long a run takes is estimated from its network's arithmetic
(:func:`run_cost`); the estimate orders the runs and nothing else.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from sfdqn.experiments.store import Store, TrainRecord, get_training, load_record, run_key

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.dqn import DQNConfig
    from sfdqn.networks import NetworkConfig
    from sfdqn.reproduce import ReproduceConfig

__all__ = ["Job", "Spec", "forward_macs", "parallel_map", "run_cost", "run_pool", "train_many"]

Spec = tuple["DQNConfig", int, str]
"""One training run: its configuration, seed and name in the store."""

Job = tuple["OfflineDataset", "OfflineDataset", "DQNConfig", int, str]
"""A training run with its data: ``(D_train, D_test, dqn, seed, name)``."""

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


def _train_job(job: tuple) -> str:
    cfg, store, train_ds, test_ds, dqn, seed, name = job
    get_training(cfg, store, train_ds, test_ds, dqn, seed=seed, name=name, progress=False)
    return name


def run_pool(
    cfg: ReproduceConfig, store: Store, jobs: list[Job], *, progress: bool = True
) -> list[str]:
    """Train the runs of ``jobs`` that are not complete and current, in parallel processes.

    ``cfg.workers`` single-threaded processes take the missing runs longest first
    (:func:`run_cost`), so that the cores stay busy to the end; each run is bit-identical to a
    run in the main process, so the results do not depend on the number of workers or the
    order. Returns the names trained.
    """
    from tqdm.auto import tqdm

    missing = [
        (tr, te, d, s, n)
        for tr, te, d, s, n in jobs
        if load_record(store, n, run_key(cfg, d, s, tr, te)) is None
    ]
    missing.sort(key=lambda job: -run_cost(job[2], np.unique(job[1].obs_index).size))
    workers = min(cfg.workers, len(missing), os.cpu_count() or 1)
    if workers > 1:
        import multiprocessing as mp

        tasks = [(cfg, store, tr, te, d, s, n) for tr, te, d, s, n in missing]
        pool = mp.get_context("spawn").Pool(workers)
        try:
            done = pool.imap_unordered(_train_job, tasks, chunksize=1)
            for _ in tqdm(done, total=len(tasks), desc="training runs", disable=not progress):
                pass
        finally:
            pool.close()
            pool.join()
    else:
        for tr, te, d, s, n in missing:
            get_training(cfg, store, tr, te, d, seed=s, name=n, progress=progress)
    return [n for *_, n in missing]


def train_many(
    cfg: ReproduceConfig,
    store: Store,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    specs: list[Spec],
    *,
    progress: bool = True,
) -> list[TrainRecord]:
    """Several training runs ``(dqn, seed, name)`` on one split, the missing ones in parallel.

    See :func:`run_pool`; returns the records in the order of ``specs``.
    """
    run_pool(cfg, store, [(train_ds, test_ds, d, s, n) for d, s, n in specs], progress=progress)
    return [
        get_training(cfg, store, train_ds, test_ds, d, seed=s, name=n, progress=progress)
        for d, s, n in specs
    ]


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
    from tqdm.auto import tqdm

    workers = min(workers, len(tasks), os.cpu_count() or 1)
    if workers <= 1:
        return [fn(t) for t in tqdm(tasks, desc=desc, disable=not progress)]
    import multiprocessing as mp

    pool = mp.get_context("spawn").Pool(workers)
    try:
        done = pool.imap(fn, tasks, chunksize=1)
        return list(tqdm(done, total=len(tasks), desc=desc, disable=not progress))
    finally:
        pool.close()
        pool.join()
