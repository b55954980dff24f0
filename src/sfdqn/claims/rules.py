"""Each claim of the paper as one object: its words, the metric read for it, its rule and verdict.

A :class:`Claim` holds the paper's words and where it says them, the *metric* the companion
reads for it, the *rule* in words and the *judge* that applies the same rule to the measured
value. The values in the rules are the fields of :class:`ClaimRules`. Rules and metrics are
first written before their runs; every later change of a rule is a record in
:data:`sfdqn.claims.history.RULE_HISTORY`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any, Generic, TypeVar

from sfdqn.config import check_ints, check_range_pair, check_reals
from sfdqn.intervals import CONFIDENCE, N_RESAMPLES, Interval
from sfdqn.metrics import FINAL_EVALUATIONS

__all__ = ["BY_KEY", "CLAIMS", "VERDICTS", "Claim", "ClaimRules", "rules_table"]

VERDICTS: tuple[str, str, str] = ("reproduced", "differs", "not testable in simulation")
"""The three verdicts of :func:`sfdqn.claims.table.claims_table`."""


@dataclass(frozen=True)
class ClaimRules:
    """How each claim is judged. All values are assumptions: the paper states its claims in words.

    Verdicts are judged on intervals, not on point estimates. Every headline number is a
    statistic over seeds with its percentile bootstrap interval
    (:func:`sfdqn.intervals.bootstrap_interval`):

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


M = TypeVar("M")
"""What a claim's judge reads: an interval, a pair of them, a ratio, a count."""


@dataclass(frozen=True)
class Claim(Generic[M]):
    """One claim of the paper, the metric the companion reads for it and the rule it is judged by.

    Attributes:
        key: Short identifier of the claim (used by :data:`sfdqn.claims.history.RULE_HISTORY`).
        claim: Label of the claim's rows; ``{model}`` and ``{controller}`` are filled in per row.
            Rows of an alternative reading of a claim start with "reading:".
        title: The claim in words with the models or controllers it is read for named, for the
            tables of rules and of their history (no placeholder).
        paper: The paper's words for the claimed value.
        where: Where the paper says it.
        metric: What the rows read, a template over the fields of :class:`ClaimRules`.
        rule: How the verdict follows from the metric, a template over the same fields.
        judge: The rule itself: the measured value and the rules -> holds (True), does not
            (False), cannot be judged (None).
    """

    key: str
    claim: str
    title: str
    paper: str
    where: str
    metric: str
    rule: str
    judge: Callable[[M, ClaimRules], bool | None]

    def metric_for(self, rules: ClaimRules = ClaimRules()) -> str:
        """The metric in words, with the values of ``rules``."""
        return self.metric.format(**asdict(rules))

    def rule_for(self, rules: ClaimRules = ClaimRules()) -> str:
        """The rule in words, with the values of ``rules``."""
        return self.rule.format(**asdict(rules))

    def verdict(self, measured: M, rules: ClaimRules = ClaimRules()) -> str:
        """One of :data:`VERDICTS`: the rule applied to ``measured`` with ``rules``' values."""
        ok = self.judge(measured, rules)
        return VERDICTS[2] if ok is None else VERDICTS[0] if ok else VERDICTS[1]


# ------------------------------------------------------------------ reading an interval
def overlaps(iv: Interval, lo: float, hi: float) -> bool:
    """The interval meets [lo, hi]; with no interval, the estimate lies in it."""
    if iv.has_interval:
        return iv.low <= hi and iv.high >= lo
    return lo <= iv.estimate <= hi


def reaches_above(iv: Interval, threshold: float) -> bool:
    """The interval's upper end (the estimate without one) is above ``threshold``."""
    return (iv.high if iv.has_interval else iv.estimate) > threshold


def above(iv: Interval, threshold: float) -> bool:
    """The whole interval (the estimate without one) is above ``threshold``."""
    return (iv.low if iv.has_interval else iv.estimate) > threshold


# ------------------------------------------------------------------ the judges
def _near_target(final: Interval, r: ClaimRules) -> bool:
    lo, hi = r.precision_target - r.precision_tolerance, r.precision_target + r.precision_tolerance
    return overlaps(final, lo, hi)


def _peak_in_window(peak: Interval, r: ClaimRules) -> bool:
    return overlaps(peak, *r.peak_window)


