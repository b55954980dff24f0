"""What the companion's own choices change: the ablations of chapter 8.

* The threshold of the image pipeline (Sec. III-A) and the paper's action step (Sec. III-B):
  each variant collects its own dataset and trains a short run on it.
* The literal stride-1 Q-networks of Fig. 5 (Sec. IV-C) against the strided defaults.
* The raw inputs against the standardised ones (the paper gives no input scaling).
* Double DQN and a conservative (CQL) penalty against the paper's DQN, on the same data.

Every training run here is one of :mod:`sfdqn.experiments.store`, so ``sfdqn reproduce`` trains
them in its pool and the chapter reads them back.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from sfdqn.experiments import result_json as rj
from sfdqn.experiments.pool import Spec, train_many
from sfdqn.experiments.stages import get_dataset, get_split, get_training
from sfdqn.experiments.store import Store, TrainRecord, fingerprint
from sfdqn.metrics import FINAL_EVALUATIONS, curve_final

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.env import EnvConfig
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "AblationRun",
    "NetworkRow",
    "ScalingRow",
    "SeedRuns",
    "ThresholdDeltaRow",
    "ablation_runs",
    "alternative_specs",
    "input_scaling_ablation",
    "network_ablation",
    "network_specs",
    "offline_alternatives",
    "scaling_specs",
    "study_rows",
    "threshold_delta_ablation",
]

AblationRun = tuple[
    "EnvConfig", str, "OfflineDataset", "OfflineDataset", "OfflineDataset", list[Spec]
]
"""A variant of :func:`threshold_delta_ablation`: its world, its dataset's name in the store, the
dataset, D_train, D_test and the runs."""


# ------------------------------------------------------------------------- the rows typed
_MEANS = ("best_precision", "final_precision", "final_true_precision")


@dataclass(frozen=True, eq=False)
class SeedRuns:
    """Best and final precisions of the seeds of one ablation variant (Algorithm 2's protocol).

    Attributes:
        seeds: (S,) training seeds.
        best_precision: (S,) paper precision on D_test at the step chosen on D_val.
        best_step: (S,) that step.
        final_precision: (S,) final paper precision: the mean of the last
            :data:`~sfdqn.metrics.FINAL_EVALUATIONS` evaluations (the book's one "final").
        final_true_precision: (S,) final true precision, the same mean.
    """

    seeds: NDArray[np.int64]
    best_precision: NDArray[np.float64]
    best_step: NDArray[np.int64]
    final_precision: NDArray[np.float64]
    final_true_precision: NDArray[np.float64]

    def __post_init__(self) -> None:
        for name in ("best_precision", "best_step", "final_precision", "final_true_precision"):
            if np.shape(getattr(self, name)) != np.shape(self.seeds):
                raise ValueError(f"{name} must have one value per seed ({len(self.seeds)})")

    @classmethod
    def from_records(cls, recs: list[TrainRecord]) -> SeedRuns:
        """The runs of ``recs``, one per seed."""
        return cls(
            seeds=np.array([int(r.meta["seed"]) for r in recs], dtype=np.int64),
            best_precision=np.array([float(r.meta["best_precision"]) for r in recs]),
            best_step=np.array([int(r.meta["best_step"]) for r in recs], dtype=np.int64),
            final_precision=np.array([float(curve_final(r.curves["precision"])) for r in recs]),
            final_true_precision=np.array(
                [float(curve_final(r.curves["true_precision"])) for r in recs]
            ),
        )

    def to_json(self) -> dict[str, object]:
        """The per-seed lists and their means (``<name>_mean``), as the ablation rows hold them."""
        out: dict[str, object] = {
            "seeds": self.seeds.tolist(),
            "best_precision": self.best_precision.tolist(),
            "best_step": self.best_step.tolist(),
            "final_precision": self.final_precision.tolist(),
            "final_true_precision": self.final_true_precision.tolist(),
        }
        for k in _MEANS:
            out[f"{k}_mean"] = float(np.mean(out[k]))
        return out

    @classmethod
    def from_json(cls, d: Mapping[str, object], where: str) -> SeedRuns:
        """The runs from :meth:`to_json`'s keys (the stored means are recomputed, not read)."""
        return cls(
            seeds=rj.array(d, "seeds", where, 1, integers=True),
            best_precision=rj.array(d, "best_precision", where, 1),
            best_step=rj.array(d, "best_step", where, 1, integers=True),
            final_precision=rj.array(d, "final_precision", where, 1),
            final_true_precision=rj.array(d, "final_true_precision", where, 1),
        )


@dataclass(frozen=True, eq=False)
class ThresholdDeltaRow:
    """A variant of :func:`threshold_delta_ablation`: its own dataset, and its runs on it.

    Attributes:
        share_in_band: Share of the dataset's states in the band of Eq. 2.
        share_no_contact: Share at or below the contact floor.
        unsafe: Unsafe contacts (terminated units).
        episodes: Episodes of the collection.
        max_contact_rate: The largest ContactRate.
        runs: The variant's training runs.
    """

    share_in_band: float
    share_no_contact: float
    unsafe: int
    episodes: int
    max_contact_rate: float
    runs: SeedRuns

    def to_json(self) -> dict[str, object]:
        """The row as ``results.json``'s ``ablations`` holds it."""
        return {
            "share_in_band": self.share_in_band,
            "share_no_contact": self.share_no_contact,
            "unsafe": self.unsafe,
            "episodes": self.episodes,
            "max_contact_rate": self.max_contact_rate,
            **self.runs.to_json(),
        }

    @classmethod
    def from_json(cls, d: object, where: str = "ablation") -> ThresholdDeltaRow:
        """A row from :meth:`to_json`'s layout; ValueError naming a bad field."""
        d = rj.record(d, where)
        return cls(
            share_in_band=rj.number(d, "share_in_band", where),
            share_no_contact=rj.number(d, "share_no_contact", where),
            unsafe=rj.integer(d, "unsafe", where),
            episodes=rj.integer(d, "episodes", where),
            max_contact_rate=rj.number(d, "max_contact_rate", where),
            runs=SeedRuns.from_json(d, where),
        )


@dataclass(frozen=True, eq=False)
class NetworkRow:
    """A network of :func:`network_ablation` (strided or literal) and its short runs.

    Attributes:
        parameters: Trainable weights of the network.
        seconds: Mean training seconds of a run (NaN where unknown).
        steps: timeSteps each run trained.
        runs: The runs.
    """

    parameters: int
    seconds: float
    steps: int
    runs: SeedRuns

    def to_json(self) -> dict[str, object]:
        """The row as ``results.json``'s ``network_ablation`` holds it."""
        return {
            "parameters": self.parameters,
            "seconds": self.seconds,
            "steps": self.steps,
            **self.runs.to_json(),
        }

    @classmethod
    def from_json(cls, d: object, where: str = "network ablation") -> NetworkRow:
        """A row from :meth:`to_json`'s layout; ValueError naming a bad field."""
        d = rj.record(d, where)
        return cls(
            parameters=rj.integer(d, "parameters", where),
            seconds=rj.number(d, "seconds", where),
            steps=rj.integer(d, "steps", where),
            runs=SeedRuns.from_json(d, where),
        )


@dataclass(frozen=True, eq=False)
class ScalingRow:
    """An input scaling of :func:`input_scaling_ablation` and what its greedy policies do.

    Attributes:
        runs: The runs.
        final_class_precision: (3,) mean over seeds of the final precision below, in and above
            the band (each the mean of its last :data:`~sfdqn.metrics.FINAL_EVALUATIONS`
            evaluations).
        greedy_actions_used: (S,) distinct actions the greedy policy takes on D_test at the
            last evaluation (the final weights).
        top_action_share: (S,) share of D_test's states given its most frequent action there.
    """

    runs: SeedRuns
    final_class_precision: NDArray[np.float64]
    greedy_actions_used: NDArray[np.int64]
    top_action_share: NDArray[np.float64]

    def to_json(self) -> dict[str, object]:
        """The row as ``results.json``'s ``input_scaling`` holds it."""
        return {
            **self.runs.to_json(),
            "final_class_precision": self.final_class_precision.tolist(),
            "greedy_actions_used": self.greedy_actions_used.tolist(),
            "top_action_share": self.top_action_share.tolist(),
        }

    @classmethod
    def from_json(cls, d: object, where: str = "input scaling") -> ScalingRow:
        """A row from :meth:`to_json`'s layout; ValueError naming a bad field."""
        d = rj.record(d, where)
        return cls(
            runs=SeedRuns.from_json(d, where),
            final_class_precision=rj.array(d, "final_class_precision", where, 1),
            greedy_actions_used=rj.array(d, "greedy_actions_used", where, 1, integers=True),
            top_action_share=rj.array(d, "top_action_share", where, 1),
        )


def study_rows(
    found: object,
    row: type[ThresholdDeltaRow] | type[NetworkRow] | type[ScalingRow],
    where: str,
) -> dict[str, ThresholdDeltaRow | NetworkRow | ScalingRow]:
    """An ablation study's stored JSON (label -> row) typed: ``row.from_json`` of each entry."""
    found = rj.record(found, where)
    return {label: row.from_json(r, f"{where} {label!r}") for label, r in found.items()}


# ------------------------------------------------------------------- threshold and delta
def ablation_runs(
    cfg: ReproduceConfig, store: Store, *, progress: bool = True
) -> dict[str, AblationRun]:
    """The variants of :func:`threshold_delta_ablation`: world, dataset, split and run spec.

    Each variant collects its own dataset of ``ablation_units`` units (reused when stored) and
    trains the first model with the paper's protocol (full M) for ``ablation_seeds`` seeds.
    """
    from sfdqn.sim.youbot import ArmConfig

    variants = {
        "default": cfg.env,
        "threshold 5": replace(cfg.env, contact=replace(cfg.env.contact, threshold=5)),
        "threshold 15": replace(cfg.env, contact=replace(cfg.env.contact, threshold=15)),
        "delta 0.2 rad (paper)": replace(
            cfg.env, arm=replace(cfg.env.arm, delta=ArmConfig.paper().delta)
        ),
    }
    dqn = replace(cfg.dqn, network=replace(cfg.dqn.network, model=cfg.models[0]))
    small = replace(cfg, dataset=replace(cfg.dataset, num_units=cfg.ablation_units))
    out = {}
    for label, env in variants.items():
        tag = fingerprint(asdict(env))[:8]
        name = f"ablation/dataset-{tag}"
        ds = get_dataset(small, store, env=env, name=name, progress=progress)
        tr, te = get_split(small, ds)
        specs = [(dqn, seed, f"ablation/train-{tag}-s{seed}") for seed in cfg.ablation_seed_list]
        out[label] = (env, name, ds, tr, te, specs)
    return out


def threshold_delta_ablation(
    cfg: ReproduceConfig,
    store: Store,
    *,
    runs: dict[str, AblationRun] | None = None,
    progress: bool = True,
) -> dict[str, dict[str, object]]:
    """The dataset and the paper's protocol under other thresholds and the paper's delta.

    Per variant: the dataset's statistics, and per seed the best (chosen on D_val, reported on
    D_test) and final paper precision and the final true precision; ``*_mean`` over the seeds.
    ``runs`` is :func:`ablation_runs`'s result when the caller has it already (else it is built
    here). The rows are :class:`ThresholdDeltaRow`'s JSON.
    """
    from sfdqn.reward import in_band

    runs = ablation_runs(cfg, store, progress=progress) if runs is None else runs
    rows = {}
    for label, (env, _, ds, tr, te, specs) in runs.items():
        recs = [
            get_training(cfg, store, tr, te, dqn, seed=seed, name=name, progress=progress)
            for dqn, seed, name in specs
        ]
        cr = ds.contact_rates
        rows[label] = ThresholdDeltaRow(
            share_in_band=float(np.mean(in_band(cr.astype(np.float64), env.reward))),
            share_no_contact=float(np.mean(cr <= cfg.closed_loop.contact_floor)),
            unsafe=int(ds.terminated.sum()),
            episodes=int(ds.num_episodes),
            max_contact_rate=float(cr.max()),
            runs=SeedRuns.from_records(recs),
        ).to_json()
    return rows


# ------------------------------------------------------------------------- the networks
def network_specs(cfg: ReproduceConfig) -> list[Spec]:
    """The runs of :func:`network_ablation`: strided and literal 2-conv, minibatch updates."""
    dqn = replace(
        cfg.dqn, num_steps=cfg.literal_steps, eval_every=cfg.literal_eval_every, update="minibatch"
    )
    return [
        (
            replace(dqn, network=replace(dqn.network, model=model)),
            seed,
            f"ablation/{model}-minibatch-m{cfg.literal_steps}-s{seed}",
        )
        for model in ("shallow", "shallow_literal")
        for seed in cfg.ablation_seed_list
    ]


def network_ablation(
    cfg: ReproduceConfig,
    store: Store,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    *,
    progress: bool = True,
) -> dict[str, dict[str, object]]:
    """The literal stride-1 networks against the strided defaults, on a short protocol.

    Minibatch updates, ``literal_steps`` timeSteps and an evaluation every
    ``literal_eval_every`` for both, ``ablation_seeds`` seeds: the
    literal networks' first dense layer holds millions of weights and costs tens of
    milliseconds a step, so the full M of 20,000 would cost more than the rest of the book.
    The rows are :class:`NetworkRow`'s JSON.
    """
    from sfdqn.networks import build_q_net, count_parameters

    by_model: dict[str, list[TrainRecord]] = {}
    for run, seed, name in network_specs(cfg):
        rec = get_training(
            cfg, store, train_ds, test_ds, run, seed=seed, name=name, progress=progress
        )
        by_model.setdefault(run.network.model, []).append(rec)
    rows = {}
    for model, recs in by_model.items():
        network = replace(cfg.dqn.network, model=model)
        rows[model] = NetworkRow(
            parameters=count_parameters(build_q_net(network)),
            seconds=float(np.mean([r.meta.get("seconds_this_call", np.nan) for r in recs])),
            steps=int(recs[0].meta["steps_done"]),
            runs=SeedRuns.from_records(recs),
        ).to_json()
    return rows


# ---------------------------------------------------------------------- input scaling
def scaling_specs(cfg: ReproduceConfig) -> list[Spec]:
    """The runs of :func:`input_scaling_ablation`: the first model, raw inputs, ablation seeds."""
    model = cfg.models[0]
    dqn = replace(cfg.dqn, network=replace(cfg.dqn.network, model=model, standardize_inputs=False))
    return [
        (dqn, seed, f"ablation/{model}-{dqn.update}-unscaled-s{seed}")
        for seed in cfg.ablation_seed_list
    ]


def input_scaling_ablation(
    cfg: ReproduceConfig,
    store: Store,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    standardised: list[TrainRecord],
    *,
    progress: bool = True,
) -> dict[str, dict[str, object]]:
    """The paper's protocol with the raw inputs (``standardize_inputs`` off) beside the default.

    The first model of the learning curves, trained again for the ablation seeds with the image
    only centred and the joints as they are; ``standardised`` are the learning-curve runs of the
    same model and seeds. The gain the assumption buys (chapter 8). The rows are
    :class:`ScalingRow`'s JSON.
    """
    raw = [
        get_training(cfg, store, train_ds, test_ds, dqn, seed=seed, name=name, progress=progress)
        for dqn, seed, name in scaling_specs(cfg)
    ]

    def row(recs: list[TrainRecord]) -> dict[str, object]:
        counts = np.stack([r.curves["action_counts"][-1] for r in recs])
        return ScalingRow(
            runs=SeedRuns.from_records(recs),
            final_class_precision=np.mean(
                [_last_mean(r.curves["class_precision"]) for r in recs], axis=0
            ),
            greedy_actions_used=np.array([int(np.count_nonzero(c)) for c in counts]),
            top_action_share=np.array([float(c.max() / max(c.sum(), 1)) for c in counts]),
        ).to_json()

    return {"standardised (default)": row(standardised), "raw inputs": row(raw)}


def _last_mean(class_precision: NDArray[np.float64]) -> NDArray[np.float64]:
    """(3,) per-class precision, the mean of the last :data:`FINAL_EVALUATIONS` evaluations."""
    return np.nanmean(np.asarray(class_precision)[-FINAL_EVALUATIONS:], axis=0)


# ---------------------------------------------------------------- offline alternatives
def alternative_specs(cfg: ReproduceConfig, cql_alpha: float = 1.0) -> dict[str, list[Spec]]:
    """The runs of :func:`offline_alternatives`, by variant.

    The paper's DQN is the learning-curve run of the same model and seed (same name, so it is
    trained once); the alternatives change one thing each.
    """
    model = cfg.models[0]
    base = replace(cfg.dqn, network=replace(cfg.dqn.network, model=model))
    seeds = cfg.ablation_seed_list
    out = {"DQN (the paper's)": [(base, s, f"train/{model}-{base.update}-s{s}") for s in seeds]}
    variants = {
        "Double DQN": replace(base, double_q=True),
        f"CQL (alpha {cql_alpha:g})": replace(base, cql_alpha=cql_alpha),
    }
    for i, (name, run) in enumerate(variants.items(), start=1):
        out[name] = [(run, s, f"offline/v{i}-s{s}") for s in seeds]
    return out


def offline_alternatives(
    cfg: ReproduceConfig,
    store: Store,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    *,
    cql_alpha: float = 1.0,
    progress: bool = True,
) -> dict[str, list[TrainRecord]]:
    """The paper's DQN against Double DQN and a CQL penalty, same data, same protocol.

    The first model, the learning curves' update mode, the paper's M, ``ablation_seeds`` seeds.
    ``cql_alpha`` 1.0 is the usual weight for discrete actions (Kumar et al., 2020), not tuned
    here.
    """
    variants = alternative_specs(cfg, cql_alpha)
    specs = [spec for runs in variants.values() for spec in runs]
    records = iter(train_many(cfg, store, train_ds, test_ds, specs, progress=progress))
    return {name: [next(records) for _ in runs] for name, runs in variants.items()}
