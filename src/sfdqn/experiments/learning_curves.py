"""Fig. 7 with its spread over seeds, and the floors and ceilings of precision. Chapter 6.

The paper's protocol (Algorithm 2, Sec. IV-C) for every model and seed; precision as Sec. V-B
defines it ("proper actions" by the paper's good sets) beside the true precision the simulator's
ground truth allows, and the references the paper could not report: a random policy, the
behaviour policy, the best constant action and the oracle.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from sfdqn.experiments import result_json as rj
from sfdqn.experiments.pool import Spec, train_many
from sfdqn.experiments.reading import compare_words, final_interval, model_label, ordered_models
from sfdqn.intervals import Interval, bootstrap_interval, format_interval, format_value
from sfdqn.metrics import (
    BAND_CLASSES,
    FINAL_EVALUATIONS,
    chance_corrected,
    curve_final,
    paired_bootstrap_interval,
)
from sfdqn.seeding import rng

if TYPE_CHECKING:
    import pandas as pd

    from sfdqn.claims import ClaimRules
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


@dataclass(frozen=True, eq=False)
class CurveSummary:
    """The curves and best evaluations of the seeds of one run (Algorithm 2, Fig. 7).

    The form ``results.json`` holds per model (``learning_curves``, ``update_modes``,
    ``offline_alternatives``) and :func:`sfdqn.claims.claims_table` reads.

    Attributes:
        eval_steps: (K,) the timeSteps of the evaluations (every E of Algorithm 2).
        seeds: (S,) the training seeds.
        precision: (S, K) paper precision on D_test (Sec. V-B) per seed and evaluation.
        true_precision: (S, K) the same judged by the simulator's ground truth.
        val_precision: (S, K) paper precision on D_val, on which the best weights are chosen.
        class_precision: (S, K, 3) precision below, in and above the band.
        best_step: (S,) the step chosen on D_val (0: none).
        best_precision: (S,) paper precision on D_test at that step.
        best_true_precision: (S,) true precision on D_test at that step (NaN without one).
        seconds: (S,) training seconds of the call that ran each seed (NaN where unknown).
    """

    eval_steps: NDArray[np.int64]
    seeds: NDArray[np.int64]
    precision: NDArray[np.float64]
    true_precision: NDArray[np.float64]
    val_precision: NDArray[np.float64]
    class_precision: NDArray[np.float64]
    best_step: NDArray[np.int64]
    best_precision: NDArray[np.float64]
    best_true_precision: NDArray[np.float64]
    seconds: NDArray[np.float64]

    SCHEMA = 1
    """The version of :meth:`to_json`'s layout that :meth:`from_json` reads."""

    def __post_init__(self) -> None:
        s, k = len(self.seeds), len(self.eval_steps)
        for name in ("precision", "true_precision", "val_precision"):
            if np.shape(getattr(self, name)) != (s, k):
                raise ValueError(f"{name} must have shape ({s}, {k}) (seeds, evaluations)")
        if np.shape(self.class_precision) != (s, k, len(BAND_CLASSES)):
            raise ValueError(f"class_precision must have shape ({s}, {k}, {len(BAND_CLASSES)})")
        for name in ("best_step", "best_precision", "best_true_precision", "seconds"):
            if np.shape(getattr(self, name)) != (s,):
                raise ValueError(f"{name} must have one value per seed ({s})")

    @classmethod
    def from_records(cls, recs: list[TrainRecord]) -> CurveSummary:
        """The summary of the training runs ``recs`` (one per seed, the same protocol)."""
        if not recs:
            raise ValueError("a curve summary needs at least one training run")

        def at_best(r: TrainRecord, curve: str) -> float:
            step = int(r.meta["best_step"])
            row = int(np.searchsorted(r.curves["eval_steps"], step))
            return float(r.curves[curve][row]) if step > 0 else float("nan")

        def stack(curve: str) -> NDArray[np.float64]:
            return np.stack([r.curves[curve] for r in recs]).astype(np.float64)

        return cls(
            eval_steps=np.asarray(recs[0].curves["eval_steps"], dtype=np.int64),
            seeds=np.array([int(r.meta["seed"]) for r in recs], dtype=np.int64),
            precision=stack("precision"),
            true_precision=stack("true_precision"),
            val_precision=stack("val_precision"),
            class_precision=stack("class_precision"),
            best_step=np.array([int(r.meta["best_step"]) for r in recs], dtype=np.int64),
            best_precision=np.array([float(r.meta["best_precision"]) for r in recs]),
            best_true_precision=np.array([at_best(r, "true_precision") for r in recs]),
            seconds=np.array([float(r.meta.get("seconds_this_call", np.nan)) for r in recs]),
        )

    def to_json(self) -> dict[str, object]:
        """The layout of ``results.json`` (lists of numbers, in the order of the attributes)."""
        return {
            "eval_steps": self.eval_steps.tolist(),
            "seeds": self.seeds.tolist(),
            "precision": self.precision.tolist(),
            "true_precision": self.true_precision.tolist(),
            "val_precision": self.val_precision.tolist(),
            "class_precision": self.class_precision.tolist(),
            "best_step": self.best_step.tolist(),
            "best_precision": self.best_precision.tolist(),
            "best_true_precision": self.best_true_precision.tolist(),
            "seconds": self.seconds.tolist(),
        }

    @classmethod
    def from_json(cls, d: object, where: str = "learning curve") -> CurveSummary:
        """A summary from :meth:`to_json`'s layout.

        Raises:
            ValueError: a field is missing, not a list of numbers, or of the wrong shape.
        """
        d = rj.record(d, where)
        rj.check_schema(d, cls.SCHEMA, where)

        def arr(key: str, ndim: int, integers: bool = False) -> NDArray:
            return rj.array(d, key, where, ndim, integers=integers)

        try:
            return cls(
                eval_steps=arr("eval_steps", 1, True),
                seeds=arr("seeds", 1, True),
                precision=arr("precision", 2),
                true_precision=arr("true_precision", 2),
                val_precision=arr("val_precision", 2),
                class_precision=arr("class_precision", 3),
                best_step=arr("best_step", 1, True),
                best_precision=arr("best_precision", 1),
                best_true_precision=arr("best_true_precision", 1),
                seconds=arr("seconds", 1),
            )
        except ValueError as err:
            if str(err).startswith(where):
                raise
            raise ValueError(f"{where}: {err}") from None


