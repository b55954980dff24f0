"""The "paper vs companion" table of the introduction: each claim's metric read off the results.

Each reader below measures one claim of :data:`sfdqn.claims.rules.CLAIMS` on the typed results of
:func:`sfdqn.reproduce.reproduce` (:class:`~sfdqn.experiments.results.Results`) and returns
:class:`Reading` s: the measurement in words and
the value the claim's :attr:`~sfdqn.claims.rules.Claim.judge` reads. :func:`claims_table` composes
them into rows, in the order of the book's table: per model its learning-curve claims, then the
comparison of the models, the dataset, the closed loop, the speed sweep, the membrane, the robot.
Every interval and share is written by :func:`sfdqn.intervals.format_interval` and
:func:`sfdqn.intervals.format_value`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from sfdqn.claims.holds import MAP_CLAIMS, NOT_A_MAP_CLAIM
from sfdqn.claims.measures import Bootstrap, mean_curve, peak_step, seed_stability
from sfdqn.claims.rules import BY_KEY, ClaimRules
from sfdqn.intervals import RULE_METHOD, Interval, IntervalMethod, format_interval, format_value
from sfdqn.metrics import chance_corrected, curve_final, weighted_precision

if TYPE_CHECKING:
    from sfdqn.experiments.background import BackgroundRow
    from sfdqn.experiments.closed_loop import ClosedLoopRow
    from sfdqn.experiments.dataset_reading import DatasetSummary
    from sfdqn.experiments.learning_result import CurveSummary, References
    from sfdqn.experiments.results import Results

__all__ = ["Reading", "claims_table"]

_UNTRAINED = ("proportional", "one-step oracle")
"""The controllers of the velocity bound's labelled reading, in the order of its rows."""


@dataclass(frozen=True)
class Reading:
    """One row's measurement of a claim.

    Attributes:
        key: The claim's key in :data:`sfdqn.claims.rules.CLAIMS`.
        companion: The measurement in words, the row's ``companion`` entry.
        measured: What the claim's judge reads (an interval, a pair of them, a ratio, a count).
        model: The model of the row, for the claims whose label names one.
        controller: The controller of the row, for the claims whose label names one.
    """

    key: str
    companion: str
    measured: Any
    model: str | None = None
    controller: str | None = None


def _pct(x: float) -> str:
    return format_value(x, "percent")


def _seeds(n: int, total: int | None = None, what: str = "seeds") -> str:
    """``"3 seeds"``, ``"2 of 3 seeds finished"``, ``"1 seed: judged on the value"``."""
    if total is not None and total != n:
        out = f"{n} of {total} {what} finished"
    else:
        out = f"{n} {what.removesuffix('s') if n == 1 else what}"
    if n < 2:
        out += ": judged on the value"
    return out


# ------------------------------------------------------------------ the learning curves
def _precision(
    model: str,
    c: CurveSummary,
    done: np.ndarray,
    results: Results,
    seeds: str,
    boot: Bootstrap,
) -> Reading:
    """Final paper precision over the finished seeds (``done``), its references, its classes."""
    refs = results.references
    last = boot.rules.final_evaluations
    prec = np.atleast_2d(c.precision)
    finals = np.atleast_1d(curve_final(prec, last))[done]
    final = boot.interval(finals, f"{model}/precision")
    extra = f"; best constant action {_pct(refs.constant)}"
    if refs.oracle_paper > refs.random:
        cc = chance_corrected(finals, refs.random, refs.oracle_paper)
        extra += f"; chance-corrected {format_interval(boot.interval(cc, f'{model}/chance'))}"
    per = c.class_precision  # (S, K, 3)
    k = per.shape[2]
    by_seed = curve_final(per.transpose(0, 2, 1).reshape(-1, per.shape[1]), last)
    p_k = mean_curve(np.asarray(by_seed).reshape(-1, k)[done])
    if np.any(np.isfinite(p_k)):  # a run that stored no class precision: all NaN
        w_k = results.test_class_shares
        total_k = weighted_precision(w_k, p_k)
        extra += (
            "; below / in / above the band: "
            + " / ".join(_pct(p) for p in p_k)
            + " on "
            + " / ".join(_pct(w) for w in w_k)
            + f" of D_test (weighted sum {_pct(total_k)})"
        )
    text = f"{format_interval(final)} (final, {seeds}){extra}"
    return Reading("precision", text, final, model=model)


