"""The stages that compute: the dataset of Algorithm 1, its split, the training runs. Chapters 4-12.

The store (:mod:`sfdqn.experiments.store`) keeps files, keys and records and runs nothing; this
module is the one caller of the collection (:func:`sfdqn.behaviour.collect`, Algorithm 1,
Sec. III-C) and of the training (:func:`sfdqn.dqn.train`, Algorithm 2, Sec. III-D and IV-C).
Each stage returns what the store holds when it is complete and current, and computes and
stores it otherwise.

A training run is described once, by a :class:`TrainingRun`: its configuration, seed and name,
its data as its network reads them (D_train less D_val, D_val and D_test:
:func:`sfdqn.inputs.network_datasets`, :func:`validation_split`) and its key
(:func:`training_key`), computed once when it is made (:meth:`TrainingRun.of`). The pool
(:func:`sfdqn.experiments.pool.run_pool`), :func:`train_run` and the sweeps take it, so no run's
key or split is computed twice in one process. Runs on one D_train share one validation split
and one transformed copy of the data (:func:`prepared_split`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from sfdqn.experiments import store as st
from sfdqn.experiments.store import Store, TrainRecord, load_record, recompute_notice, save_record

if TYPE_CHECKING:
    from sfdqn.config import ContactConfig
    from sfdqn.dataset import OfflineDataset
    from sfdqn.dqn import DQNConfig, TrainHistory
    from sfdqn.env import EnvConfig
    from sfdqn.presets import ReproduceConfig
    from sfdqn.runtime import RuntimeConfig

__all__ = [
    "TrainingRun",
    "dataset_summary",
    "get_dataset",
    "get_split",
    "get_training",
    "prepared_split",
    "run_key",
    "train_run",
    "training_key",
    "validation_split",
]


# ------------------------------------------------------------------------- the dataset
def get_dataset(
    cfg: ReproduceConfig,
    store: Store,
    *,
    env: EnvConfig | None = None,
    name: str = "dataset",
    progress: bool = True,
    workers: int | None = None,
) -> OfflineDataset:
    """The offline dataset of Algorithm 1: loaded if valid and current, else collected and saved.

    ``workers`` are the collection's processes (:func:`sfdqn.behaviour.collect`; its result does
    not depend on them): pass 1 inside a worker process, which may not start processes of its
    own. The file is ``<name>.npz``, keyed by :func:`sfdqn.experiments.store.dataset_key`.
    """
    from sfdqn.behaviour import CollectConfig, collect
    from sfdqn.dataset import OfflineDataset

    env = cfg.env if env is None else env
    collect_cfg = CollectConfig()
    key = st.dataset_key(cfg.dataset.num_units, cfg.data_seed, env, collect_cfg)
    path = store.path(f"{name}.npz")
    if path.is_file():
        try:
            ds = OfflineDataset.load(path)
            if ds.meta.get("fingerprint") == key:
                return ds
        except ValueError as exc:  # damaged, or of another format version: collect again
            recompute_notice(exc)
    ds = collect(
        cfg.dataset.num_units,
        seed=cfg.data_seed,
        env_cfg=env,
        cfg=collect_cfg,
        progress=progress,
        workers=workers,
    )
    ds = replace(ds, meta={**ds.meta, "fingerprint": key})
    path.parent.mkdir(parents=True, exist_ok=True)
    ds.save(path)
    return ds


def get_split(cfg: ReproduceConfig, ds: OfflineDataset) -> tuple[OfflineDataset, OfflineDataset]:
    """D_train and D_test (Algorithm 2, line 3), by episodes, from the data seed."""
    from sfdqn.seeding import rng

    return ds.split(
        cfg.dataset.test_fraction,
        rng(cfg.data_seed, "split"),
        block_units=cfg.dataset.split_block_units,
    )


def validation_split(
    cfg: ReproduceConfig, train_ds: OfflineDataset
) -> tuple[OfflineDataset, OfflineDataset]:
    """D_train less D_val, and D_val: the validation set carved from D_train by episodes.

    The same grouped split as :func:`get_split` (whole episodes, cut into blocks of
    ``split_block_units``), ``cfg.dataset.val_fraction`` of D_train's units, from the data
    seed: every training run on one D_train fits on the same units and is selected on the same
    D_val. "Best" weights are chosen on D_val and reported on D_test.
    """
    from sfdqn.seeding import rng

    return train_ds.split(
        cfg.dataset.val_fraction,
        rng(cfg.data_seed, "validation"),
        block_units=cfg.dataset.split_block_units,
    )


def dataset_summary(
    ds: OfflineDataset, train_ds: OfflineDataset, test_ds: OfflineDataset
) -> dict[str, Any]:
    """The numbers of a dataset that chapter 4 and the claims read (Sec. V-A), as JSON.

    Its size, episodes and collection time, the action counts (Fig. 6), the largest ContactRate
    and the states above 300, the share of units with a reward, and the sizes of the split.
    """
    return {
        "num_units": ds.num_units,
        "num_episodes": ds.num_episodes,
        "collect_seconds": ds.meta.get("collect_seconds"),
        "action_counts": np.bincount(ds.action, minlength=9).tolist(),
        "max_contact_rate": float(ds.contact_rates.max()),
        "states_above_300": int(np.sum(ds.contact_rates > 300)),
        "share_reward": float(np.mean(ds.reward > 0)),
        "train_units": train_ds.num_units,
        "test_units": test_ds.num_units,
    }


# ---------------------------------------------------------------------- training runs
def training_key(
    dqn: DQNConfig,
    runtime: RuntimeConfig,
    seed: int,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    val_ds: OfflineDataset | None = None,
    contact: ContactConfig | None = None,
) -> str:
    """What a stored training run must have been made with to be reused.

    The science (``dqn``, the conv layers its model names, the seed, both datasets, the contact
    config its policy files carry), the runtime
    (it moves the low digits of the weights) and the version of the engine that ``runtime``
    resolves to on the CPU (:func:`sfdqn.engines.engine_version`).
    """
    from dataclasses import asdict

    from sfdqn.engines import engine_version, resolve_engine
    from sfdqn.networks import conv_specs

    engine = resolve_engine(dqn.update, runtime, "cpu", dqn.network.model)  # what "auto" runs
    return st.fingerprint(
        {
            "dqn": dqn.to_dict(),
            "runtime": runtime.to_dict(),
            "engine": engine_version(engine, dqn.double_q),
            "convs": [asdict(spec) for spec in conv_specs(dqn.network.model)],
            "seed": seed,
            "train": train_ds.checksum(),
            "test": test_ds.checksum(),
            "val": None if val_ds is None else val_ds.checksum(),
            "contact": None if contact is None else asdict(contact),
            "store_format": st.STORE_FORMAT_VERSION,
        }
    )


_PREPARED: dict[tuple[Any, ...], tuple[OfflineDataset, OfflineDataset, OfflineDataset]] = {}
"""This process's splits as networks read them: see :func:`prepared_split`."""