def curve_summary(recs: list[TrainRecord]) -> dict[str, object]:
    """:class:`CurveSummary` of the seeds of one run, as JSON (``results.json``)."""
    return CurveSummary.from_records(recs).to_json()


def class_shares(test_ds: OfflineDataset, reward_cfg: RewardConfig | None = None) -> list[float]:
    """Shares of D_test's distinct states below, in and above the band (the weights w_k).

    The paper's precision is their weighted sum of the per-class precisions (chapter 6).
    """
    from sfdqn.metrics import BAND_CLASSES, band_class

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


@dataclass(frozen=True)
class References:
    """:func:`reference_precisions` typed: the floors and ceilings of precision on D_test.

    Attributes:
        random: A uniformly random policy, by the paper's good sets (Sec. V-B).
        behaviour: The behaviour policy's own actions (Algorithm 1), by the paper's good sets.
        constant: The best single action for every state, by the paper's good sets.
        random_true: ``random`` judged by the simulator's ground truth.
        behaviour_true: ``behaviour`` judged by the ground truth.
        constant_true: ``constant`` judged by the ground truth.
        oracle: The share of test states where some action is truly good.
        oracle_paper: The same share for the paper's good sets (1.0 in results without it).
    """

    random: float
    behaviour: float
    constant: float
    random_true: float
    behaviour_true: float
    constant_true: float
    oracle: float
    oracle_paper: float = 1.0

    def to_json(self) -> dict[str, float]:
        """The layout of ``results.json``'s ``references``."""
        return {
            "random": self.random,
            "behaviour": self.behaviour,
            "constant": self.constant,
            "random_true": self.random_true,
            "behaviour_true": self.behaviour_true,
            "constant_true": self.constant_true,
            "oracle": self.oracle,
            "oracle_paper": self.oracle_paper,
        }

    @classmethod
    def from_json(cls, d: object, where: str = "references") -> References:
        """The references from :meth:`to_json`'s layout; ValueError naming a bad field."""
        d = rj.record(d, where)
        keys = ("random", "behaviour", "constant", "random_true", "behaviour_true")
        values = {k: rj.number(d, k, where) for k in (*keys, "constant_true", "oracle")}
        paper = rj.optional_number(d, "oracle_paper", where)
        return cls(**values, oracle_paper=1.0 if paper is None else paper)