def _share_above(share: Interval, r: ClaimRules) -> bool:
    return reaches_above(share, r.max_share)


def _difference_above_zero(diff: Interval, r: ClaimRules) -> bool:
    return above(diff, 0.0)


def _even(ratio: float, r: ClaimRules) -> bool:
    return ratio <= r.even_ratio


def _none(count: int, r: ClaimRules) -> bool:
    return count == 0


def _beats_both(diffs: tuple[Interval, Interval], r: ClaimRules) -> bool:
    minus_random, minus_behaviour = diffs
    return above(minus_random, 0.0) and above(minus_behaviour, 0.0)


def _drops(slowest_fastest: tuple[float, float], r: ClaimRules) -> bool:
    slowest, fastest = slowest_fastest
    return slowest - fastest >= r.speed_drop


def _spoils(rate: float, r: ClaimRules) -> bool:
    return rate >= r.membrane_rate


def _untestable(measured: None, r: ClaimRules) -> None:
    return None


_VELOCITY_RULE = (
    "reproduced when the share at the fastest base speed is at least {speed_drop} below the "
    "share at the slowest; the results hold means over world seeds only, no interval"
)
"""The velocity bound's rule, the same for SFDQN and for the labelled untrained reading."""

_MAXIMUM_RULE = (
    "reproduced when the {confidence:.0%} bootstrap interval over seeds reaches above "
    "{max_share:.2f} (its upper end is above it); with one seed, when the value is above "
    "{max_share:.2f}"
)
"""The theoretical maximum's rule, the same on the paper's and on the true precision."""