_MAX_PREPARED = 2


def prepared_split(
    cfg: ReproduceConfig, image_input: str, train_ds: OfflineDataset, test_ds: OfflineDataset
) -> tuple[OfflineDataset, OfflineDataset, OfflineDataset]:
    """D_train less D_val, D_val and D_test as a network that reads ``image_input`` reads them.

    ``train_ds`` and ``test_ds`` hold raw images. Both are transformed
    (:func:`sfdqn.inputs.network_datasets`, at the threshold of Eq. 1,
    ``cfg.env.contact.threshold``), then D_val is carved from the transformed D_train
    (:func:`validation_split`). The result is kept for the next runs on the same data (the
    last two splits, by the checksums of the raw data and the settings they depend on): every
    run on one D_train fits on the same objects, whose checksums are computed once.
    """
    from sfdqn.inputs import network_datasets

    threshold = cfg.env.contact.threshold
    memo = (
        train_ds.checksum(),
        test_ds.checksum(),
        image_input,
        threshold,
        cfg.data_seed,
        cfg.dataset.val_fraction,
        cfg.dataset.split_block_units,
    )
    if memo not in _PREPARED:
        net_train, net_test = network_datasets(image_input, threshold, train_ds, test_ds)
        fit_ds, val_ds = validation_split(cfg, net_train)
        if len(_PREPARED) >= _MAX_PREPARED:
            _PREPARED.pop(next(iter(_PREPARED)))
        _PREPARED[memo] = (fit_ds, val_ds, net_test)
    return _PREPARED[memo]