@dataclass(frozen=True, eq=False)
class LearningCurvesResult:
    """The study of chapter 6: every model's curves over seeds, the references, the weights.

    Attributes:
        curves: Model name -> its :class:`CurveSummary` (the book's update mode).
        references: The floors and ceilings of precision on D_test (:class:`References`).
        class_shares: (3,) shares of D_test's distinct states below, in and above the band
            (:func:`class_shares`); None in results without them.
    """

    curves: Mapping[str, CurveSummary]
    references: References
    class_shares: NDArray[np.float64] | None = None

    SCHEMA = 1
    """The version of :meth:`to_json`'s layout that :meth:`from_json` reads."""

    def to_json(self) -> dict[str, object]:
        """``results.json``'s keys ``learning_curves``, ``references``, ``test_class_shares``."""
        out: dict[str, object] = {
            "references": self.references.to_json(),
            "learning_curves": {m: c.to_json() for m, c in self.curves.items()},
        }
        if self.class_shares is not None:
            out["test_class_shares"] = self.class_shares.tolist()
        return out

    @classmethod
    def from_json(cls, d: object) -> LearningCurvesResult:
        """The study from :meth:`to_json`'s keys, e.g. ``results.json`` itself.

        Raises:
            ValueError: a key is missing or a field is not of its type (the error names it).
        """
        d = rj.record(d, "learning curves")
        rj.check_schema(d, cls.SCHEMA, "learning curves")
        curves = rj.mapping(d, "learning_curves", "results")
        shares = None
        if d.get("test_class_shares") is not None:
            shares = rj.array(d, "test_class_shares", "results", 1)
            if shares.shape != (len(BAND_CLASSES),):
                raise ValueError(f"results: 'test_class_shares' must hold {len(BAND_CLASSES)}")
        return cls(
            curves={
                m: CurveSummary.from_json(c, f"learning curve {m!r}") for m, c in curves.items()
            },
            references=References.from_json(rj.mapping(d, "references", "results")),
            class_shares=shares,
        )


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


def curve_table(
    curves: Mapping[str, CurveSummary], references: References, rules: ClaimRules
) -> pd.DataFrame:
    """Chapter 6's table of Fig. 7 over seeds: one column per run, its statistics in rows.

    Final paper and true precision (the mean of the last :data:`FINAL_EVALUATIONS`
    evaluations, :func:`sfdqn.experiments.reading.final_interval`) and the best precision
    (chosen on D_val, read on D_test) with their 95 % bootstrap intervals over seeds; the peak
    step of the mean curve and of each seed, and the stability after ``rules.stable_after``
    (:func:`sfdqn.claims.peak_step`, :func:`sfdqn.claims.stability`: the rules' readings of
    Sec. V-B's "peak after 5,000 time steps" and "more stable"); the final true precision as a
    share of the true oracle; seconds per run.

    Args:
        curves: Run name (the column) -> its curves over seeds; each name seeds its bootstraps.
        references: The floors and ceilings (the true oracle divides the true precision).
        rules: The claim rules (peak tolerance, stability's start).
    """
    import pandas as pd

    from sfdqn.claims import peak_step, stability

    def with_interval(iv: Interval) -> str:
        return format_interval(iv, "number", 3)

    rows = []
    for name, c in curves.items():
        steps, prec, true = c.eval_steps, c.precision, c.true_precision
        best = bootstrap_interval(c.best_precision, rng(0, f"chapter6/best/{name}"))
        last = true[:, -FINAL_EVALUATIONS:].mean() / references.oracle
        rows.append(
            {
                "model": name,
                f"final precision (last {FINAL_EVALUATIONS} evaluations)": with_interval(
                    final_interval(prec, name)
                ),
                "best precision (chosen on D_val)": with_interval(best),
                "peak step (mean curve)": peak_step(steps, prec.mean(axis=0), rules.peak_tolerance),
                "peak step per seed": [peak_step(steps, p, rules.peak_tolerance) for p in prec],
                f"stability (std after {rules.stable_after:,.0f})": round(
                    stability(steps, prec, rules.stable_after), 4
                ),
                "final true precision": with_interval(final_interval(true, f"{name}/true")),
                "true precision / true oracle": f"{last:.0%}",
                "seconds per run": f"{np.mean(c.seconds):.0f}",
            }
        )
    return pd.DataFrame(rows).set_index("model").T


