"""What each chapter found, written from the numbers of ``results.json``. Chapters 4-8, intro.

Every chapter that prints results ends with a short "what this shows", and the introduction opens
with the bottom line. The text is computed here from :func:`sfdqn.reproduce.reproduce`'s results
(intervals from :mod:`sfdqn.metrics`), so a number in the prose is the number in the tables, and
a sentence that compares two numbers says what the comparison found on this run, whichever way
it went. Each function returns Markdown.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sfdqn.claims import ClaimRules
from sfdqn.experiments.reading import (
    compare_words,
    final_interval,
    model_label,
    ordered_models,
)
from sfdqn.metrics import (
    BAND_CLASSES,
    FINAL_EVALUATIONS,
    Interval,
    bootstrap_interval,
    chance_corrected,
    curve_final,
    paired_bootstrap_interval,
)
from sfdqn.seeding import rng

__all__ = [
    "closed_loop_findings",
    "closed_loop_pairs",
    "dataset_findings",
    "final_interval",
    "learner_findings",
    "learning_curve_findings",
    "training_run_findings",
]


def _pct(x: float) -> str:
    return "n/a" if not np.isfinite(x) else f"{100 * x:.0f} %"


def _iv(iv: Interval) -> str:
    """``51 % [48 %, 54 %]``, or the value alone without an interval."""
    if not iv.has_interval:
        return f"{_pct(iv.estimate)} (one seed, no interval)"
    return f"{_pct(iv.estimate)} [{_pct(iv.low)}, {_pct(iv.high)}]"


def _diff(iv: Interval) -> str:
    def signed(x: float) -> str:
        return f"{100 * x:+.0f} points"

    if not iv.has_interval:
        return signed(iv.estimate)
    return f"{signed(iv.estimate)} [{100 * iv.low:+.0f}, {100 * iv.high:+.0f}]"


_compare = compare_words
_model = model_label


def _models(curves: dict[str, Any]) -> list[str]:
    """The models of ``curves``, the 2-conv one first (the paper's order)."""
    return ordered_models(curves)


# ------------------------------------------------------------------------------ chapter 4
def dataset_findings(results: dict[str, Any]) -> str:
    """Chapter 4: the dataset of Algorithm 1 against what Sec. V-A says of it."""
    ds = results["dataset"]
    counts = np.asarray(ds["action_counts"], dtype=np.float64)
    ratio = counts.max() / max(counts.min(), 1.0)
    shares = results.get("test_class_shares")
    lines = [
        f"- Algorithm 1 collected {ds['num_units']:,} units in {ds['num_episodes']} episodes. "
        f"The most frequent action was taken {ratio:.2f} times as often as the least frequent: "
        + (
            "as even as the paper's Fig. 6 shows."
            if ratio <= ClaimRules().even_ratio
            else "less even than the paper's Fig. 6 shows (the claim rule of `sfdqn.claims` "
            f"allows at most {ClaimRules().even_ratio})."
        ),
        f"- {ds['states_above_300']} states lie above ContactRate 300 (the largest is "
        f"{ds['max_contact_rate']:.0f}), "
        + (
            "as Sec. V-A reports of the real data."
            if ds["states_above_300"] == 0
            else "where Sec. V-A reports none."
        ),
        f"- {_pct(ds['share_reward'])} of the units carry Eq. 2's reward (the next contact in the "
        "band).",
    ]
    if shares is not None:
        below, inside, above = shares
        lines.append(
            f"- Of D_test's distinct states {_pct(below)} lie below the band, {_pct(inside)} in "
            f"it and {_pct(above)} above it. These shares weight the per-class precisions into "
            "the paper's precision (chapter 6): a policy that always chooses an 'unchanged' "
            f"action is right on the in-band {_pct(inside)} without reading the image."
        )
    if "val_units" in ds:
        lines.append(
            f"- D_train ({ds['train_units']:,} units) gives {ds['val_units']:,} of them to D_val, "
            f"on which each run's best weights are chosen; D_test holds {ds['test_units']:,}."
        )
    return "\n".join(lines)


# ------------------------------------------------------------------------------ chapter 5
def training_run_findings(results: dict[str, Any], model: str = "shallow") -> str:
    """Chapter 5: the first seed's run of ``model`` against the floors and ceilings."""
    c = results["learning_curves"][model]
    refs = results["references"]
    prec = np.asarray(c["precision"][0], dtype=np.float64)
    final = float(curve_final(prec))
    steps = c["eval_steps"]
    return "\n".join(
        [
            f"- The {_model(model)} model's first seed ends at a paper precision of {_pct(final)} "
            f"(the mean of its last {FINAL_EVALUATIONS} evaluations); its best evaluation on "
            f"D_val, at step {c['best_step'][0]:,}, scores {_pct(c['best_precision'][0])} on "
            "D_test.",
            f"- A random policy scores {_pct(refs['random'])}, the behaviour policy "
            f"{_pct(refs['behaviour'])}, the best constant action {_pct(refs['constant'])}; the "
            f"run ends {'above' if final > refs['constant'] else 'at or below'} the best "
            "constant action.",
            f"- The curve has {len(steps)} evaluations, one every {steps[0]} timeSteps (E of "
            "Algorithm 2). Chapter 6 repeats the run over seeds and puts intervals on it.",
        ]
    )


# ------------------------------------------------------------------------------ chapter 6
def learning_curve_findings(results: dict[str, Any]) -> str:
    """Chapter 6: final and peak precision with intervals, what they are made of, the trend."""
    refs = results["references"]
    shares = results.get("test_class_shares")
    lines = []
    for model in _models(results["learning_curves"]):
        c = results["learning_curves"][model]
        prec = np.asarray(c["precision"], dtype=np.float64)
        name = _model(model)
        final = final_interval(prec, f"final/{model}")
        corrected = chance_corrected(final.estimate, refs["random"], refs.get("oracle_paper", 1.0))
        lines.append(
            f"- **{name}** ({prec.shape[0]} seeds): final paper precision {_iv(final)}, "
            f"{_compare(final, refs['constant'])} the best constant action's "
            f"{_pct(refs['constant'])} and {_compare(final, 0.8)} the paper's 80 %. Corrected "
            f"for chance (0 = random, 1 = every action proper) that is {corrected:.2f}."
        )
        best = bootstrap_interval(
            np.asarray(c["best_precision"], dtype=np.float64), rng(0, f"findings/best/{model}")
        )
        higher = best.estimate > final.estimate
        lines.append(
            f"  Weights chosen on D_val score {_iv(best)} on D_test, "
            + (
                "more than the run ends with: the curve passes through a peak it does not keep."
                if higher
                else "no more than the run ends with."
            )
        )
        if shares is not None and "class_precision" in c:
            cls = np.asarray(c["class_precision"], dtype=np.float64)  # (seeds, K, 3)
            per_class = np.nanmean(cls[:, -FINAL_EVALUATIONS:, :], axis=(0, 1))
            parts = ", ".join(
                f"{k} {_pct(p)} (weight {_pct(w)})"
                for k, p, w in zip(BAND_CLASSES, per_class, shares, strict=True)
            )
            lines.append(f"  By band class: {parts}.")
        if prec.shape[1] >= 2 * FINAL_EVALUATIONS and prec.shape[0] >= 2:
            last = curve_final(prec)
            before = np.nanmean(prec[:, -2 * FINAL_EVALUATIONS : -FINAL_EVALUATIONS], axis=1)
            trend = paired_bootstrap_interval(last, before, rng(0, f"findings/trend/{model}"))
            word = (
                "still rising"
                if trend.low > 0
                else "falling"
                if trend.high < 0
                else "flat within the seeds' spread"
            )
            lines.append(
                f"  Over its last {2 * FINAL_EVALUATIONS} evaluations the curve is {word} "
                f"(last {FINAL_EVALUATIONS} minus the {FINAL_EVALUATIONS} before: {_diff(trend)})"
                + ("; the protocol's M ends before learning does." if trend.low > 0 else ".")
            )
    lines.append(
        "- Where this leaves the paper: see the claims table of the introduction, judged by the "
        "rules of `sfdqn.claims` fixed before these numbers were read."
    )
    return "\n".join(lines)


# ------------------------------------------------------------------------------ chapter 7
def closed_loop_pairs(
    rows: list[dict[str, Any]], controller: str, reference: str, surfaces: list[str]
) -> tuple[np.ndarray, np.ndarray]:
    """Paired shares in band of two controllers on the same (surface, world seed) runs.

    A controller with several policy seeds is averaged over them first.
    """

    def table(name: str) -> dict[tuple[str, int], float]:
        found: dict[tuple[str, int], list[float]] = {}
        for r in rows:
            if r["controller"] == name and r["surface"] in surfaces:
                found.setdefault((r["surface"], r["seed"]), []).append(r["share_in_band"])
        return {k: float(np.mean(v)) for k, v in found.items()}

    a, b = table(controller), table(reference)
    keys = sorted(set(a) & set(b))
    return np.array([a[k] for k in keys]), np.array([b[k] for k in keys])


def closed_loop_findings(results: dict[str, Any]) -> str:
    """Chapter 7: SFDQN against its references, paired on the same worlds, flat and unseen."""
    rows = results.get("closed_loop", [])
    if not rows:
        return "- No closed-loop runs in these results."
    surfaces = sorted({r["surface"] for r in rows})
    unseen = [s for s in surfaces if s != "flat"]
    sfdqn = sorted(
        {r["controller"] for r in rows if r["controller"].startswith("SFDQN")},
        key=lambda n: ("deep" in n, n),  # the 2-conv model first
    )
    lines = []
    for group, label in ((["flat"], "the flat board they trained on"), (unseen, "unseen surfaces")):
        if not set(group) & set(surfaces):
            continue
        for name in sfdqn:
            parts = []
            for ref in ("behaviour policy", "proportional", "random"):
                a, b = closed_loop_pairs(rows, name, ref, group)
                if len(a) == 0:
                    continue
                iv = paired_bootstrap_interval(a, b, rng(0, f"findings/{name}/{ref}/{label}"))
                parts.append(f"{ref} {_pct(float(np.mean(b)))} (difference {_diff(iv)})")
            own = [
                r["share_in_band"]
                for r in rows
                if r["controller"] == name and r["surface"] in group
            ]
            seeds = len({r["policy_seed"] for r in rows if r["controller"] == name})
            lines.append(
                f"- On {label}, {name} ({seeds} policy seeds) keeps {_pct(float(np.mean(own)))} of "
                f"steps in the band; paired on the same worlds: {'; '.join(parts)}."
            )
    a, b = closed_loop_pairs(rows, sfdqn[0], "behaviour policy", unseen) if sfdqn else ([], [])
    if len(a):
        iv = paired_bootstrap_interval(a, b, rng(0, "findings/summary"))
        verdict = "better than" if iv.low > 0 else "worse than" if iv.high < 0 else "no better than"
        _, p = closed_loop_pairs(rows, sfdqn[0], "proportional", unseen)
        prop = paired_bootstrap_interval(a, p, rng(0, "findings/summary/proportional"))
        versus = (
            "a proportional controller on the same ContactRate signal does better still"
            if prop.high < 0
            else "a proportional controller on the same ContactRate signal does not beat it"
        )
        lines.append(
            f"- In words: on unseen surfaces {sfdqn[0]} does {verdict} the behaviour policy "
            f"that generated its data, and {versus}."
        )
    speed = results.get("speed_limit", {}).get("vs_base_speed", {})
    for name in [k for k in speed if k.startswith("SFDQN")]:
        ys = speed[name]
        lines.append(
            f"- The speed sweep: {name} keeps {_pct(ys[0])} of steps in the band at the slowest "
            f"base speed and {_pct(ys[-1])} at the fastest (one policy seed, mean over worlds)."
        )
    return "\n".join(lines)


# ------------------------------------------------------------------------------ chapter 8


_TABLE_WIDTH = 2.0  # the tabular learner's default bin width (TabularConfig.bin_width)
_CLEAR_GAP = 0.05  # a difference of precision this large is read as a difference


def _tabular_lines(results: dict[str, Any]) -> list[str]:
    """Chapter 8's reading of the tabular learners beside the 2-conv network's final precision."""
    tab = results.get("tabular")
    curves = results.get("learning_curves", {})
    if not tab or "shallow" not in curves:
        return []
    rows = {r["learner"]: r for r in tab["rows"] if r["bin_width"] == _TABLE_WIDTH}
    fitted = next((r for n, r in rows.items() if n.startswith("fitted")), None)
    probe = next((r for n, r in rows.items() if n.startswith("Q iteration")), None)
    if fitted is None or probe is None:
        return []
    net = final_interval(curves["shallow"]["precision"], "tabular/shallow")
    inside = fitted["class_precision"][1]
    low, high = (net.low, net.high) if net.has_interval else (net.estimate, net.estimate)
    if fitted["precision"] > high + _CLEAR_GAP:
        reading = (
            "the same data and Eq. 2 allow a far better paper precision than the network "
            "reaches, so the gap lies with the network (its input or its training), not with "
            "the objective or the data"
        )
    elif fitted["precision"] < low - _CLEAR_GAP:
        reading = "the network does better than a table of ContactRate alone"
    else:
        reading = (
            "the table and the network do not clearly differ (within 5 points of the network's "
            "interval)"
        )
    return [
        f"- A table of Q over ContactRate bins of {_TABLE_WIDTH:g} (fitted Q iteration on the "
        f"networks' D_train units, gamma = {tab['gamma']:g}) ends at {_pct(fitted['precision'])} "
        f"paper precision (true {_pct(fitted['true_precision'])}); from the probes (every "
        f"action of every state) {_pct(probe['precision'])}; the 2-conv network's final "
        f"precision is {_iv(net)}: {reading}. In the band the table picks a paper-good "
        f'("unchanged") action for {_pct(inside)} of the states: Eq. 2 pays the same for any '
        "action that stays in the band."
    ]


# ------------------------------------------------------------------------------ intro


# ------------------------------------------------------------------------ the map


def learner_findings(summary: Any) -> str:
    """Chapter 8's reading of ``sweeps/learner-readings.toml``: DQN and CQL in both readings.

    ``summary`` is :func:`~sfdqn.experiments.sweep.summarise_sweep`'s table with the fields
    ``dqn.cql_alpha`` and ``dqn.update``. For each update reading: each learner's final paper
    precision with its interval, and whether CQL's interval lies clearly above DQN's.
    """
    if summary is None or len(summary) == 0:
        return "- The learner sweep has not run: no cell to read."

    def value(row: Any, metric: str = "final_precision") -> str:
        lo, hi = row[f"{metric} low"], row[f"{metric} high"]
        if np.isnan(lo):
            return f"{_pct(row[metric])} (one seed)"
        return f"{_pct(row[metric])} [{_pct(lo)}, {_pct(hi)}]"

    lines = []
    for update in sorted(set(summary["dqn.update"])):
        rows = summary[summary["dqn.update"] == update].set_index("dqn.cql_alpha")
        if not {0.0} <= set(rows.index) or len(rows) < 2:
            continue
        dqn = rows.loc[0.0]
        for alpha, row in rows.drop(index=0.0).iterrows():
            if row["final_precision low"] > dqn["final_precision high"]:
                verdict = "clearly above"
            elif row["final_precision high"] < dqn["final_precision low"]:
                verdict = "clearly below"
            else:
                verdict = "not clearly different from"
            lines.append(
                f"- {update.replace('_', ' ')} updates: CQL (alpha {alpha:g}) ends at "
                f"{value(row)} (true {_pct(row['final_true_precision'])}), DQN at {value(dqn)} "
                f"(true {_pct(dqn['final_true_precision'])}): CQL is {verdict} DQN; its best "
                f"evaluation (chosen on D_val) {_pct(row['best_precision'])}."
            )
    return "\n".join(lines) if lines else "- The sweep holds no DQN point to compare with."