@dataclass(frozen=True, eq=False)
class TrainingRun:
    """One run of Algorithm 2 on one split: what it trains, on which data, under which key.

    Made by :meth:`of`, which transforms and splits the data and computes the key once.

    Attributes:
        name: The run's name in the store.
        dqn: Its schedule and network.
        seed: Its training seed.
        runtime: How it executes (:class:`sfdqn.runtime.RuntimeConfig`; part of its key).
        train_ds: D_train as given, raw images (the file's split: the workers read it again).
        test_ds: D_test as given, raw images.
        fit_ds: D_train less D_val, as the network reads it: what the run fits on.
        val_ds: D_val, as the network reads it: where the best weights are chosen.
        net_test_ds: D_test, as the network reads it: where precision is reported.
        key: Its :func:`training_key`.
        dataset: The store's file (without ``.npz``) that ``train_ds`` and ``test_ds`` were
            split from; a worker process reads it there (:mod:`sfdqn.experiments.pool`).
        contact: The contact config (Eq. 1's threshold and scale) its policy files carry.
    """

    name: str
    dqn: DQNConfig
    seed: int
    runtime: RuntimeConfig
    train_ds: OfflineDataset
    test_ds: OfflineDataset
    fit_ds: OfflineDataset
    val_ds: OfflineDataset
    net_test_ds: OfflineDataset
    key: str
    dataset: str = "dataset"
    contact: ContactConfig | None = None

    @classmethod
    def of(
        cls,
        cfg: ReproduceConfig,
        train_ds: OfflineDataset,
        test_ds: OfflineDataset,
        dqn: DQNConfig,
        *,
        seed: int,
        name: str,
        dataset: str = "dataset",
    ) -> TrainingRun:
        """The run ``name`` of ``dqn`` and ``seed`` on D_train and D_test, under ``cfg.runtime``.

        ``train_ds`` and ``test_ds`` hold raw images; :func:`prepared_split` gives the data
        the network reads, :func:`training_key` the key.
        """
        fit_ds, val_ds, net_test = prepared_split(cfg, dqn.network.image_input, train_ds, test_ds)
        contact = cfg.env.contact
        key = training_key(dqn, cfg.runtime, seed, fit_ds, net_test, val_ds, contact)
        return cls(
            name,
            dqn,
            seed,
            cfg.runtime,
            train_ds,
            test_ds,
            fit_ds,
            val_ds,
            net_test,
            key,
            dataset,
            contact,
        )


def run_key(
    cfg: ReproduceConfig,
    dqn: DQNConfig,
    seed: int,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
) -> str:
    """The :func:`training_key` of the run :func:`get_training` makes on this split."""
    return TrainingRun.of(cfg, train_ds, test_ds, dqn, seed=seed, name="").key


def train_run(run: TrainingRun, store: Store, *, progress: bool = True) -> TrainRecord:
    """The record of ``run``: reused if complete and current, else trained and saved.

    The run fits on ``run.fit_ds``, chooses its best weights on ``run.val_ds`` and reports
    precision on ``run.net_test_ds``. A missing or damaged run is trained (resuming from its
    checkpoint if one of the same run is there; a checkpoint of another run, or a damaged one,
    is deleted) and saved. A complete run's leftover checkpoint is deleted too. A damaged file
    is named on one line of stderr (:func:`sfdqn.experiments.store.recompute_notice`).

    Raises:
        NonFiniteTrainingError: The run diverged (:func:`sfdqn.dqn.train`); nothing is saved.
    """
    from sfdqn.checkpoint import CheckpointError, CheckpointMismatchError
    from sfdqn.dqn import train

    found = load_record(store, run.name, run.key, report=True)
    ckpt = store.path(f"{run.name}.ckpt.pt")
    if found is not None:
        # a run killed between saving its record and deleting its checkpoint leaves the
        # checkpoint behind: the complete record makes it stale
        ckpt.unlink(missing_ok=True)
        return found
    ckpt.parent.mkdir(parents=True, exist_ok=True)

    def fit(resume: bool) -> TrainHistory:
        return train(
            run.fit_ds,
            run.net_test_ds,
            run.dqn,
            seed=run.seed,
            runtime=run.runtime,
            dataset_val=run.val_ds,
            progress=progress,
            checkpoint_path=ckpt,
            resume=resume,
        )

    try:
        history = fit(resume=True)
    except CheckpointError as exc:  # of another run, damaged, or of another format
        if not isinstance(exc, CheckpointMismatchError):
            recompute_notice(exc)
        ckpt.unlink(missing_ok=True)
        history = fit(resume=False)
    record = save_record(store, run.name, history, run.key, run.contact)
    ckpt.unlink(missing_ok=True)
    return record


def get_training(
    cfg: ReproduceConfig,
    store: Store,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    dqn: DQNConfig,
    *,
    seed: int,
    name: str,
    progress: bool = True,
) -> TrainRecord:
    """One run of Algorithm 2 under ``cfg.runtime``, reused if complete and current.

    ``train_ds`` and ``test_ds`` hold raw images; a network that reads another image
    (``dqn.network.image_input``) gets them transformed (:func:`sfdqn.inputs.network_datasets`).
    The run fits on ``train_ds`` less its validation split and chooses its best weights on that
    split (:func:`validation_split`); precision is reported on ``test_ds``. See
    :class:`TrainingRun` and :func:`train_run`.

    Raises:
        NonFiniteTrainingError: The run diverged (:func:`sfdqn.dqn.train`); nothing is saved.
    """
    run = TrainingRun.of(cfg, train_ds, test_ds, dqn, seed=seed, name=name)
    return train_run(run, store, progress=progress)