# ------------------------------------------------------------------------------- readings
def _pct(x: float) -> str:
    return format_value(x, "percent", 0)


def _iv(iv: Interval) -> str:
    return format_interval(iv, "percent", 0)


def training_run_findings(result: LearningCurvesResult, model: str = "shallow") -> str:
    """Chapter 5: the first seed's run of ``model`` against the floors and ceilings."""
    if model not in result.curves:
        raise ValueError(f"no learning curve of {model!r}; the results hold {list(result.curves)}")
    c, refs = result.curves[model], result.references
    final = float(curve_final(c.precision[0]))
    steps = c.eval_steps
    return "\n".join(
        [
            f"- The {model_label(model)} model's first seed ends at a paper precision of "
            f"{_pct(final)} (the mean of its last {FINAL_EVALUATIONS} evaluations); its best "
            f"evaluation on D_val, at step {int(c.best_step[0]):,}, scores "
            f"{_pct(c.best_precision[0])} on D_test.",
            f"- A random policy scores {_pct(refs.random)}, the behaviour policy "
            f"{_pct(refs.behaviour)}, the best constant action {_pct(refs.constant)}; the "
            f"run ends {'above' if final > refs.constant else 'at or below'} the best "
            "constant action.",
            f"- The curve has {len(steps)} evaluations, one every {int(steps[0])} timeSteps (E of "
            "Algorithm 2). Chapter 6 repeats the run over seeds and puts intervals on it.",
        ]
    )


def _trend_words(prec: NDArray[np.float64], model: str) -> str | None:
    """The curve's trend over its last 2 x FINAL_EVALUATIONS evaluations, or None (too short)."""
    if prec.shape[1] < 2 * FINAL_EVALUATIONS or prec.shape[0] < 2:
        return None
    last = curve_final(prec)
    before = np.nanmean(prec[:, -2 * FINAL_EVALUATIONS : -FINAL_EVALUATIONS], axis=1)
    trend = paired_bootstrap_interval(last, before, rng(0, f"findings/trend/{model}"))
    rising = trend.low > 0
    word = (
        "still rising"
        if rising
        else "falling"
        if trend.high < 0
        else "flat within the seeds' spread"
    )
    return (
        f"  Over its last {2 * FINAL_EVALUATIONS} evaluations the curve is {word} "
        f"(last {FINAL_EVALUATIONS} minus the {FINAL_EVALUATIONS} before: "
        f"{format_interval(trend, 'points', 0)})"
        + ("; the protocol's M ends before learning does." if rising else ".")
    )


def learning_curve_findings(result: LearningCurvesResult) -> str:
    """Chapter 6: final and peak precision with intervals, what they are made of, the trend."""
    refs, shares = result.references, result.class_shares
    lines = []
    for model in ordered_models(result.curves):
        c = result.curves[model]
        name = model_label(model)
        final = final_interval(c.precision, f"final/{model}")
        corrected = chance_corrected(final.estimate, refs.random, refs.oracle_paper)
        lines.append(
            f"- **{name}** ({c.precision.shape[0]} seeds): final paper precision {_iv(final)}, "
            f"{compare_words(final, refs.constant)} the best constant action's "
            f"{_pct(refs.constant)} and {compare_words(final, 0.8)} the paper's 80 %. Corrected "
            f"for chance (0 = random, 1 = every action proper) that is {corrected:.2f}."
        )
        best = bootstrap_interval(c.best_precision, rng(0, f"findings/best/{model}"))
        lines.append(
            f"  Weights chosen on D_val score {_iv(best)} on D_test, "
            + (
                "more than the run ends with: the curve passes through a peak it does not keep."
                if best.estimate > final.estimate
                else "no more than the run ends with."
            )
        )
        if shares is not None:
            per_class = np.nanmean(c.class_precision[:, -FINAL_EVALUATIONS:, :], axis=(0, 1))
            parts = ", ".join(
                f"{k} {_pct(p)} (weight {_pct(w)})"
                for k, p, w in zip(BAND_CLASSES, per_class, shares, strict=True)
            )
            lines.append(f"  By band class: {parts}.")
        trend = _trend_words(c.precision, model)
        if trend is not None:
            lines.append(trend)
    lines.append(
        "- Where this leaves the paper: see the claims table of the introduction, judged by the "
        "rules of `sfdqn.claims` fixed before these numbers were read."
    )
    return "\n".join(lines)