PEAK_UNLOCATED = 0.75
"""A peak whose interval over seeds spans more than this share of the run is "not located":
the claims table says so beside its verdict (the rule itself is unchanged)."""


def _peak(model: str, steps: np.ndarray, prec: np.ndarray, seeds: str, boot: Bootstrap) -> Reading:
    """Step of the peak of the mean curve, seeds resampled and the mean curve recomputed."""

    def peak_of(sample: np.ndarray) -> float:
        return float(peak_step(steps, mean_curve(sample), boot.rules.peak_tolerance))

    peak = boot.interval(prec, f"{model}/peak", statistic=peak_of)
    text = f"{format_interval(peak, 'count')} steps (mean curve, {seeds})"
    span = float(steps[-1] - steps[0]) if len(steps) > 1 else 0.0
    if peak.has_interval and span > 0 and peak.width > PEAK_UNLOCATED * span:
        text += (
            f"; the interval spans {peak.width / span:.0%} of the run: the peak is not located, "
            "so a verdict of reproduced says only that the paper's window is not ruled out"
        )
    return Reading("peak", text, peak, model=model)


def _maximum(
    model: str, finals: np.ndarray, ceiling: float, seeds: str, boot: Bootstrap
) -> Reading:
    """Final paper precision over the paper metric's ceiling."""
    share = boot.interval(finals / ceiling, f"{model}/maximum")
    text = (
        f"{format_interval(share)} (final paper precision over its ceiling {_pct(ceiling)}, "
        f"{seeds})"
    )
    return Reading("theoretical_maximum", text, share, model=model)


def _maximum_true(
    model: str, c: CurveSummary, ceiling: float, boot: Bootstrap, refs: References
) -> list[Reading]:
    """Final true precision over the true metric's ceiling (a labelled reading).

    Beside it the floors on the same metric (a random policy, the best constant action).
    """
    true = np.atleast_2d(c.true_precision)
    true_finals = np.atleast_1d(curve_final(true, boot.rules.final_evaluations))
    ok = np.isfinite(true_finals)
    if not ok.any():
        return []
    share = boot.interval(true_finals[ok] / ceiling, f"{model}/maximum-true")
    text = (
        f"{format_interval(share)} (final true precision {_pct(float(np.mean(true_finals[ok])))}"
        f" over the true ceiling {_pct(ceiling)}, {_seeds(int(ok.sum()), len(ok))})"
    )
    text += (
        f"; on the true metric a random policy {_pct(refs.random_true)}, the best constant "
        f"action {_pct(refs.constant_true)}"
    )
    return [Reading("theoretical_maximum_true", text, share, model=model)]


def _model_readings(
    model: str, c: CurveSummary, results: Results, boot: Bootstrap
) -> list[Reading]:
    """The learning-curve claims of one model, its finished seeds only."""
    refs = results.references
    prec = np.atleast_2d(c.precision)
    finals = np.atleast_1d(curve_final(prec, boot.rules.final_evaluations))
    done = np.isfinite(finals)
    if not done.any():
        return []
    seeds = _seeds(int(done.sum()), len(finals))
    out = [
        _precision(model, c, done, results, seeds, boot),
        _peak(model, c.eval_steps, prec[done], seeds, boot),
    ]
    if refs.oracle_paper > 0:
        out.append(_maximum(model, finals[done], refs.oracle_paper, seeds, boot))
    if refs.oracle > 0:
        out += _maximum_true(model, c, refs.oracle, boot, refs)
    return out


def _stability(curves: Mapping[str, CurveSummary], boot: Bootstrap) -> list[Reading]:
    """Shallow minus deep standard deviation of late precision, each model's seeds on their own."""
    if not {"shallow", "deep"} <= set(curves):
        return []
    after = boot.rules.stable_after
    s = {}
    for m in ("shallow", "deep"):
        per_seed = seed_stability(curves[m].eval_steps, curves[m].precision, after)
        s[m] = per_seed[np.isfinite(per_seed)]
    if not (len(s["shallow"]) and len(s["deep"])):
        return []
    diff = boot.two_sample(s["shallow"], s["deep"], "stability")
    text = (
        f"std of precision after step {format_value(after, 'count')}: shallow "
        f"{format_value(float(s['shallow'].mean()), 'number')}, deep "
        f"{format_value(float(s['deep'].mean()), 'number')}; shallow - deep "
        f"{format_interval(diff, 'signed')} ({len(s['shallow'])} and {len(s['deep'])} seeds"
        + (": judged on the value)" if not diff.has_interval else ")")
    )
    return [Reading("stability", text, diff)]


