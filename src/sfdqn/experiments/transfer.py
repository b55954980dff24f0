"""Does a policy trained in simulation choose proper actions on a real GelSight? The goal's rule.

The real-frame benchmark (:mod:`sfdqn.experiments.real_frames`) scores a policy on the 48 real
ball presses by the paper's rule (Sec. V-B, each press judged from its own ContactRate, Eq. 1)
and on simulated states of the same ContactRate. This module turns those scores into a verdict
on the companion's goal for a policy meant for hardware -- the paper states none: it never ran
its network on frames of another sensor (Sec. V-D only warns that a relocated membrane spoils
ContactRate).

The goal, written down before the study it judges (:data:`TRANSFER_RULE_HISTORY`):

* the class-balanced precision on the real presses (the mean of the per-class precisions below,
  in and above the band: the real set is mostly in-band, and a constant "unchanged" action
  already scores 0.83 plain precision on it) is at least :attr:`TransferRules.real_target`;
* it is no more than :attr:`TransferRules.max_gap` below the same policy's class-balanced
  precision on simulated states of the same ContactRate, so the real score is not a lucky match
  of a policy that is poor everywhere. The simulated states are the D_test states nearest to
  each press in ContactRate, with their own joints (the benchmark's ``simulated-real`` set).

Both are read over training seeds with the house's percentile bootstrap interval
(:func:`sfdqn.metrics.bootstrap_interval`; the gap paired by seed,
:func:`sfdqn.metrics.paired_bootstrap_interval`). :func:`transfer_verdict` says *met* when the
intervals clear both bounds, *met on average* when only the means do, *not met* otherwise, and
*too few seeds* below :attr:`TransferRules.min_seeds`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from sfdqn.claims.history import RuleChange
from sfdqn.config import check_choice, check_ints, check_reals
from sfdqn.intervals import Interval, format_interval, format_value
from sfdqn.metrics import (
    CONFIDENCE,
    N_RESAMPLES,
    bootstrap_interval,
    paired_bootstrap_interval,
)
from sfdqn.seeding import rng as child_rng

if TYPE_CHECKING:
    from sfdqn.experiments.input_study.result import InputRun

__all__ = [
    "SIMULATED_SET",
    "TRANSFER_GOAL",
    "TRANSFER_RULE_HISTORY",
    "TRANSFER_VERDICTS",
    "TransferRules",
    "TransferVerdict",
    "transfer_rule",
    "transfer_verdict",
]

TRANSFER_VERDICTS: tuple[str, ...] = ("met", "met on average", "not met", "too few seeds")
"""The verdicts of :func:`transfer_verdict`, strongest first."""

TRANSFER_GOAL: str = "policy on real frames (goal, not a claim of the paper)"
"""The name of the goal in rule-history rows (``RuleChange.claim``)."""

SIMULATED_SET: str = "simulated-real"
"""The benchmark set the gap is measured against: D_test states matched to the real presses."""


@dataclass(frozen=True)
class TransferRules:
    """How the real-frame goal is judged. All values are assumptions: the paper sets no such goal.

    Attributes:
        real_target: The class-balanced precision on the real presses a policy for hardware
            must reach. Assumption: 0.8, the paper's "80 %" of proper actions (abstract,
            Sec. V-B) carried over to the real sensor.
        max_gap: At most this much below the same policy on simulated states of the same
            ContactRate. Assumption: 0.05, the claims' ``precision_tolerance``.
        min_seeds: Fewer training seeds give no verdict. Assumption: 5; three seeds give only
            10 distinct bootstrap resamples, and the real set's 3 presses below and 5 above the
            band make a single seed's class-balanced precision move in steps of 0.07 to 0.11.
        weights: Which weights are judged: ``final`` (the last of Algorithm 2) or ``best``
            (chosen on D_val). Assumption: ``final``, what a user deploys without a validation
            set of real frames.
        confidence: Coverage of the intervals. Assumption: 0.95, as for the claims.
        n_resamples: Bootstrap resamples per interval. Assumption: 10,000, as for the claims.
    """

    real_target: float = 0.8
    max_gap: float = 0.05
    min_seeds: int = 5
    weights: str = "final"
    confidence: float = CONFIDENCE
    n_resamples: int = N_RESAMPLES

    def __post_init__(self) -> None:
        check_reals(self, "real_target", "max_gap", low=0.0, high=1.0)
        check_ints(self, "min_seeds", "n_resamples", low=2)
        check_choice(self, "weights", ("final", "best"))
        check_reals(self, "confidence", low=0.0, high=1.0, low_open=True, high_open=True)


def transfer_rule(rules: TransferRules = TransferRules()) -> str:
    """The rule of :func:`transfer_verdict` in words, with the values of ``rules``."""
    return (
        f"over at least {rules.min_seeds} training seeds, {rules.weights} weights: met when the "
        f"{rules.confidence:.0%} interval of the mean class-balanced precision on the real "
        f"presses lies at or above {rules.real_target:g} and the interval of its paired gap "
        "below the simulated D_test states matched to the 48 presses by ContactRate (their own "
        f"joints: the benchmark's {SIMULATED_SET} set) lies at or below {rules.max_gap:g}; met "
        "on average when only the means do; not met otherwise"
    )


_FIRST_RULE = (
    "over at least 5 training seeds, final weights: met when the 95% interval of the mean "
    "class-balanced precision on the real presses lies at or above 0.8 and the interval of its "
    "paired gap below the simulated states of the same ContactRate lies at or below 0.05; met "
    "on average when only the means do; not met otherwise"
)
"""The rule as first written in 13d5a82 (its code read the set matched to the semi-real frames)."""

TRANSFER_RULE_HISTORY: tuple[RuleChange, ...] = (
    RuleChange(
        "2026-12-15",
        "13d5a82",
        TRANSFER_GOAL,
        "(none: first written)",
        _FIRST_RULE,
        "First written before the study of the default input over ten seeds; the earlier "
        "three-seed study is read against it but too few to judge.",
    ),
    RuleChange(
        "2026-12-15",
        "5d3033b",
        TRANSFER_GOAL,
        _FIRST_RULE,
        "over at least 5 training seeds, final weights: met when the 95% interval of the mean "
        "class-balanced precision on the real presses lies at or above 0.8 and the interval of "
        "its paired gap below the simulated D_test states matched to the 48 presses by "
        "ContactRate (their own joints: the benchmark's simulated-real set) lies at or below "
        "0.05; met on average when only the means do; not met otherwise",
        "The words named the states of the presses' ContactRate, but the code read the "
        "benchmark's simulated set, matched to the 384 semi-real frames. It now reads the set "
        "the words name. Found on reading the first ten-seed result (the centred mask), whose "
        "verdict, not met by its real-frame mean of 0.67, is the same under either set.",
    ),
)
"""Every change of the goal's rule, oldest first, each text as it read then (typed, never
generated from the code); the newest is the rule now (a test compares them)."""


def _scores(
    runs: Sequence[InputRun], weights: str, shift: str | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Per seed: the real presses' and the same-ContactRate simulated states' scores.

    With ``shift`` (a key of the runs' ``thresholds``, "-1" or "+1"), both read with the
    threshold filter so moved.
    """
    from sfdqn.experiments.input_study.result import InputRun

    real, sim = [], []
    for i, run in enumerate(runs):
        if not isinstance(run, InputRun):
            raise TypeError(
                f"run {i} must be an InputRun (an input study's runs[kind] entry), got "
                f"{type(run).__name__}"
            )
        if weights not in run.real:
            raise ValueError(
                f"run {i} (seed {run.seed}) holds no real-frame scores of its {weights} weights"
            )
        scores = run.real[weights]
        if shift is None:
            real.append(float(scores.balanced_precision))
            sim.append(float(scores.on(SIMULATED_SET)))
            continue
        moved = scores.thresholds.get(shift, {})
        if "simulated_real" not in moved:
            raise ValueError(
                f"run {i} (seed {run.seed}) holds no scores of both halves of the goal at "
                f"threshold shift {shift!r}"
            )
        real.append(float(moved["balanced_precision"]))
        sim.append(float(moved["simulated_real"]))
    r, s = np.asarray(real), np.asarray(sim)
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(s))):
        raise ValueError("the real-frame scores must be finite")
    return r, s


