"""The paper's claims, stated as questions and answered from the results. Chapters 6-8, intro.

Each function reads the ``results`` dict of :func:`sfdqn.reproduce.reproduce` (or the curves of
training runs) and returns numbers; :func:`claims_table` turns them into the "paper vs companion"
table of the introduction. Every verdict follows a rule fixed here, before looking at the numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["ClaimRules", "claims_table", "peak_step", "stability"]


@dataclass(frozen=True)
class ClaimRules:
    """How each claim is judged. All values are assumptions: the paper states its claims in words.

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
    """

    peak_tolerance: float = 0.02
    peak_window: tuple[float, float] = (2_500, 7_500)
    precision_tolerance: float = 0.05
    stable_after: float = 5_000
    even_ratio: float = 1.25
    speed_drop: float = 0.2


def peak_step(steps: ArrayLike, curve: ArrayLike, tolerance: float = 0.02) -> int:
    """First evaluation step at which ``curve`` is within ``tolerance`` of its maximum."""
    steps = np.asarray(steps)
    curve = np.asarray(curve, dtype=np.float64)
    if curve.size == 0 or steps.shape != curve.shape:
        raise ValueError("steps and curve must be non-empty and of the same shape")
    return int(steps[np.flatnonzero(curve >= np.nanmax(curve) - tolerance)[0]])


def stability(steps: ArrayLike, curves: ArrayLike, after: float) -> float:
    """Mean over seeds of the standard deviation of precision over the evaluations after ``after``.

    Lower is more stable. Curves have shape (seeds, K).
    """
    steps = np.asarray(steps)
    curves = np.atleast_2d(np.asarray(curves, dtype=np.float64))
    late = steps > after
    if not late.any():
        late = steps >= steps[len(steps) // 2]  # short runs: the second half
    return float(np.mean(np.nanstd(curves[:, late], axis=1)))


def _final(curves: np.ndarray, last: int = 10) -> float:
    return float(np.nanmean(curves[:, -min(last, curves.shape[1]) :]))


def claims_table(results: dict[str, Any], rules: ClaimRules = ClaimRules()) -> list[dict[str, str]]:
    """The paper's claims beside the companion's measurements, with a verdict per claim.

    Verdicts: ``reproduced``, ``differs``, or ``not testable in simulation``.
    """
    rows: list[dict[str, str]] = []

    def add(claim: str, where: str, paper: str, measured: str, verdict: str) -> None:
        rows.append(
            {
                "claim": claim,
                "paper": f"{paper} ({where})",
                "companion": measured,
                "verdict": verdict,
            }
        )

    curves = results["learning_curves"]
    refs = results.get("references", {})
    for model, c in curves.items():
        steps = np.asarray(c["eval_steps"])
        prec = np.asarray(c["precision"], dtype=np.float64)
        final = _final(prec)
        spread = float(np.nanstd(prec[:, -min(10, prec.shape[1]) :].mean(axis=1)))
        ok = abs(final - 0.8) <= rules.precision_tolerance
        add(
            f"{model} model: share of proper actions",
            "abstract, Sec. V-B",
            "about 80 %",
            f"{final:.0%} ± {spread:.0%} (final, {prec.shape[0]} seeds)"
            + (f"; best constant action {refs['constant']:.0%}" if "constant" in refs else ""),
            "reproduced" if ok else "differs",
        )
        peak = peak_step(steps, np.nanmean(prec, axis=0), rules.peak_tolerance)
        lo, hi = rules.peak_window
        add(
            f"{model} model: peak after about 5,000 steps",
            "Sec. V-B, Fig. 6",
            "5,000 steps",
            f"{peak:,} steps (mean curve)",
            "reproduced" if lo <= peak <= hi else "differs",
        )
        if "oracle" in refs and "true_precision" in c:
            true_final = _final(np.asarray(c["true_precision"], dtype=np.float64))
            share = true_final / refs["oracle"] if refs["oracle"] > 0 else float("nan")
            add(
                f"{model} model: share of the theoretical maximum",
                "Sec. VI",
                "more than 80 %",
                f"{share:.0%} (true precision {true_final:.0%}, oracle {refs['oracle']:.0%})",
                "reproduced" if share > 0.8 else "differs",
            )
    if {"shallow", "deep"} <= set(curves):
        s = {
            m: stability(curves[m]["eval_steps"], curves[m]["precision"], rules.stable_after)
            for m in ("shallow", "deep")
        }
        add(
            "the deep model is more stable",
            "Sec. V-B",
            "deep more stable",
            f"std of precision after {rules.stable_after:,.0f} steps: shallow {s['shallow']:.3f}, "
            f"deep {s['deep']:.3f}",
            "reproduced" if s["deep"] < s["shallow"] else "differs",
        )
    ds = results["dataset"]
    counts = np.asarray(ds["action_counts"], dtype=np.float64)
    ratio = counts.max() / max(counts.min(), 1.0)
    add(
        "the behaviour policy gives an even action distribution",
        "Sec. V-A, Fig. 5",
        "even",
        f"most / least frequent action = {ratio:.2f}",
        "reproduced" if ratio <= rules.even_ratio else "differs",
    )
    add(
        "no dataset state above ContactRate 300",
        "Sec. V-A",
        "none",
        f"{ds['states_above_300']} of {ds['num_units']:,} (max {ds['max_contact_rate']:.0f})",
        "reproduced" if ds["states_above_300"] == 0 else "differs",
    )
    loop = results.get("closed_loop", [])
    if loop:

        def share(name: str, surface: str) -> float:
            vals = [
                r["share_in_band"]
                for r in loop
                if r["controller"] == name and r["surface"] == surface
            ]
            return float(np.mean(vals)) if vals else float("nan")

        def losses(name: str, surface: str) -> float:
            vals = [
                r["contact_losses"]
                for r in loop
                if r["controller"] == name and r["surface"] == surface
            ]
            return float(np.mean(vals)) if vals else float("nan")

        sfdqn = sorted({r["controller"] for r in loop if r["controller"].startswith("SFDQN")})
        if any(r["surface"] == "plank" for r in loop):
            rand, behave = share("random", "plank"), share("behaviour policy", "plank")
            for name in sfdqn:
                ours = share(name, "plank")
                add(
                    f"{name} follows a wood surface, leaving it occasionally",
                    "Sec. V-C",
                    "qualitative",
                    f"{ours:.0%} of steps in band, {losses(name, 'plank'):.1f} contact losses per "
                    f"run (random: {rand:.0%}, behaviour policy: {behave:.0%})",
                    "reproduced" if ours > max(rand, behave) else "differs",
                )
    speed = results.get("speed_limit", {}).get("vs_base_speed", {})
    # the claim is about position-step actions, so it is judged on every controller that uses
    # them well (the oracle and the proportional controller) as well as on SFDQN
    for name in [
        k for k in speed if k.startswith("SFDQN") or k in ("one-step oracle", "proportional")
    ]:
        ys = speed[name]
        drop = ys[0] - ys[-1]
        add(
            f"{name}: position actions have a velocity upper bound",
            "Sec. V-C",
            "qualitative",
            f"share in band {ys[0]:.0%} at the slowest base speed, {ys[-1]:.0%} at the fastest",
            "reproduced" if drop >= rules.speed_drop else "differs",
        )
    bg = results.get("background", {}).get("rows", [])
    moved = [r for r in bg if r["shift_px"] > 0 and r["gain"] == 1.0]
    if moved:
        worst = max(moved, key=lambda r: r["shift_px"])
        add(
            "a relocated membrane spoils ContactRate (retrain)",
            "Sec. V-E",
            "qualitative",
            f"no-contact ContactRate {worst['no_contact_rate']:.0f} after a {worst['shift_px']} px "
            "shift of the membrane (real frames)",
            "reproduced" if worst["no_contact_rate"] >= 20 else "differs",
        )
    add(
        "runs on a KUKA youBot with a real GelSight",
        "Sec. IV",
        "real robot",
        "simulated youBot and sensor, calibrated on real GelSight frames",
        "not testable in simulation",
    )
    return rows