# ------------------------------------------------------------------ the dataset
def _dataset(ds: DatasetSummary) -> list[Reading]:
    """The behaviour policy's action counts and the dataset's highest ContactRates."""
    counts = ds.action_counts.astype(np.float64)
    ratio = counts.max() / max(counts.min(), 1.0)
    above = ds.states_above_300
    return [
        Reading(
            "even_actions",
            f"most / least frequent action = {format_value(ratio, 'number', 2)} (one dataset)",
            ratio,
        ),
        Reading(
            "no_high_contact",
            f"{above} of {format_value(ds.num_units, 'count')} "
            f"(max {format_value(ds.max_contact_rate, 'number', 0)})",
            above,
        ),
    ]


# ------------------------------------------------------------------ the closed loop
def _per_world(
    loop: Sequence[ClosedLoopRow], controller: str, surface: str, key: str = "share_in_band"
) -> dict[int, float]:
    """World seed -> the controller's mean metric ``key`` on ``surface`` (over policy seeds)."""
    by: dict[int, list[float]] = {}
    for r in loop:
        if r.controller == controller and r.surface == surface:
            value = float(getattr(r.metrics, key))
            if np.isfinite(value):
                by.setdefault(r.seed, []).append(value)
    return {w: float(np.mean(v)) for w, v in sorted(by.items())}


def _minus(ours: dict[int, float], ref: dict[int, float], name: str, boot: Bootstrap) -> Interval:
    """``ours - ref`` over the world seeds both ran, paired by world seed."""
    common = sorted(set(ours) & set(ref))
    return boot.paired([ours[w] for w in common], [ref[w] for w in common], name)


def _wood_surface(loop: Sequence[ClosedLoopRow], boot: Bootstrap) -> list[Reading]:
    """Each SFDQN controller on the plank, paired by world seed with the references."""
    surface = "plank"
    names = sorted({r.controller for r in loop if r.controller.startswith("SFDQN")})
    rand = _per_world(loop, "random", surface)
    behave = _per_world(loop, "behaviour policy", surface)
    prop = _per_world(loop, "proportional", surface)
    out = []
    for name in names:
        ours = _per_world(loop, name, surface)
        if not set(ours) & set(rand) or not set(ours) & set(behave):
            continue
        share = boot.interval(list(ours.values()), f"{name}/plank")
        d_r = _minus(ours, rand, f"{name}/random", boot)
        d_b = _minus(ours, behave, f"{name}/behaviour", boot)
        losses = np.mean(list(_per_world(loop, name, surface, "contact_losses").values()))
        text = (
            f"{format_interval(share)} of steps in band, "
            f"{format_value(float(losses), 'number', 1)} contact losses per run; minus random "
            f"{format_interval(d_r, 'points')}, minus behaviour policy "
            f"{format_interval(d_b, 'points')}"
        )
        if set(ours) & set(prop):
            d_p = _minus(ours, prop, f"{name}/proportional", boot)
            text += f", minus proportional {format_interval(d_p, 'points')} (not judged)"
        policy_seeds = {
            r.policy_seed
            for r in loop
            if r.controller == name and r.surface == surface and r.policy_seed is not None
        }
        text += f" (paired over {_seeds(len(ours), what='world seeds')}"
        text += f"; {len(policy_seeds)} policy seeds)" if policy_seeds else ")"
        out.append(Reading("wood_surface", text, (d_r, d_b), controller=name))
    return out


def _velocity(speed: Mapping[str, NDArray[np.float64]]) -> list[Reading]:
    """Share in band at the slowest and the fastest base speed: SFDQN, then the untrained."""
    out = []
    for key, selected in (
        ("velocity_bound", [k for k in speed if k.startswith("SFDQN")]),
        ("velocity_bound_untrained", [k for k in _UNTRAINED if k in speed]),
    ):
        for name in selected:
            slowest, fastest = float(speed[name][0]), float(speed[name][-1])
            text = (
                f"share in band {_pct(slowest)} at the slowest base speed, {_pct(fastest)} at "
                "the fastest (means over world seeds, no interval)"
            )
            out.append(Reading(key, text, (slowest, fastest), controller=name))
    return out


