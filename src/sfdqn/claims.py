"""The paper's claims, stated as questions and answered from the results. Chapters 6-8, intro.

Each claim of the paper is one :class:`Claim` in :data:`CLAIMS`: the paper's words and where it
says them, the *metric* the companion reads for it, and the *rule* that turns that metric into a
verdict. The values in the rules are the fields of :class:`ClaimRules`; rules and metrics are
written before the numbers are read, and every change of a rule since it was first written is a
:class:`RuleChange` in :data:`RULE_HISTORY`, with its reason. :func:`claims_table` reads the
``results`` dict of :func:`sfdqn.reproduce.reproduce` and returns the "paper vs companion" table
of the introduction, every headline number with its bootstrap interval over seeds
(:mod:`sfdqn.metrics`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.config import check_ints, check_range_pair, check_reals
from sfdqn.metrics import (
    CONFIDENCE,
    FINAL_EVALUATIONS,
    N_RESAMPLES,
    Interval,
    bootstrap_interval,
    chance_corrected,
    curve_final,
    paired_bootstrap_interval,
    two_sample_bootstrap_interval,
    weighted_precision,
)
from sfdqn.seeding import rng as child_rng

__all__ = [
    "CLAIMS",
    "RULE_HISTORY",
    "VERDICTS",
    "Claim",
    "ClaimRules",
    "RuleChange",
    "claims_table",
    "holds_under",
    "peak_step",
    "rule_history_table",
    "rules_table",
    "seed_stability",
    "stability",
]

VERDICTS: tuple[str, str, str] = ("reproduced", "differs", "not testable in simulation")
"""The three verdicts of :func:`claims_table`."""


@dataclass(frozen=True)
class ClaimRules:
    """How each claim is judged. All values are assumptions: the paper states its claims in words.

    Verdicts are judged on intervals, not on point estimates. Every headline number is a
    statistic over seeds with its percentile bootstrap interval
    (:func:`sfdqn.metrics.bootstrap_interval`):

    * a claimed *value* ("about 80 %", "about 5,000 steps", "more than 80 %") is reproduced when
      the interval overlaps the range the paper's words allow (the data do not exclude the
      paper's value);
    * a claimed *comparison* ("more stable", "follows the surface" read as "beats random and the
      behaviour policy") is reproduced when the interval of the difference lies entirely on the
      claimed side of 0 (the data show the difference);
    * with one seed there is no interval and the verdict falls back on the point estimate; a
      number measured once (the dataset, the speed sweep's means) has no interval either. The
      row says so in both cases.

    Attributes:
        peak_tolerance: A curve has "reached its peak" at the first evaluation within this much
            precision of its maximum. Assumption: 0.02 (two test states in a hundred).
        peak_window: A peak "after about 5,000 steps" counts as reproduced between these steps.
            Assumption: (2,500, 7,500), i.e. 5,000 within a factor of 2.
        precision_tolerance: "About 80 %" counts as reproduced within this much. Assumption: 0.05.
        stable_after: Stability is measured on the evaluations after this step. Assumption:
            5,000, after the paper's peak.
        even_ratio: An action distribution is "even" when the most frequent action is taken at
            most this many times as often as the least frequent. Assumption: 1.25.
        speed_drop: The "velocity upper bound" counts as reproduced when the share in band at
            the fastest speed is at least this much below the share at the slowest. Assumption:
            0.2.
        precision_target: The paper's "80 %" of proper actions (abstract, Sec. V-B). Assumption:
            0.8, read as the paper's precision of Sec. V-B on D_test.
        max_share: The paper's "more than 80 % of the theoretical maximum" (Sec. VI).
            Assumption: 0.8, read as the final paper precision over the paper metric's ceiling.
        membrane_rate: A relocated membrane "spoils" ContactRate when frames without contact read
            at least this much. Assumption: 20, the lower end of the paper's band (Eq. 2): such a
            frame would count as contact.
        final_evaluations: The *final* precision of a run is the mean of its last this many
            evaluations (:func:`sfdqn.metrics.curve_final`). Assumption: 10, the end of training
            averaged over the greedy policy's flips between evaluations.
        confidence: Coverage of the bootstrap intervals. Assumption: 0.95, the usual level.
        n_resamples: Bootstrap resamples per interval. Assumption: 10,000, enough that the ends
            do not move with the generator's seed at the table's precision.
    """

    peak_tolerance: float = 0.02
    peak_window: tuple[float, float] = (2_500, 7_500)
    precision_tolerance: float = 0.05
    stable_after: float = 5_000
    even_ratio: float = 1.25
    speed_drop: float = 0.2
    precision_target: float = 0.8
    max_share: float = 0.8
    membrane_rate: float = 20.0
    final_evaluations: int = FINAL_EVALUATIONS
    confidence: float = CONFIDENCE
    n_resamples: int = N_RESAMPLES

    def __post_init__(self) -> None:
        shares = ("peak_tolerance", "precision_tolerance", "speed_drop")
        check_reals(self, *shares, "precision_target", "max_share", low=0.0, high=1.0)
        check_range_pair(self, "peak_window", low=0.0)
        check_reals(self, "stable_after", low=0.0)
        check_reals(self, "even_ratio", low=1.0)
        check_reals(self, "membrane_rate", low=0.0, high=1000.0)
        check_ints(self, "final_evaluations", "n_resamples", low=1)
        check_reals(self, "confidence", low=0.0, high=1.0, low_open=True, high_open=True)


@dataclass(frozen=True)
class Claim:
    """One claim of the paper, the metric the companion reads for it and the rule it is judged by.

    Attributes:
        key: Short identifier of the claim (used by :data:`RULE_HISTORY`).
        claim: Label of the claim's rows; ``{model}`` and ``{controller}`` are filled in per row.
            Rows of an alternative reading of a claim start with "reading:".
        paper: The paper's words for the claimed value.
        where: Where the paper says it.
        metric: What the rows read, a template over the fields of :class:`ClaimRules`.
        rule: How the verdict follows from the metric, a template over the same fields.
    """

    key: str
    claim: str
    paper: str
    where: str
    metric: str
    rule: str

    def metric_for(self, rules: ClaimRules = ClaimRules()) -> str:
        """The metric in words, with the values of ``rules``."""
        return self.metric.format(**asdict(rules))

    def rule_for(self, rules: ClaimRules = ClaimRules()) -> str:
        """The rule in words, with the values of ``rules``."""
        return self.rule.format(**asdict(rules))


_VELOCITY_RULE = (
    "reproduced when the share at the fastest base speed is at least {speed_drop} below the "
    "share at the slowest; the results hold means over world seeds only, no interval"
)
"""The velocity bound's rule, the same for SFDQN and for the labelled untrained reading."""

CLAIMS: tuple[Claim, ...] = (
    Claim(
        key="precision",
        claim="{model} model: share of proper actions",
        paper="about 80 %",
        where="abstract, Sec. V-B",
        metric="paper precision on D_test (Sec. V-B), final: mean of the last "
        "{final_evaluations} evaluations of each seed; mean over seeds",
        rule="reproduced when the {confidence:.0%} bootstrap interval over seeds overlaps "
        "{precision_target:.2f} ± {precision_tolerance:.2f}; with one seed, when the value lies "
        "in that range",
    ),
    Claim(
        key="peak",
        claim="{model} model: peak after about 5,000 steps",
        paper="5,000 steps",
        where="Sec. V-B, Fig. 7",
        metric="step of the peak of the mean paper-precision curve over seeds: its first "
        "evaluation within {peak_tolerance} of its maximum",
        rule="reproduced when the {confidence:.0%} bootstrap interval over seeds (seeds "
        "resampled, mean curve recomputed) overlaps [{peak_window[0]:,.0f}, "
        "{peak_window[1]:,.0f}] steps; with one seed, when the step lies in that range",
    ),
    Claim(
        key="theoretical_maximum",
        claim="{model} model: share of the theoretical maximum",
        paper="more than 80 %",
        where="Sec. VI",
        metric="final paper precision (mean of the last {final_evaluations} evaluations of each "
        "seed) / the paper metric's ceiling (references['oracle_paper'], 1.0 when absent); mean "
        "over seeds",
        rule="reproduced when the {confidence:.0%} bootstrap interval over seeds reaches above "
        "{max_share:.2f} (its upper end is above it); with one seed, when the value is above "
        "{max_share:.2f}",
    ),
    Claim(
        key="theoretical_maximum_true",
        claim="reading: {model} model: share of the theoretical maximum, true precision",
        paper="more than 80 %",
        where="Sec. VI",
        metric="final true precision (mean of the last {final_evaluations} evaluations of each "
        "seed) / the true metric's ceiling (references['oracle']); mean over seeds",
        rule="reproduced when the {confidence:.0%} bootstrap interval over seeds reaches above "
        "{max_share:.2f} (its upper end is above it); with one seed, when the value is above "
        "{max_share:.2f}",
    ),
    Claim(
        key="stability",
        claim="the deep model is more stable",
        paper="deep more stable",
        where="Sec. V-B",
        metric="per seed, the standard deviation of the paper precision over the evaluations "
        "after step {stable_after:,.0f} (the second half of a shorter run); shallow minus deep, "
        "mean over seeds",
        rule="reproduced when the {confidence:.0%} bootstrap interval of the difference (each "
        "model's seeds resampled on their own) lies above 0; with one seed of a model, when the "
        "difference is above 0",
    ),
    Claim(
        key="even_actions",
        claim="the behaviour policy gives an even action distribution",
        paper="even",
        where="Sec. V-A, Fig. 6",
        metric="action counts of the dataset: most / least frequent action",
        rule="reproduced when the most frequent action is taken at most {even_ratio} times as "
        "often as the least frequent; one dataset, no interval",
    ),
    Claim(
        key="no_high_contact",
        claim="no dataset state above ContactRate 300",
        paper="none",
        where="Sec. V-A",
        metric="dataset states with ContactRate above 300",
        rule="reproduced when there are none; one dataset, no interval",
    ),
    Claim(
        key="wood_surface",
        claim="{controller} follows a wood surface, leaving it occasionally",
        paper="qualitative",
        where="Sec. V-C",
        metric="closed loop on the plank surface: share of steps in band per world seed (mean "
        "over the policy seeds), paired by world seed with random, the behaviour policy and the "
        "proportional controller",
        rule="reproduced when the {confidence:.0%} paired bootstrap intervals over world seeds "
        "of its share in band minus random's and minus the behaviour policy's both lie above 0; "
        "the difference to the proportional controller is reported, not judged; with one world "
        "seed, when both differences are above 0",
    ),
    Claim(
        key="velocity_bound",
        claim="{controller}: position actions have a velocity upper bound",
        paper="qualitative",
        where="Sec. V-C",
        metric="share of steps in band on the sine surface at the slowest and the fastest base "
        "speed, mean over world seeds; the SFDQN controllers",
        rule=_VELOCITY_RULE,
    ),
    Claim(
        key="velocity_bound_untrained",
        claim="reading: {controller}: position actions have a velocity upper bound",
        paper="qualitative",
        where="Sec. V-C",
        metric="share of steps in band on the sine surface at the slowest and the fastest base "
        "speed, mean over world seeds; the proportional controller and the one-step oracle (the "
        "same action step, no training)",
        rule=_VELOCITY_RULE,
    ),
    Claim(
        key="membrane",
        claim="a relocated membrane spoils ContactRate (retrain)",
        paper="qualitative",
        where="Sec. V-D",
        metric="ContactRate of real frames without contact after the largest sideways shift of "
        "the membrane (gain 1), against the stale background",
        rule="reproduced when it is at least {membrane_rate:.0f} (such a frame would count as "
        "contact); one measurement, no interval",
    ),
    Claim(
        key="real_robot",
        claim="runs on a KUKA youBot with a real GelSight",
        paper="real robot",
        where="Sec. IV",
        metric="none: the companion simulates the robot and the sensor",
        rule="not testable in simulation",
    ),
)
"""Every claim of the paper the companion judges, with its metric and its rule (one place)."""

_BY_KEY: dict[str, Claim] = {c.key: c for c in CLAIMS}


@dataclass(frozen=True)
class RuleChange:
    """One change of a claim's rule (or its first writing), with the reason.

    Attributes:
        date: Date of the change, ISO 8601.
        commit: Short hash of the commit that made it.
        claim: Key of the claim in :data:`CLAIMS`.
        old_rule: The rule before (or "(none: first written)").
        new_rule: The rule after, in the words of :meth:`Claim.rule_for` with the rules of the day.
        why: The reason for the change.
    """

    date: str
    commit: str
    claim: str
    old_rule: str
    new_rule: str
    why: str


_FIRST = "(none: first written)"
_NOW = "fc86ec6"

RULE_HISTORY: tuple[RuleChange, ...] = (
    RuleChange(
        "2026-12-14",
        "891ba08",
        "precision",
        _FIRST,
        "reproduced when the final paper precision (the mean of the last 10 evaluations, the "
        "seeds pooled) is within 0.05 of 0.8; point estimate",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "peak",
        _FIRST,
        "reproduced when the step of the peak of the mean curve over seeds (its first "
        "evaluation within 0.02 of its maximum) lies in [2,500, 7,500]; point estimate",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "theoretical_maximum",
        _FIRST,
        "reproduced when the final paper precision divided by references['oracle'] (the share "
        "of test states with a truly good action) is above 0.8; point estimate",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "stability",
        _FIRST,
        "reproduced when the mean over seeds of the standard deviation of the paper precision "
        "after step 5,000 is lower for the deep model than for the shallow one; point estimates",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "even_actions",
        _FIRST,
        "reproduced when the most frequent action is taken at most 1.25 times as often as the "
        "least frequent; one dataset, no interval",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "no_high_contact",
        _FIRST,
        "reproduced when there are none; one dataset, no interval",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "wood_surface",
        _FIRST,
        "judged on the first SFDQN controller by name: reproduced when its mean share of steps "
        "in band on the plank is above random's; point estimates",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "velocity_bound",
        _FIRST,
        "judged on the first SFDQN controller by name: reproduced when its share in band at the "
        "fastest base speed is at least 0.2 below the share at the slowest",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "membrane",
        _FIRST,
        "reproduced when it is at least 20 (such a frame would count as contact); one "
        "measurement, no interval",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "891ba08",
        "real_robot",
        _FIRST,
        "not testable in simulation",
        "First written with the claims table.",
    ),
    RuleChange(
        "2026-12-14",
        "c65a545",
        "theoretical_maximum",
        "reproduced when the final paper precision divided by references['oracle'] (the share "
        "of test states with a truly good action) is above 0.8; point estimate",
        "reproduced when the final true precision divided by references['oracle'] is above "
        "0.8; point estimate",
        "The commit gives no reason beyond its title ('theoretical maximum judged on the true "
        "precision'). references['oracle'] is the true metric's ceiling, so the first rule "
        "divided one metric by the other's maximum; the change put both on the true metric by "
        "changing the numerator, and so judged a number the paper never reported.",
    ),
    RuleChange(
        "2026-12-14",
        "538c5cd",
        "wood_surface",
        "judged on the first SFDQN controller by name: reproduced when its mean share of steps "
        "in band on the plank is above random's; point estimates",
        "judged on every SFDQN controller: reproduced when its mean share of steps in band on "
        "the plank is above both random's and the behaviour policy's; point estimates",
        "No reason given (a commit about the book and its introduction's table); each SFDQN "
        "model got its own row, and the behaviour policy became a second reference.",
    ),
    RuleChange(
        "2026-12-14",
        "538c5cd",
        "velocity_bound",
        "judged on the first SFDQN controller by name: reproduced when its share in band at the "
        "fastest base speed is at least 0.2 below the share at the slowest",
        "judged on every SFDQN controller: reproduced when its share in band at the fastest "
        "base speed is at least 0.2 below the share at the slowest",
        "No reason given (a commit about the book and its introduction's table); each SFDQN "
        "model got its own row.",
    ),
    RuleChange(
        "2026-12-14",
        "9ddafd7",
        "velocity_bound",
        "judged on every SFDQN controller: reproduced when its share in band at the fastest "
        "base speed is at least 0.2 below the share at the slowest",
        "judged on every SFDQN controller, the proportional controller and the one-step "
        "oracle: reproduced when its share in band at the fastest base speed is at least 0.2 "
        "below the share at the slowest",
        "The code's comment: the claim is about position-step actions, so it is judged on every "
        "controller that uses them well as well as on SFDQN.",
    ),
    RuleChange(
        "2026-12-15",
        _NOW,
        "precision",
        "reproduced when the final paper precision (the mean of the last 10 evaluations, the "
        "seeds pooled) is within 0.05 of 0.8; point estimate",
        "reproduced when the 95% bootstrap interval over seeds overlaps 0.80 ± 0.05; with one "
        "seed, when the value lies in that range",
        "A mean of three seeds with a standard deviation beside it does not say how far the "
        "number could move; the verdict now reads the 95 % bootstrap interval over seeds, and "
        "'final' is taken per seed before the mean.",
    ),
    RuleChange(
        "2026-12-15",
        _NOW,
        "peak",
        "reproduced when the step of the peak of the mean curve over seeds (its first "
        "evaluation within 0.02 of its maximum) lies in [2,500, 7,500]; point estimate",
        "reproduced when the 95% bootstrap interval over seeds (seeds resampled, mean curve "
        "recomputed) overlaps [2,500, 7,500] steps; with one seed, when the step lies in that "
        "range",
        "Judged on the interval over seeds, as every headline number.",
    ),
    RuleChange(
        "2026-12-15",
        _NOW,
        "theoretical_maximum",
        "reproduced when the final true precision divided by references['oracle'] is above "
        "0.8; point estimate",
        "reproduced when the 95% bootstrap interval over seeds reaches above 0.80 (its upper "
        "end is above it); with one seed, when the value is above 0.80",
        "Back to the paper's metric. Sec. VI's 'theoretical maximum' is the ceiling of the "
        "performance the paper measured, its precision of Sec. V-B, whose ceiling is 1.0 (every "
        "state has a paper-good action): references['oracle_paper']. Commit c65a545 removed the "
        "mixed ratio by changing the numerator, which changed the claim being judged; the "
        "denominator is changed instead. The true-precision ratio stays, labelled as a reading "
        "(theoretical_maximum_true). Judged on the interval over seeds.",
    ),
    RuleChange(
        "2026-12-15",
        _NOW,
        "theoretical_maximum_true",
        "(part of theoretical_maximum since c65a545: the final true precision divided by "
        "references['oracle'] is above 0.8; point estimate)",
        "reproduced when the 95% bootstrap interval over seeds reaches above 0.80 (its upper "
        "end is above it); with one seed, when the value is above 0.80",
        "Kept as an alternative reading, in a row of its own, beside the paper's metric.",
    ),
    RuleChange(
        "2026-12-15",
        _NOW,
        "stability",
        "reproduced when the mean over seeds of the standard deviation of the paper precision "
        "after step 5,000 is lower for the deep model than for the shallow one; point estimates",
        "reproduced when the 95% bootstrap interval of the difference (each model's seeds "
        "resampled on their own) lies above 0; with one seed of a model, when the difference "
        "is above 0",
        "A comparison of two means of three seeds: the verdict now needs the interval of the "
        "difference to exclude 0.",
    ),
    RuleChange(
        "2026-12-15",
        _NOW,
        "wood_surface",
        "judged on every SFDQN controller: reproduced when its mean share of steps in band on "
        "the plank is above both random's and the behaviour policy's; point estimates",
        "reproduced when the 95% paired bootstrap intervals over world seeds of its share in "
        "band minus random's and minus the behaviour policy's both lie above 0; the difference "
        "to the proportional controller is reported, not judged; with one world seed, when both "
        "differences are above 0",
        "Every controller runs on the same world seeds, so the differences are paired and "
        "judged on their intervals. The proportional controller needs no training and shows "
        "what the world allows; the paper does not claim to beat it, so it is reported beside "
        "the verdict, not in it.",
    ),
    RuleChange(
        "2026-12-15",
        _NOW,
        "velocity_bound",
        "judged on every SFDQN controller, the proportional controller and the one-step "
        "oracle: reproduced when its share in band at the fastest base speed is at least 0.2 "
        "below the share at the slowest",
        "reproduced when the share at the fastest base speed is at least 0.2 below the share at "
        "the slowest; the results hold means over world seeds only, no interval",
        "Back to the SFDQN controllers. The paper's claim is about its own system, the trained "
        "network sending position actions (Sec. V-C); a proportional controller or an oracle "
        "with the same action step shows the cause but is not the claim, and since 9ddafd7 "
        "their rows could carry the verdict for a network that showed no bound. They stay as "
        "rows labelled as a reading (velocity_bound_untrained).",
    ),
    RuleChange(
        "2026-12-15",
        _NOW,
        "velocity_bound_untrained",
        "(part of velocity_bound since 9ddafd7)",
        "reproduced when the share at the fastest base speed is at least 0.2 below the share at "
        "the slowest; the results hold means over world seeds only, no interval",
        "The untrained controllers' rows, kept as a labelled reading of the claim.",
    ),
)
"""Every change of a claim's rule, oldest first; the newest entry of a claim is its rule now."""


def rules_table(rules: ClaimRules = ClaimRules()) -> list[dict[str, str]]:
    """Each claim with its metric and its rule in words (for the book)."""
    return [
        {
            "key": c.key,
            "claim": c.claim,
            "paper": f"{c.paper} ({c.where})",
            "metric": c.metric_for(rules),
            "rule": c.rule_for(rules),
        }
        for c in CLAIMS
    ]


def rule_history_table(history: tuple[RuleChange, ...] | None = None) -> list[dict[str, str]]:
    """A rule history as rows for the book, oldest first: :data:`RULE_HISTORY` when None.

    The goal for real frames keeps its own history
    (:data:`sfdqn.experiments.transfer.TRANSFER_RULE_HISTORY`); its rows name the goal where a
    claim's rows name the claim.
    """
    return [
        {
            "date": h.date,
            "commit": h.commit,
            "claim": _BY_KEY[h.claim].claim if h.claim in _BY_KEY else h.claim,
            "old rule": h.old_rule,
            "new rule": h.new_rule,
            "why": h.why,
        }
        for h in (RULE_HISTORY if history is None else history)
    ]


def peak_step(steps: ArrayLike, curve: ArrayLike, tolerance: float = 0.02) -> int:
    """First evaluation step at which ``curve`` is within ``tolerance`` of its maximum."""
    steps = np.asarray(steps)
    curve = np.asarray(curve, dtype=np.float64)
    if curve.size == 0 or steps.shape != curve.shape:
        raise ValueError("steps and curve must be non-empty and of the same shape")
    return int(steps[np.flatnonzero(curve >= np.nanmax(curve) - tolerance)[0]])


def _late(steps: np.ndarray, after: float) -> np.ndarray:
    late = steps > after
    if not late.any():
        late = steps >= steps[len(steps) // 2]  # short runs: the second half
    return late


def seed_stability(steps: ArrayLike, curves: ArrayLike, after: float) -> NDArray[np.float64]:
    """Per seed, the standard deviation of precision over the evaluations after ``after``.

    Lower is more stable (Sec. V-B: "the deeper model tend to produce more stable action
    prediction"). Runs shorter than ``after`` use their second half. NaN evaluations are
    skipped; a seed with none left is NaN.

    Args:
        steps: (K,) time steps of the evaluations.
        curves: (S, K) precision per seed, or (K,) for one seed.
        after: Only the evaluations after this step count.

    Returns:
        (S,).
    """
    late = _late(np.asarray(steps), after)
    x = np.atleast_2d(np.asarray(curves, dtype=np.float64))[:, late]
    finite = np.isfinite(x)
    count = finite.sum(axis=1)
    safe = np.maximum(count, 1)
    mean = np.where(finite, x, 0.0).sum(axis=1) / safe
    var = np.where(finite, (x - mean[:, None]) ** 2, 0.0).sum(axis=1) / safe
    return np.where(count > 0, np.sqrt(var), np.nan)


def stability(steps: ArrayLike, curves: ArrayLike, after: float) -> float:
    """Mean over seeds of the standard deviation of precision over the evaluations after ``after``.

    Lower is more stable. Curves have shape (seeds, K). See :func:`seed_stability`.
    """
    return float(np.nanmean(seed_stability(steps, curves, after)))


def _mean_curve(curves: np.ndarray) -> np.ndarray:
    """Mean over seeds (axis 0), skipping NaN; NaN without a warning where no seed has a value."""
    finite = np.isfinite(curves)
    count = finite.sum(axis=0)
    total = np.where(finite, curves, 0.0).sum(axis=0)
    return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _short(field: str, fields: list[str]) -> str:
    """A map field in a cell's name: its last part (``env.arm.delta`` -> ``delta``).

    Whole where the map varies that field only (see :func:`holds_under`).
    """
    return field if len(fields) == 1 else field.rsplit(".", 1)[-1]


_FEW_CELLS = 4
"""Up to this many cells, a claim's entry names each; beyond, and beyond half the map, it names
the cells where the claim does not hold."""


def _cells_in_words(found: list[str], judged: list[str]) -> str:
    """The cells where a claim holds, as the claims table's column writes them."""
    if not found:
        return "no cell"
    if len(found) > _FEW_CELLS and len(found) > len(judged) / 2:
        rest = [c for c in judged if c not in found]
        return f"{len(found)} of {len(judged)} cells" + (
            "; not at " + "; ".join(rest) if rest else ": all"
        )
    return "; ".join(found)


def _shown(value: Any) -> str:
    """A map cell's field value as the map's readings write it."""
    return f"{value:g}" if isinstance(value, int | float | np.number) else str(value)


def _overlaps(iv: Interval, lo: float, hi: float) -> bool:
    if iv.has_interval:
        return iv.low <= hi and iv.high >= lo
    return lo <= iv.estimate <= hi


def _reaches_above(iv: Interval, threshold: float) -> bool:
    return (iv.high if iv.has_interval else iv.estimate) > threshold


def _above(iv: Interval, threshold: float) -> bool:
    return (iv.low if iv.has_interval else iv.estimate) > threshold


def _pct(x: float) -> str:
    return f"{x:.1%}"


def _signed_pct(x: float) -> str:
    return f"{x:+.1%}"


def _steps(x: float) -> str:
    return f"{x:,.0f}"


def _num(x: float) -> str:
    return f"{x:.3f}"


def _signed_num(x: float) -> str:
    return f"{x:+.3f}"


def _with_interval(iv: Interval, fmt: Callable[[float], str]) -> str:
    """``"51.2% [48.0%, 54.3%]"``, or ``"51.2% (no interval)"`` without one."""
    if iv.has_interval:
        return f"{fmt(iv.estimate)} [{fmt(iv.low)}, {fmt(iv.high)}]"
    return f"{fmt(iv.estimate)} (no interval)"


def _seeds(n: int, total: int | None = None, what: str = "seeds") -> str:
    """``"3 seeds"``, ``"2 of 3 seeds finished"``, ``"1 seed: judged on the value"``."""
    if total is not None and total != n:
        out = f"{n} of {total} {what} finished"
    else:
        out = f"{n} {what.removesuffix('s') if n == 1 else what}"
    if n < 2:
        out += ": judged on the value"
    return out


def _per_world(
    loop: list[dict[str, Any]], controller: str, surface: str, key: str = "share_in_band"
) -> dict[int, float]:
    """World seed -> the controller's mean ``key`` on ``surface`` (mean over policy seeds)."""
    by: dict[int, list[float]] = {}
    for r in loop:
        if r["controller"] == controller and r["surface"] == surface:
            value = float(r[key])
            if np.isfinite(value):
                by.setdefault(int(r["seed"]), []).append(value)
    return {w: float(np.mean(v)) for w, v in sorted(by.items())}


MAP_CLAIMS: tuple[str, ...] = ("precision", "peak", "theoretical_maximum")
"""The claims a cell of the conditions map can judge: those read off the learning curves of the
model it trains."""

NOT_A_MAP_CLAIM = "–"
"""The "holds under" entry of a claim the conditions map does not judge."""


def holds_under(
    table: Any,
    rules: ClaimRules = ClaimRules(),
    *,
    runs_root: Any = None,
    model: str = "shallow",
    rng_seed: int = 0,
) -> dict[str, str]:
    """Where in the conditions map each of :data:`MAP_CLAIMS` holds, by the claim's own rule.

    Each cell (one point of ``sweeps/conditions-map.toml``, its seeds) is judged as
    :func:`claims_table` judges the learning curves: the final paper precision's interval over
    the cell's seeds against ``precision_target`` ± ``precision_tolerance``; the same values over
    the paper rule's ceiling (100 %: a policy that knows ContactRate attains it) against
    ``max_share``; and, when the runs' files are at hand (``runs_root``), the peak of the mean
    curve against ``peak_window``. The rules are those of :class:`ClaimRules`, fixed before the
    map ran.

    Args:
        table: The map's table (:func:`sfdqn.experiments.sweep.read_sweep`), or None when the
            map has not run.
        rules: The values of the rules.
        runs_root: The folder the table's ``run`` column is relative to (the sweep's store);
            None leaves the peak unjudged.
        model: The model the map trains (its rows of the claims table get the entries).
        rng_seed: Seed of the bootstraps (one named stream per cell and claim).

    Returns:
        ``{"model": model, claim key: "<cell>; <cell>" or "no cell" or why it is not judged}``.
    """
    from pathlib import Path

    out: dict[str, str] = {"model": model}
    if table is None or len(table) == 0:
        return out | {k: "the map has not run" for k in MAP_CLAIMS}
    columns = list(table.columns)
    fields = [c for c in columns[: columns.index("seed")] if c != "point"]
    found: dict[str, list[str]] = {k: [] for k in MAP_CLAIMS}
    lo, hi = rules.precision_target - rules.precision_tolerance, rules.peak_window[1]

    def boot(values: ArrayLike, name: str, **kw: Any) -> Interval:
        return bootstrap_interval(
            values,
            child_rng(rng_seed, f"claims/map/{name}"),
            n_resamples=rules.n_resamples,
            confidence=rules.confidence,
            **kw,
        )

    firsts = table.groupby("point", sort=True).first()
    # with several fields, a cell is named by the fields where it leaves the map's usual value
    usual = {}
    for f in fields if len(fields) > 1 else []:
        counts = firsts[f].value_counts()
        if len(counts) == 1 or counts.iloc[0] > counts.iloc[1]:  # a tie names the field always
            usual[f] = counts.index[0]
    judged: list[str] = []
    for point, group in table.groupby("point", sort=True):
        ok = group[group["error"].fillna("").astype(str) == ""]
        finals = ok["final_precision"].to_numpy(dtype=np.float64)
        keep = np.isfinite(finals)
        if not keep.any():
            continue
        row = group.iloc[0]
        named = [f for f in fields if f not in usual or row[f] != usual[f]]
        cell = ", ".join(f"{_short(f, fields)} = {_shown(row[f])}" for f in named)
        cell = cell or "the preset's cell"
        judged.append(cell)
        final = boot(finals[keep], f"{point}/precision")
        if _overlaps(final, lo, rules.precision_target + rules.precision_tolerance):
            found["precision"].append(cell)
        if _reaches_above(boot(finals[keep] / 1.0, f"{point}/maximum"), rules.max_share):
            found["theoretical_maximum"].append(cell)
        if runs_root is not None:
            curves, steps = [], None
            for run in ok["run"].astype(str)[keep]:
                with np.load(Path(runs_root) / f"{run}.npz", allow_pickle=False) as z:
                    curves.append(np.asarray(z["precision"], dtype=np.float64))
                    steps = np.asarray(z["eval_steps"])

            def peak_of(sample: np.ndarray, steps: Any = steps) -> float:
                return float(peak_step(steps, _mean_curve(sample), rules.peak_tolerance))

            peak = boot(np.stack(curves), f"{point}/peak", statistic=peak_of)
            if _overlaps(peak, rules.peak_window[0], hi):
                found["peak"].append(cell)
    for key in MAP_CLAIMS:
        out[key] = _cells_in_words(found[key], judged)
    if runs_root is None:
        out["peak"] = "not judged (the runs' curves are not at hand)"
    return out


def claims_table(
    results: dict[str, Any],
    rules: ClaimRules = ClaimRules(),
    rng_seed: int = 0,
    *,
    holds: dict[str, str] | None = None,
) -> list[dict[str, str]]:
    """The paper's claims beside the companion's measurements, with a verdict per claim.

    Each row reads the metric of its :class:`Claim` in :data:`CLAIMS` and applies its rule with
    the values of ``rules``. Headline numbers carry their percentile bootstrap interval over
    seeds at ``rules.confidence`` and the number of seeds. Rows whose data are absent from
    ``results`` (older stores, unfinished runs) are left out; optional keys (``oracle_paper``,
    ``test_class_shares``, ``class_precision``, ``policy_seed``) only add to a row.

    Args:
        results: The ``results`` dict of :func:`sfdqn.reproduce.reproduce`.
        rules: The values of the rules.
        rng_seed: Seed of the bootstrap; each interval draws from its own named child stream
            (:func:`sfdqn.seeding.rng`), so a row's interval does not depend on the other rows.

        holds: :func:`holds_under` of the conditions map: adds a ``holds under`` entry to each
            row (the cells where the claim holds, "no cell", or :data:`NOT_A_MAP_CLAIM`).

    Returns:
        One dict per row: ``claim``, ``paper``, ``metric``, ``companion``, ``verdict`` (one of
        ``reproduced``, ``differs``, ``not testable in simulation``), and ``holds under`` with
        ``holds``.
    """
    rows: list[dict[str, str]] = []

    def add(key: str, measured: str, ok: bool | None, **names: str) -> None:
        c = _BY_KEY[key]
        rows.append(
            {
                "claim": c.claim.format(**names),
                "paper": f"{c.paper} ({c.where})",
                "metric": c.metric_for(rules),
                "companion": measured,
                "verdict": VERDICTS[2] if ok is None else VERDICTS[0] if ok else VERDICTS[1],
            }
        )
        if holds is not None:
            mapped = key in MAP_CLAIMS and names.get("model") == holds.get("model")
            other = key in MAP_CLAIMS and not mapped
            rows[-1]["holds under"] = (
                holds.get(key, "no cell")
                if mapped
                else f"the map trains the {holds.get('model')} model only"
                if other
                else NOT_A_MAP_CLAIM
            )

    def stream(name: str) -> np.random.Generator:
        return child_rng(rng_seed, f"claims/{name}")

    def boot(values: ArrayLike, name: str, **kw: Any) -> Interval:
        return bootstrap_interval(
            values,
            stream(name),
            n_resamples=rules.n_resamples,
            confidence=rules.confidence,
            **kw,
        )

    def paired(a: ArrayLike, b: ArrayLike, name: str) -> Interval:
        return paired_bootstrap_interval(
            a, b, stream(name), n_resamples=rules.n_resamples, confidence=rules.confidence
        )

    last = rules.final_evaluations
    curves = results.get("learning_curves", {})
    refs = results.get("references", {})
    for model, c in curves.items():
        steps = np.asarray(c["eval_steps"])
        prec = np.atleast_2d(np.asarray(c["precision"], dtype=np.float64))
        finals = np.atleast_1d(curve_final(prec, last))
        done = np.isfinite(finals)
        if not done.any():
            continue
        n, total = int(done.sum()), len(finals)
        seeds = _seeds(n, total)
        final = boot(finals[done], f"{model}/precision")
        extra = ""
        if "constant" in refs:
            extra += f"; best constant action {_pct(refs['constant'])}"
        oracle_paper = float(refs.get("oracle_paper", 1.0))
        if "random" in refs and oracle_paper > float(refs["random"]):
            cc = chance_corrected(finals[done], float(refs["random"]), oracle_paper)
            extra += f"; chance-corrected {_with_interval(boot(cc, f'{model}/chance'), _pct)}"
        if "class_precision" in c and "test_class_shares" in results:
            per = np.asarray(c["class_precision"], dtype=np.float64)  # (S, K, 3)
            if per.ndim == 3 and per.shape[:2] == prec.shape:
                k = per.shape[2]
                by_seed = curve_final(per.transpose(0, 2, 1).reshape(-1, per.shape[1]), last)
                p_k = _mean_curve(np.asarray(by_seed).reshape(-1, k)[done])
                w_k = np.asarray(results["test_class_shares"], dtype=np.float64)
                total_k = weighted_precision(w_k, p_k)
                extra += (
                    "; below / in / above the band: "
                    + " / ".join(_pct(p) for p in p_k)
                    + " on "
                    + " / ".join(_pct(w) for w in w_k)
                    + f" of D_test (weighted sum {_pct(total_k)})"
                )
        add(
            "precision",
            f"{_with_interval(final, _pct)} (final, {seeds}){extra}",
            _overlaps(
                final,
                rules.precision_target - rules.precision_tolerance,
                rules.precision_target + rules.precision_tolerance,
            ),
            model=model,
        )

        def peak_of(sample: np.ndarray, steps: np.ndarray = steps) -> float:
            return float(peak_step(steps, _mean_curve(sample), rules.peak_tolerance))

        peak = boot(prec[done], f"{model}/peak", statistic=peak_of)
        lo, hi = rules.peak_window
        add(
            "peak",
            f"{_with_interval(peak, _steps)} steps (mean curve, {seeds})",
            _overlaps(peak, lo, hi),
            model=model,
        )
        if oracle_paper > 0:
            share = boot(finals[done] / oracle_paper, f"{model}/maximum")
            add(
                "theoretical_maximum",
                f"{_with_interval(share, _pct)} (final paper precision over its ceiling "
                f"{_pct(oracle_paper)}, {seeds})",
                _reaches_above(share, rules.max_share),
                model=model,
            )
        if "true_precision" in c and float(refs.get("oracle", 0.0)) > 0:
            true = np.atleast_2d(np.asarray(c["true_precision"], dtype=np.float64))
            true_finals = np.atleast_1d(curve_final(true, last))
            ok = np.isfinite(true_finals)
            if ok.any():
                share = boot(true_finals[ok] / refs["oracle"], f"{model}/maximum-true")
                add(
                    "theoretical_maximum_true",
                    f"{_with_interval(share, _pct)} (final true precision "
                    f"{_pct(float(np.mean(true_finals[ok])))} over the true ceiling "
                    f"{_pct(refs['oracle'])}, {_seeds(int(ok.sum()), len(ok))})",
                    _reaches_above(share, rules.max_share),
                    model=model,
                )
    if {"shallow", "deep"} <= set(curves):
        s = {}
        for m in ("shallow", "deep"):
            per_seed = seed_stability(
                curves[m]["eval_steps"], curves[m]["precision"], rules.stable_after
            )
            s[m] = per_seed[np.isfinite(per_seed)]
        if len(s["shallow"]) and len(s["deep"]):
            diff = two_sample_bootstrap_interval(
                s["shallow"],
                s["deep"],
                stream("stability"),
                n_resamples=rules.n_resamples,
                confidence=rules.confidence,
            )
            add(
                "stability",
                f"std of precision after step {rules.stable_after:,.0f}: shallow "
                f"{_num(float(s['shallow'].mean()))}, deep {_num(float(s['deep'].mean()))}; "
                f"shallow - deep {_with_interval(diff, _signed_num)} "
                f"({len(s['shallow'])} and {len(s['deep'])} seeds"
                + (": judged on the value)" if not diff.has_interval else ")"),
                _above(diff, 0.0),
            )
    ds = results.get("dataset")
    if ds is not None:
        counts = np.asarray(ds["action_counts"], dtype=np.float64)
        ratio = counts.max() / max(counts.min(), 1.0)
        add(
            "even_actions",
            f"most / least frequent action = {ratio:.2f} (one dataset)",
            ratio <= rules.even_ratio,
        )
        add(
            "no_high_contact",
            f"{ds['states_above_300']} of {ds['num_units']:,} (max {ds['max_contact_rate']:.0f})",
            ds["states_above_300"] == 0,
        )
    loop = results.get("closed_loop", [])
    surface = "plank"
    names = sorted({r["controller"] for r in loop if r["controller"].startswith("SFDQN")})
    rand = _per_world(loop, "random", surface)
    behave = _per_world(loop, "behaviour policy", surface)
    prop = _per_world(loop, "proportional", surface)
    for name in names:
        ours = _per_world(loop, name, surface)
        common_r = sorted(set(ours) & set(rand))
        common_b = sorted(set(ours) & set(behave))
        if not common_r or not common_b:
            continue
        share = boot(list(ours.values()), f"{name}/plank")
        d_r = paired([ours[w] for w in common_r], [rand[w] for w in common_r], f"{name}/random")
        d_b = paired(
            [ours[w] for w in common_b], [behave[w] for w in common_b], f"{name}/behaviour"
        )
        text = (
            f"{_with_interval(share, _pct)} of steps in band, "
            f"{np.mean(list(_per_world(loop, name, surface, 'contact_losses').values())):.1f} "
            f"contact losses per run; minus random {_with_interval(d_r, _signed_pct)}, minus "
            f"behaviour policy {_with_interval(d_b, _signed_pct)}"
        )
        common_p = sorted(set(ours) & set(prop))
        if common_p:
            d_p = paired(
                [ours[w] for w in common_p], [prop[w] for w in common_p], f"{name}/proportional"
            )
            text += f", minus proportional {_with_interval(d_p, _signed_pct)} (not judged)"
        policy_seeds = {
            r.get("policy_seed")
            for r in loop
            if r["controller"] == name and r["surface"] == surface and "policy_seed" in r
        }
        text += f" (paired over {_seeds(len(ours), what='world seeds')}"
        text += f"; {len(policy_seeds)} policy seeds)" if policy_seeds else ")"
        add("wood_surface", text, _above(d_r, 0.0) and _above(d_b, 0.0), controller=name)
    speed = results.get("speed_limit", {}).get("vs_base_speed", {})
    untrained = ("proportional", "one-step oracle")
    for key, selected in (
        ("velocity_bound", [k for k in speed if k.startswith("SFDQN")]),
        ("velocity_bound_untrained", [k for k in untrained if k in speed]),
    ):
        for name in selected:
            ys = speed[name]
            add(
                key,
                f"share in band {_pct(ys[0])} at the slowest base speed, {_pct(ys[-1])} at the "
                "fastest (means over world seeds, no interval)",
                ys[0] - ys[-1] >= rules.speed_drop,
                controller=name,
            )
    bg = results.get("background", {}).get("rows", [])
    moved = [r for r in bg if r["shift_px"] > 0 and r["gain"] == 1.0]
    if moved:
        worst = max(moved, key=lambda r: r["shift_px"])
        add(
            "membrane",
            f"no-contact ContactRate {worst['no_contact_rate']:.0f} after a {worst['shift_px']} px "
            "shift of the membrane (real frames, one measurement)",
            worst["no_contact_rate"] >= rules.membrane_rate,
        )
    add(
        "real_robot",
        "simulated youBot and sensor, calibrated on real GelSight frames",
        None,
    )
    return rows
