"""Fig. 7 with its spread over seeds, and the floors and ceilings of precision. Chapter 6.

The paper's protocol (Algorithm 2, Sec. IV-C) for every model and seed; precision as Sec. V-B
defines it ("proper actions" by the paper's good sets) beside the true precision the simulator's
ground truth allows, and the references the paper could not report: a random policy, the
behaviour policy, the best constant action and the oracle.

The typed result lives in :mod:`sfdqn.experiments.learning_result`, its reading in
:mod:`sfdqn.experiments.learning_reading`; both are re-exported here.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from sfdqn.experiments.learning_reading import (
    curve_table,
    learning_curve_findings,
    training_run_findings,
)
from sfdqn.experiments.learning_result import CurveSummary, LearningCurvesResult, References
from sfdqn.experiments.pool import Spec, train_many
from sfdqn.metrics import BAND_CLASSES

if TYPE_CHECKING:
    from sfdqn.config import RewardConfig
    from sfdqn.dataset import OfflineDataset
    from sfdqn.experiments.store import Store, TrainRecord
    from sfdqn.policy import SFDQNPolicy
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "CurveSummary",
    "LearningCurvesResult",
    "References",
    "class_shares",
    "curve_specs",
    "curve_summary",
    "curve_table",
    "learning_curve_findings",
    "learning_curves",
    "learning_curves_result",
    "other_update",
    "policy_precision",
    "reference_precisions",
    "training_run_findings",
]


def curve_specs(cfg: ReproduceConfig, update: str | None = None) -> list[Spec]:
    """The runs of :func:`learning_curves`: every model and seed, in ``update`` mode."""
    update = cfg.dqn.update if update is None else update
    specs = []
    for model in cfg.models:
        dqn = replace(cfg.dqn, update=update, network=replace(cfg.dqn.network, model=model))
        specs += [(dqn, seed, f"train/{model}-{update}-s{seed}") for seed in cfg.seeds_of(model)]
    return specs


def other_update(cfg: ReproduceConfig) -> tuple[ReproduceConfig, str]:
    """The runs of the other update reading (chapter 8): the first model, the ablation seeds.

    Returns the configuration whose :func:`learning_curves` they are, and the update mode
    (``minibatch`` when the book's is ``per_unit``, and the other way round).
    """
    other = "minibatch" if cfg.dqn.update == "per_unit" else "per_unit"
    first = replace(cfg, models=cfg.models[:1], seeds=cfg.ablation_seed_list, model_seeds=())
    return first, other


def learning_curves(
    cfg: ReproduceConfig,
    store: Store,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    *,
    update: str | None = None,
    progress: bool = True,
) -> dict[str, list[TrainRecord]]:
    """The paper's protocol (Algorithm 2) for every model and seed: Fig. 7 with spread."""
    specs = curve_specs(cfg, update)
    records = iter(train_many(cfg, store, train_ds, test_ds, specs, progress=progress))
    return {model: [next(records) for _ in cfg.seeds_of(model)] for model in cfg.models}


def curve_summary(recs: list[TrainRecord]) -> dict[str, object]:
    """The :class:`~sfdqn.experiments.learning_result.CurveSummary` of one run's seeds, as JSON."""
    return CurveSummary.from_records(recs).to_json()


def class_shares(test_ds: OfflineDataset, reward_cfg: RewardConfig | None = None) -> list[float]:
    """Shares of D_test's distinct states below, in and above the band (the weights w_k).

    The paper's precision is their weighted sum of the per-class precisions (chapter 6).
    """
    from sfdqn.metrics import band_class

    frames = np.unique(test_ds.obs_index)
    classes = band_class(test_ds.contact_rates[frames].astype(np.float64), reward_cfg)
    counts = np.bincount(classes, minlength=len(BAND_CLASSES))
    return (counts / counts.sum()).tolist()


def policy_precision(
    policy: SFDQNPolicy,
    test_ds: OfflineDataset,
    *,
    images: np.ndarray | None = None,
    reward_cfg: RewardConfig | None = None,
) -> dict[str, float]:
    """Paper and true precision (Sec. V-B) of a policy's greedy actions on the test states.

    Args:
        policy: An :class:`sfdqn.policy.SFDQNPolicy`.
        test_ds: D_test.
        images: Replacement images of the test states (e.g. with a moved background), in the
            order of ``np.unique(test_ds.obs_index)``; the dataset's own by default.
        reward_cfg: The band.
    """
    from sfdqn.actions import ActionSubsets
    from sfdqn.config import RewardConfig
    from sfdqn.dataset import true_good_actions
    from sfdqn.metrics import paper_good_actions, precision

    reward_cfg = RewardConfig() if reward_cfg is None else reward_cfg
    frames = np.unique(test_ds.obs_index)
    rates = test_ds.contact_rates[frames].astype(np.float64)
    subsets = ActionSubsets(**test_ds.meta["action_subsets"])
    imgs = test_ds.images[frames] if images is None else images
    actions = policy.greedy_actions(imgs, test_ds.joints[frames])
    probes = test_ds.probe_contact_rates[frames]
    return {
        "precision": precision(actions, paper_good_actions(rates, subsets, reward_cfg)),
        "true_precision": precision(actions, true_good_actions(probes, rates, reward_cfg)),
    }


def reference_precisions(
    test_ds: OfflineDataset, reward_cfg: RewardConfig | None = None
) -> dict[str, float]:
    """Precision floors and ceilings on D_test that the paper could not report (Sec. V-B).

    ``random`` / ``behaviour``: a uniformly random policy and the behaviour policy's own
    actions, judged by the paper's good sets; ``constant``: the best single action for every
    state (:func:`sfdqn.metrics.constant_precision`); ``*_true``: the same judged by the
    simulator's ground truth; ``oracle``: the share of test states where some action is truly
    good (the theoretical maximum of the true precision); ``oracle_paper``: the same share for
    the paper's good sets (1.0 wherever every state has a paper-good action).
    """
    from sfdqn.actions import ActionSubsets
    from sfdqn.config import RewardConfig
    from sfdqn.dataset import true_good_actions
    from sfdqn.metrics import (
        behaviour_precision,
        constant_precision,
        oracle_precision,
        paper_good_actions,
        random_precision,
    )

    reward_cfg = RewardConfig() if reward_cfg is None else reward_cfg
    subsets = ActionSubsets(**test_ds.meta["action_subsets"])
    paper = paper_good_actions(test_ds.contact_rates.astype(np.float64), subsets, reward_cfg)
    true = true_good_actions(test_ds, reward_cfg=reward_cfg)
    states = np.unique(test_ds.obs_index)
    return {
        "random": random_precision(paper[states]),
        "behaviour": behaviour_precision(test_ds, paper),
        "constant": constant_precision(paper[states]),
        "random_true": random_precision(true[states]),
        "behaviour_true": behaviour_precision(test_ds, true),
        "constant_true": constant_precision(true[states]),
        "oracle": oracle_precision(true[states]),
        "oracle_paper": oracle_precision(paper[states]),
    }


def learning_curves_result(
    runs: dict[str, list[TrainRecord]],
    test_ds: OfflineDataset,
    reward_cfg: RewardConfig | None = None,
) -> LearningCurvesResult:
    """:func:`learning_curves`' runs as the typed study, with D_test's references and weights."""
    return LearningCurvesResult(
        curves={m: CurveSummary.from_records(recs) for m, recs in runs.items()},
        references=References(**reference_precisions(test_ds, reward_cfg)),
        class_shares=np.asarray(class_shares(test_ds, reward_cfg), dtype=np.float64),
    )
