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

from dataclasses import asdict, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from sfdqn.experiments.pool import Spec, train_many
from sfdqn.experiments.stages import get_dataset, get_split, get_training
from sfdqn.experiments.store import Store, TrainRecord, fingerprint

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.env import EnvConfig
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "AblationRun",
    "ablation_runs",
    "alternative_specs",
    "input_scaling_ablation",
    "network_ablation",
    "network_specs",
    "offline_alternatives",
    "scaling_specs",
    "threshold_delta_ablation",
]

AblationRun = tuple[
    "EnvConfig", str, "OfflineDataset", "OfflineDataset", "OfflineDataset", list[Spec]
]
"""A variant of :func:`threshold_delta_ablation`: its world, its dataset's name in the store, the
dataset, D_train, D_test and the runs."""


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
) -> dict[str, Any]:
    """The dataset and the paper's protocol under other thresholds and the paper's delta.

    Per variant: the dataset's statistics, and per seed the best (chosen on D_val, reported on
    D_test) and final paper precision and the final true precision; ``*_mean`` over the seeds.
    ``runs`` is :func:`ablation_runs`'s result when the caller has it already (else it is built
    here).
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
        rows[label] = {
            "share_in_band": float(np.mean(in_band(cr.astype(np.float64), env.reward))),
            "share_no_contact": float(np.mean(cr <= cfg.closed_loop.contact_floor)),
            "unsafe": int(ds.terminated.sum()),
            "episodes": int(ds.num_episodes),
            "max_contact_rate": float(cr.max()),
            **_per_seed(recs),
        }
    return rows


def _per_seed(recs: list[TrainRecord]) -> dict[str, Any]:
    """Best and final precisions of the seeds of one variant, and their means."""
    out: dict[str, Any] = {
        "seeds": [int(r.meta["seed"]) for r in recs],
        "best_precision": [float(r.meta["best_precision"]) for r in recs],
        "best_step": [int(r.meta["best_step"]) for r in recs],
        "final_precision": [float(r.curves["precision"][-1]) for r in recs],
        "final_true_precision": [float(r.curves["true_precision"][-1]) for r in recs],
    }
    for k in ("best_precision", "final_precision", "final_true_precision"):
        out[f"{k}_mean"] = float(np.mean(out[k]))
    return out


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
) -> dict[str, Any]:
    """The literal stride-1 networks against the strided defaults, on a short protocol.

    Minibatch updates, ``literal_steps`` timeSteps and an evaluation every
    ``literal_eval_every`` for both, ``ablation_seeds`` seeds: the
    literal networks' first dense layer holds millions of weights and costs tens of
    milliseconds a step, so the full M of 20,000 would cost more than the rest of the book.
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
        rows[model] = {
            "parameters": count_parameters(build_q_net(network)),
            "seconds": float(np.mean([r.meta.get("seconds_this_call", np.nan) for r in recs])),
            "steps": int(recs[0].meta["steps_done"]),
            **_per_seed(recs),
        }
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
) -> dict[str, dict[str, Any]]:
    """The paper's protocol with the raw inputs (``standardize_inputs`` off) beside the default.

    The first model of the learning curves, trained again for the ablation seeds with the image
    only centred and the joints as they are; ``standardised`` are the learning-curve runs of the
    same model and seeds. The gain the assumption buys (chapter 8).
    """
    raw = [
        get_training(cfg, store, train_ds, test_ds, dqn, seed=seed, name=name, progress=progress)
        for dqn, seed, name in scaling_specs(cfg)
    ]

    def row(recs: list[TrainRecord]) -> dict[str, Any]:
        counts = np.stack([r.curves["action_counts"][-1] for r in recs])
        return {
            **_per_seed(recs),
            "final_class_precision": np.mean(
                [r.curves["class_precision"][-1] for r in recs], axis=0
            ).tolist(),
            "greedy_actions_used": [int(np.count_nonzero(c)) for c in counts],
            "top_action_share": [float(c.max() / max(c.sum(), 1)) for c in counts],
        }

    return {"standardised (default)": row(standardised), "raw inputs": row(raw)}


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