@dataclass(frozen=True)
class TransferVerdict:
    """The goal's verdict on one input's runs (:func:`transfer_verdict`).

    Attributes:
        verdict: One of :data:`TRANSFER_VERDICTS`.
        real: Mean class-balanced precision on the real presses, with its interval over seeds.
        simulated: The same on the D_test states matched to them by ContactRate.
        gap: Simulated minus real, paired by seed.
        per_seed: The real scores, one per training seed.
        rule: The rule in words (:func:`transfer_rule`).
        reading: The verdict in one sentence.
    """

    verdict: str
    real: Interval
    simulated: Interval
    gap: Interval
    per_seed: tuple[float, ...]
    rule: str
    reading: str

    def to_json(self) -> dict[str, object]:
        """The verdict as plain JSON (intervals as :meth:`Interval.to_json`)."""
        return {
            "verdict": self.verdict,
            "real": self.real.to_json(),
            "simulated": self.simulated.to_json(),
            "gap": self.gap.to_json(),
            "per_seed": list(self.per_seed),
            "rule": self.rule,
            "reading": self.reading,
        }


def transfer_verdict(
    runs: Sequence[InputRun],
    rules: TransferRules = TransferRules(),
    *,
    seed: int = 0,
    shift: str | None = None,
) -> TransferVerdict:
    """The goal's verdict from an input study's runs of one input (``runs[kind]``).

    Args:
        runs: One :class:`~sfdqn.experiments.input_study.result.InputRun` per training seed
            (an input study's ``runs[kind]``): its weights' class-balanced precision on the
            real presses and on the benchmark's ``simulated-real`` set.
        rules: The goal's values.
        seed: Seeds the bootstrap's generator (the same seed gives the same interval).
        shift: A threshold shift the runs were scored at ("-1", "+1"; their ``thresholds``):
            the same rule on both halves of the goal read with the threshold filter so moved.
            None: at the threshold chapter 1 chose.

    Returns:
        The typed verdict (:class:`TransferVerdict`): ``verdict`` (one of
        :data:`TRANSFER_VERDICTS`), ``real`` and ``simulated`` (mean class-balanced precision
        with interval), ``gap`` (simulated minus real, paired by seed), ``per_seed`` (the real
        scores), ``rule`` (:func:`transfer_rule`) and ``reading``, the verdict in one sentence.
    """
    if not isinstance(rules, TransferRules):
        raise TypeError(f"rules must be TransferRules, got {type(rules).__name__}")
    if isinstance(runs, (str, bytes, dict)) or not isinstance(runs, Sequence):
        raise TypeError("runs must be a sequence of per-seed runs (InputRun)")
    if not runs:
        raise ValueError("runs is empty: no seed to judge")
    real, sim = _scores(runs, rules.weights, shift)
    kw = {"n_resamples": rules.n_resamples, "confidence": rules.confidence}
    real_iv = bootstrap_interval(real, child_rng(seed, "transfer/real"), **kw)
    sim_iv = bootstrap_interval(sim, child_rng(seed, "transfer/simulated"), **kw)
    gap_iv = paired_bootstrap_interval(sim, real, child_rng(seed, "transfer/gap"), **kw)
    n = len(real)
    mean_ok = real_iv.estimate >= rules.real_target and gap_iv.estimate <= rules.max_gap
    if n < rules.min_seeds:
        verdict = "too few seeds"
    elif real_iv.low >= rules.real_target and gap_iv.high <= rules.max_gap:
        verdict = "met"
    elif mean_ok:
        verdict = "met on average"
    else:
        verdict = "not met"
    pct = f"{rules.confidence:.0%}"
    reading = (
        f"{verdict}: class-balanced precision {format_interval(real_iv, 'number', 2)} on the "
        f"real presses (goal at least {rules.real_target:g}), "
        f"{format_value(sim_iv.estimate, 'number', 2)} on simulated states of the same "
        f"ContactRate, a gap of {format_interval(gap_iv, 'signed', 2)} (goal at most "
        f"{rules.max_gap:g}); {n} seed{'s' if n != 1 else ''}, {rules.weights} weights, "
        + ("" if shift is None else f"threshold filter moved by {int(shift):+d}, ")
        + f"{pct} intervals"
    )
    return TransferVerdict(
        verdict=verdict,
        real=real_iv,
        simulated=sim_iv,
        gap=gap_iv,
        per_seed=tuple(float(x) for x in real),
        rule=transfer_rule(rules),
        reading=reading,
    )