# ------------------------------------------------------------------ the sensor and the robot
def _membrane(rows: Sequence[BackgroundRow]) -> list[Reading]:
    """No-contact ContactRate after the largest sideways shift of the membrane at gain 1."""
    moved = [r for r in rows if r.shift_px > 0 and r.gain == 1.0]
    if not moved:
        return []
    worst = max(moved, key=lambda r: r.shift_px)
    rate = worst.no_contact_rate
    text = (
        f"no-contact ContactRate {format_value(rate, 'number', 0)} after a {worst.shift_px} "
        "px shift of the membrane (real frames, one measurement)"
    )
    return [Reading("membrane", text, rate)]


_REAL_ROBOT = Reading(
    "real_robot", "simulated youBot and sensor, calibrated on real GelSight frames", None
)


def _row(r: Reading, rules: ClaimRules, holds: Mapping[str, str] | None) -> dict[str, str]:
    """A reading as a row of the table, judged by its claim's rule."""
    c = BY_KEY[r.key]
    names = {k: v for k, v in (("model", r.model), ("controller", r.controller)) if v}
    row = {
        "claim": c.claim.format(**names),
        "paper": f"{c.paper} ({c.where})",
        "metric": c.metric_for(rules),
        "companion": r.companion,
        "verdict": c.verdict(r.measured, rules),
    }
    if holds is not None:
        if r.key not in MAP_CLAIMS:
            row["holds under"] = NOT_A_MAP_CLAIM
        elif r.model == holds.get("model"):
            row["holds under"] = holds.get(r.key, "no cell")
        else:
            row["holds under"] = f"the map trains the {holds.get('model')} model only"
    return row


def claims_table(
    results: Results,
    rules: ClaimRules = ClaimRules(),
    rng_seed: int = 0,
    *,
    holds: dict[str, str] | None = None,
    method: IntervalMethod = RULE_METHOD,  # type: ignore[assignment]
) -> list[dict[str, str]]:
    """The paper's claims beside the companion's measurements, with a verdict per claim.

    Each row reads the metric of its :class:`~sfdqn.claims.rules.Claim` in
    :data:`~sfdqn.claims.rules.CLAIMS` and applies its rule with the values of ``rules``.
    Headline numbers carry their percentile bootstrap interval over seeds at
    ``rules.confidence`` and the number of seeds. Rows whose data are absent from ``results``
    (a model without finished seeds, no SFDQN run on the plank, no shifted membrane) are left
    out.

    Args:
        results: The typed results of :func:`sfdqn.reproduce.reproduce`.
        rules: The values of the rules.
        rng_seed: Seed of the bootstrap; each interval draws from its own named child stream
            (:func:`sfdqn.seeding.rng`), so a row's interval does not depend on the other rows.
        holds: :func:`~sfdqn.claims.holds.holds_under` of the conditions map: adds a ``holds under``
            entry to each row (the cells where the claim holds, "no cell", or
            :data:`~sfdqn.claims.holds.NOT_A_MAP_CLAIM`).
        method: How every interval is made (:data:`sfdqn.intervals.IntervalMethod`); the rules
            were written for the percentile bootstrap, the default. Another method reads the
            same data for :func:`sfdqn.claims.sensitivity.interval_sensitivity`.

    Returns:
        One dict per row: ``claim``, ``paper``, ``metric``, ``companion``, ``verdict`` (one of
        ``reproduced``, ``differs``, ``not testable in simulation``), and ``holds under`` with
        ``holds``.
    """
    boot = Bootstrap(rules, rng_seed, method=method)
    curves = results.learning_curves
    readings = [r for m, c in curves.items() for r in _model_readings(m, c, results, boot)]
    readings += _stability(curves, boot)
    readings += _dataset(results.dataset)
    readings += _wood_surface(results.closed_loop.rows, boot)
    readings += _velocity(results.speed_limit.vs_base_speed)
    readings += _membrane(results.background.rows)
    readings.append(_REAL_ROBOT)
    return [_row(r, rules, holds) for r in readings]