CLAIMS: tuple[Claim[Any], ...] = (
    Claim(
        key="precision",
        claim="{model} model: share of proper actions",
        title="shallow and deep model: share of proper actions",
        paper="about 80 %",
        where="abstract, Sec. V-B",
        metric="paper precision on D_test (Sec. V-B), final: mean of the last "
        "{final_evaluations} evaluations of each seed; mean over seeds",
        rule="reproduced when the {confidence:.0%} bootstrap interval over seeds overlaps "
        "{precision_target:.2f} ± {precision_tolerance:.2f}; with one seed, when the value lies "
        "in that range",
        judge=_near_target,
    ),
    Claim(
        key="peak",
        claim="{model} model: peak after about 5,000 steps",
        title="shallow and deep model: peak after about 5,000 steps",
        paper="5,000 steps",
        where="Sec. V-B, Fig. 7",
        metric="step of the peak of the mean paper-precision curve over seeds: its first "
        "evaluation within {peak_tolerance} of its maximum",
        rule="reproduced when the {confidence:.0%} bootstrap interval over seeds (seeds "
        "resampled, mean curve recomputed) overlaps [{peak_window[0]:,.0f}, "
        "{peak_window[1]:,.0f}] steps; with one seed, when the step lies in that range",
        judge=_peak_in_window,
    ),
    Claim(
        key="theoretical_maximum",
        claim="{model} model: share of the theoretical maximum",
        title="shallow and deep model: share of the theoretical maximum",
        paper="more than 80 %",
        where="Sec. VI",
        metric="final paper precision (mean of the last {final_evaluations} evaluations of each "
        "seed) / the paper metric's ceiling (the share of D_test states that have a proper action, "
        "100 % where every state has its class of proper actions); mean over seeds",
        rule=_MAXIMUM_RULE,
        judge=_share_above,
    ),
    Claim(
        key="theoretical_maximum_true",
        claim="reading: {model} model: share of the theoretical maximum, true precision",
        title="reading: shallow and deep model: share of the theoretical maximum, true precision",
        paper="more than 80 %",
        where="Sec. VI",
        metric="final true precision (mean of the last {final_evaluations} evaluations of each "
        "seed) / the true metric's ceiling (the share of D_test states where some action is truly "
        "good); mean over seeds",
        rule=_MAXIMUM_RULE,
        judge=_share_above,
    ),
    Claim(
        key="stability",
        claim="the deep model is more stable",
        title="the deep model is more stable",
        paper="deep more stable",
        where="Sec. V-B",
        metric="per seed, the standard deviation of the paper precision over the evaluations "
        "after step {stable_after:,.0f} (the second half of a shorter run); shallow minus deep, "
        "mean over seeds",
        rule="reproduced when the {confidence:.0%} bootstrap interval of the difference (each "
        "model's seeds resampled on their own) lies above 0; with one seed of a model, when the "
        "difference is above 0",
        judge=_difference_above_zero,
    ),
    Claim(
        key="even_actions",
        claim="the behaviour policy gives an even action distribution",
        title="the behaviour policy gives an even action distribution",
        paper="even",
        where="Sec. V-A, Fig. 6",
        metric="action counts of the dataset: most / least frequent action",
        rule="reproduced when the most frequent action is taken at most {even_ratio} times as "
        "often as the least frequent; one dataset, no interval",
        judge=_even,
    ),
    Claim(
        key="no_high_contact",
        claim="no dataset state above ContactRate 300",
        title="no dataset state above ContactRate 300",
        paper="none",
        where="Sec. V-A",
        metric="dataset states with ContactRate above 300",
        rule="reproduced when there are none; one dataset, no interval",
        judge=_none,
    ),
    Claim(
        key="wood_surface",
        claim="{controller} follows a wood surface, leaving it occasionally",
        title="SFDQN (shallow) and SFDQN (deep) follow a wood surface, leaving it occasionally",
        paper="qualitative",
        where="Sec. V-C",
        metric="closed loop on the plank surface: share of steps in band per world seed (mean "
        "over the policy seeds), paired by world seed with random, the behaviour policy and the "
        "proportional controller",
        rule="reproduced when the {confidence:.0%} paired bootstrap intervals over world seeds "
        "of its share in band minus random's and minus the behaviour policy's both lie above 0; "
        "the difference to the proportional controller is reported, not judged; with one world "
        "seed, when both differences are above 0",
        judge=_beats_both,
    ),
    Claim(
        key="velocity_bound",
        claim="{controller}: position actions have a velocity upper bound",
        title="SFDQN (shallow) and SFDQN (deep): position actions have a velocity upper bound",
        paper="qualitative",
        where="Sec. V-C",
        metric="share of steps in band on the sine surface at the slowest and the fastest base "
        "speed, mean over world seeds; the SFDQN controllers",
        rule=_VELOCITY_RULE,
        judge=_drops,
    ),
    Claim(
        key="velocity_bound_untrained",
        claim="reading: {controller}: position actions have a velocity upper bound",
        title="reading: proportional and one-step oracle: position actions have a velocity "
        "upper bound",
        paper="qualitative",
        where="Sec. V-C",
        metric="share of steps in band on the sine surface at the slowest and the fastest base "
        "speed, mean over world seeds; the proportional controller and the one-step oracle (the "
        "same action step, no training)",
        rule=_VELOCITY_RULE,
        judge=_drops,
    ),
    Claim(
        key="membrane",
        claim="a relocated membrane spoils ContactRate (retrain)",
        title="a relocated membrane spoils ContactRate (retrain)",
        paper="qualitative",
        where="Sec. V-D",
        metric="ContactRate of real frames without contact after the largest sideways shift of "
        "the membrane (gain 1), against the stale background",
        rule="reproduced when it is at least {membrane_rate:.0f} (such a frame would count as "
        "contact); one measurement, no interval",
        judge=_spoils,
    ),
    Claim(
        key="real_robot",
        claim="runs on a KUKA youBot with a real GelSight",
        title="runs on a KUKA youBot with a real GelSight",
        paper="real robot",
        where="Sec. IV",
        metric="none: the companion simulates the robot and the sensor",
        rule="not testable in simulation",
        judge=_untestable,
    ),
)
"""Every claim of the paper the companion judges, with its metric and its rule (one place)."""

BY_KEY: dict[str, Claim[Any]] = {c.key: c for c in CLAIMS}
"""The claims of :data:`CLAIMS` by key."""


def rules_table(rules: ClaimRules = ClaimRules()) -> list[dict[str, str]]:
    """Each claim with its metric and its rule in words (for the book)."""
    return [
        {
            "key": c.key,
            "claim": c.title,
            "paper": f"{c.paper} ({c.where})",
            "metric": c.metric_for(rules),
            "rule": c.rule_for(rules),
        }
        for c in CLAIMS
    ]
