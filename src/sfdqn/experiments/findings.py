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
from sfdqn.experiments.ablations import learner_findings  # chapter 8 imports it from here
from sfdqn.experiments.closed_loop import closed_loop_pairs
from sfdqn.experiments.reading import (
    compare_words,
    final_interval,
    model_label,
    ordered_models,
)
from sfdqn.experiments.tabular import TabularResult, tabular_lines
from sfdqn.metrics import (
    BAND_CLASSES,
    Interval,
)

__all__ = [
    "bottom_line",
    "ceiling_findings",
    "contact_location_findings",
    "deviation_findings",
    "factor_findings",
    "gap_answer",
    "image_only_findings",
    "input_findings",
    "learner_findings",
    "map_closed_loop_findings",
    "map_findings",
    "map_real_findings",
    "real_frame_findings",
    "sensor_findings",
    "transfer_findings",
]

_DEGENERATE_NO_CONTACT = 0.5
"""A dataset most of whose units have no contact is called degenerate in the text: its precision
is mostly a judgement of states where the sensor touches nothing."""


def _pct(x: float) -> str:
    return "n/a" if not np.isfinite(x) else f"{100 * x:.0f} %"


def _iv(iv: Interval) -> str:
    """``51 % [48 %, 54 %]``, or the value alone without an interval."""
    if not iv.has_interval:
        return f"{_pct(iv.estimate)} (one seed, no interval)"
    return f"{_pct(iv.estimate)} [{_pct(iv.low)}, {_pct(iv.high)}]"


_compare = compare_words
_model = model_label


def _models(curves: dict[str, Any]) -> list[str]:
    """The models of ``curves``, the 2-conv one first (the paper's order)."""
    return ordered_models(curves)


# ------------------------------------------------------------------------------ chapter 8
def deviation_findings(results: dict[str, Any]) -> str:
    """Chapter 8: what the ablations and the offline alternatives did to precision."""
    lines = []
    abl = results.get("ablations", {})
    for label, row in abl.items():
        best, final = row.get("best_precision_mean"), row.get("final_precision_mean")
        if best is None:
            continue
        note = ""
        if row["share_no_contact"] > _DEGENERATE_NO_CONTACT:
            note = (
                f" on degenerate data ({_pct(row['share_no_contact'])} of units without "
                f"contact, {row['unsafe']} unsafe contacts): a precision on such data says "
                "little about following a surface"
            )
        lines.append(
            f"- {label}: in-band share of the data {_pct(row['share_in_band'])}; best "
            f"(chosen on D_val) {_pct(best)}, final {_pct(final)}, final true precision "
            f"{_pct(row['final_true_precision_mean'])} (means over {len(row['seeds'])} seeds)"
            f"{note}."
        )
    scaling = results.get("input_scaling", {})
    if {"standardised (default)", "raw inputs"} <= set(scaling):
        s, r = scaling["standardised (default)"], scaling["raw inputs"]
        lines.append(
            f"- Input standardisation: final precision {_pct(s['final_precision_mean'])} with it, "
            f"{_pct(r['final_precision_mean'])} on raw inputs, whose greedy policy uses "
            f"{np.mean(r['greedy_actions_used']):.1f} actions on average against "
            f"{np.mean(s['greedy_actions_used']):.1f}."
        )
    alts = results.get("offline_alternatives", {})
    if alts:
        parts = []
        for name, c in alts.items():
            iv = final_interval(c["precision"], f"alt/{name}")
            parts.append(f"{name} {_iv(iv)}")
        lines.append(
            "- Offline alternatives, final paper precision over the ablation seeds: "
            + "; ".join(parts)
            + "."
        )
    lines += _tabular_lines(results)
    ceiling = results.get("ceiling")
    if ceiling:
        exp = ceiling["eq2_greedy"]["paper"]["expected"]
        lines.append(
            f"- The optimal-Q ceiling ({ceiling['num_states']} exact D_test states): the "
            f"Eq. 2-greedy policy scores {_pct(exp['precision'])} on the paper's metric with "
            f"ties broken at random, {_opt_pct(exp['class_precision'].get('in'))} in the band."
        )
    return "\n".join(lines) if lines else "- No ablations in these results."


_TABLE_WIDTH = 2.0  # the tabular learner's default bin width (TabularConfig.bin_width)
_CLEAR_GAP = 0.05  # a difference of precision this large is read as a difference


def _fitted_row(results: dict[str, Any]) -> dict[str, Any] | None:
    """The fitted-Q-iteration row of the tabular study at the default bin width, if it ran."""
    rows = results.get("tabular", {}).get("rows", [])
    return next(
        (r for r in rows if r["bin_width"] == _TABLE_WIDTH and r["learner"].startswith("fitted")),
        None,
    )


def _real_balanced(real: dict[str, Any]) -> list[float]:
    """The class-balanced precisions on the real presses of every summarised policy group."""
    return [
        r["balanced_precision"]["estimate"]
        for r in real["summary"]
        if r["set"] == "real" and r["balanced_precision"]["estimate"] is not None
    ]


def _tabular_lines(results: dict[str, Any]) -> list[str]:
    """:func:`sfdqn.experiments.tabular.tabular_lines` of ``results.json``'s tabular study."""
    tab, curves = results.get("tabular"), results.get("learning_curves", {})
    if not tab or "shallow" not in curves:
        return []
    return tabular_lines(TabularResult.from_json(tab), curves["shallow"]["precision"])


def _opt_pct(x: Any) -> str:
    return "n/a" if x is None else _pct(float(x))


def ceiling_findings(ceiling: dict[str, Any] | None, results: dict[str, Any] | None = None) -> str:
    """Chapter 8: what a perfect learner of Eq. 2 scores on the paper's metric (the ceiling).

    ``ceiling`` is :func:`sfdqn.experiments.ceiling.ceiling_study`'s result; ``results`` (for
    the 2-conv network's final precision beside it) is optional.
    """
    if not ceiling:
        return ""
    greedy = ceiling["eq2_greedy"]["paper"]
    exp, best, worst = greedy["expected"], greedy["best"], greedy["worst"]
    cls = exp["class_precision"]
    counts = ceiling["subset_class_counts"]
    cc = ceiling["config"]
    gaps = ceiling["in_band_gaps"]
    ties = ceiling["strict_set_size"]["class_precision"].get("in")  # mean tied actions
    share = ceiling["share_for_target"]
    solve = share["solves"]["expected"]
    n = ceiling["num_states"]
    text = (
        f"- **The optimal-Q ceiling.** Q(s, a) of Eq. 2 (gamma = {cc['gamma']:g}) by the "
        f"simulator's own rollouts: {n} exact D_test states ({counts['below']} below, "
        f"{counts['in']} in, {counts['above']} above the band, weighted back by D_test's class "
        f"shares), each action followed by the one-step oracle for {cc['horizon']} steps "
        f"(truncation bound {ceiling['truncation_bound']:.2f}), {cc['rollouts']} camera-noise "
        f"rollouts shared by the 9 actions. Its greedy policy, ties within eps = {cc['eps']:g} "
        f"broken at random, scores {_pct(exp['precision'])} on the paper's metric (best "
        f"tie-breaking {_pct(best['precision'])}, worst {_pct(worst['precision'])}): "
        f"{_opt_pct(cls.get('below'))} below the band, {_opt_pct(cls.get('above'))} above it, "
        f"{_opt_pct(cls.get('in'))} in it."
    )
    if gaps.get("values"):
        text += (
            f" In the band the best 'unchanged' action is within eps of the best action for "
            f"{_opt_pct(gaps['share_within_eps'])} of the states (median gap "
            f"{gaps['median']:.2f}): Eq. 2 never asks to move there, but it does not prefer "
            "staying still either"
        )
        if ties is not None:
            text += f" ({ties:.1f} actions tie on average)"
        text += "."
    if solve.get("share") is not None:
        text += (
            f" With that in-band precision a policy perfect outside the band reaches "
            f"{_pct(share['target'])} only if at most {_pct(solve['share'])} of the test states "
            f"are in the band; D_test has {_pct(share['test_in_band_share'])}."
        )
    curves = (results or {}).get("learning_curves", {})
    if "shallow" in curves:
        net = final_interval(curves["shallow"]["precision"], "ceiling/shallow")
        text += (
            f" The 2-conv network's final precision, {_iv(net)}, is "
            f"{_compare(net, exp['precision'])} this ceiling."
        )
    if counts["in"] < 30:
        text += (
            f" With {counts['in']} in-band states the in-band figure is a coarse estimate "
            "(`CeilingConfig.states_per_class` sets the subset)."
        )
    return text


def real_frame_findings(real: dict[str, Any] | None) -> str:
    """Chapter 7: the trained policies on real GelSight frames, beside matched simulated states.

    ``real`` is :func:`sfdqn.experiments.real_frames.real_frame_study`'s result.
    """
    if not real:
        return ""
    rows = {(r["model"], r["weights"], r["set"]): r for r in real["summary"]}
    refs = real["references"]
    counts = dict(zip(BAND_CLASSES, real["class_counts"]["real"], strict=True))
    lines = [
        f"- The real set: {sum(counts.values())} presses, {counts['below']} below, "
        f"{counts['in']} in and {counts['above']} above the band (ContactRate "
        f"{real['real_rates'][0]:.0f}-{real['real_rates'][1]:.0f}); a random policy scores "
        f"{_pct(refs['real']['random']['precision'])} on it and the best constant action "
        f"(action {refs['real']['best_constant_action']}) "
        f"{_pct(refs['real']['best-constant']['precision'])}, while any constant action's "
        f"class-balanced precision is 33 %."
    ]

    def est(row: dict[str, Any], col: str) -> str:
        v = row[col]
        if v["estimate"] is None:
            return "n/a"
        if v["low"] is None or not np.isfinite(v["low"]):
            return _pct(v["estimate"])
        return f"{_pct(v['estimate'])} [{_pct(v['low'])}, {_pct(v['high'])}]"

    for model in dict.fromkeys(m for m, _, _ in rows):
        for weights in ("final", "best"):
            r_real = rows.get((model, weights, "real"))
            r_sim = rows.get((model, weights, "simulated-real"))
            r_semi = rows.get((model, weights, "semi-real"))
            r_simall = rows.get((model, weights, "simulated"))
            if not (r_real and r_sim and r_semi and r_simall):
                continue
            lines.append(
                f"- {_model(model)}, {weights} weights ({r_real['seeds']} seeds): on the real "
                f"presses precision {est(r_real, 'precision')}, class-balanced "
                f"{est(r_real, 'balanced_precision')}; on simulated states of the same "
                f"ContactRate {est(r_sim, 'precision')} (balanced "
                f"{est(r_sim, 'balanced_precision')}). Above the band, semi-real "
                f"{est(r_semi, 'precision_above')} against simulated "
                f"{est(r_simall, 'precision_above')}; in the band, semi-real "
                f"{est(r_semi, 'precision_in')} against simulated {est(r_simall, 'precision_in')}."
            )
    offsets = real.get("joint_offsets", {})
    for group, shares in offsets.items():
        model, weights = group.split("/")
        if not shares or weights != "final":
            continue
        spread = real.get("joint_spread")
        changed = ", ".join(f"{_pct(1 - v)} at {k} rad" for k, v in shares.items())
        lines.append(
            f"- The joints' weight ({_model(model)}, final weights): moving joint 3 or 4 away "
            f"from the D_train mean changes the action on {changed} of the real presses"
            + (
                f" (the training spread of those joints is {spread[0]:.3f} and {spread[1]:.3f} "
                "rad)."
                if spread
                else "."
            )
        )
    balanced = _real_balanced(real)
    if balanced:
        top = max(balanced)
        verdict = (
            "none reaches the 0.8 class-balanced precision a hardware user would need"
            if top < 0.8
            else "at least one reaches 0.8 class-balanced precision"
        )
        lines.append(
            f"- The highest class-balanced precision on the real presses is {_pct(top)}: "
            f"{verdict}. Where a policy fails in the band it fails there in simulation too (the "
            "learning curves' in-band precision); where it fails above the band only on "
            "real-textured frames, the gap is the simulated sensor's."
        )
    return "\n".join(lines)


# ------------------------------------------------------------------------------ intro
def bottom_line(
    results: dict[str, Any],
    table: list[dict[str, str]],
    inputs: dict[str, Any] | None = None,
    transfer: dict[str, Any] | None = None,
) -> str:
    """The introduction's bottom line, from the results and the claims table.

    With ``inputs`` (:func:`sfdqn.experiments.inputs.stored_input_study`, when it has run), a
    sentence on what the thresholded mask as the network's input changes; with ``transfer``
    (the longer input study of chapter 8's goal, when it has run and holds the default input),
    the goal's verdict for ``NetworkConfig()``'s default input
    (:func:`sfdqn.experiments.transfer.transfer_verdict`).
    """
    verdicts = [row["verdict"] for row in table if not row["claim"].startswith("reading")]
    testable = [v for v in verdicts if v != "not testable in simulation"]
    reproduced = sum(v == "reproduced" for v in testable)
    headline = all(
        final_interval(c["precision"], f"final/{m}").high < 0.75
        for m, c in results["learning_curves"].items()
    )
    refs = results["references"]
    parts = []
    for model in _models(results["learning_curves"]):
        c = results["learning_curves"][model]
        iv = final_interval(c["precision"], f"final/{model}")
        parts.append(f"the {_model(model)} model ends at {_iv(iv)}")
    text = (
        f"**Bottom line.** Of the {len(testable)} rows of the claims table that a simulation can "
        f"test (a claim per model counts once per model), {reproduced} "
        f"{'is' if reproduced == 1 else 'are'} reproduced here. The headline, '80 % of the "
        f"actions are proper', {'is not' if headline else 'may be'}: {', '.join(parts)} (95 % "
        f"intervals over seeds), against {_pct(refs['constant'])} for the best single action "
        f"repeated everywhere and {_pct(refs['random'])} for a random policy."
    )
    rows = results.get("closed_loop", [])
    sfdqn = sorted(
        {r["controller"] for r in rows if r["controller"].startswith("SFDQN")},
        key=lambda n: ("deep" in n, n),  # the 2-conv model first
    )
    unseen = sorted({r["surface"] for r in rows} - {"flat"})
    if sfdqn and unseen:
        a, b = closed_loop_pairs(rows, sfdqn[0], "behaviour policy", unseen)
        _, p = closed_loop_pairs(rows, sfdqn[0], "proportional", unseen)
        text += (
            f" In closed loop on unseen surfaces, {sfdqn[0]} keeps {_pct(float(np.mean(a)))} of "
            f"steps in the contact band, the behaviour policy {_pct(float(np.mean(b)))} and a "
            f"proportional controller {_pct(float(np.mean(p)))}."
        )
    fitted = _fitted_row(results)
    if fitted is not None:
        finals = [
            final_interval(c["precision"], f"final/{m}").estimate
            for m, c in results["learning_curves"].items()
        ]
        above = fitted["precision"] > max(finals) + _CLEAR_GAP
        text += (
            f" A table of Q over ContactRate bins, fitted on the same data with the same Eq. 2 "
            f"and discount, ends at {_pct(fitted['precision'])} (chapter 8): "
            + (
                "what the data and the objective allow is not what the networks learn."
                if above
                else "no more than the networks reach."
            )
        )
    ceiling = results.get("ceiling")
    if ceiling:
        exp = ceiling["eq2_greedy"]["paper"]["expected"]["precision"]
        text += (
            f" Yet a perfect learner of Eq. 2 itself, Q measured by the simulator, scores "
            f"{_pct(exp)} on the paper's metric when it breaks its ties at random: inside the "
            "band Eq. 2 pays moving and staying alike, and the paper counts only staying."
        )
    real = results.get("real_frames")
    if real:
        balanced = _real_balanced(real)
        if balanced:
            text += (
                f" On the 48 real GelSight presses the highest class-balanced precision of a "
                f"trained policy is {_pct(max(balanced))}, against 33 % for a random policy or "
                "any single action"
            )
            text += " (chapter 7)."
    if inputs is not None and {"raw", "mask"} <= set(inputs["kinds"]):
        summary = inputs["summary"]

        def est(kind: str, where: str, when: str, metric: str) -> float:
            return float(summary[kind][where][when][metric]["estimate"])

        text += (
            " Read as the thresholded mask instead of the gray frame, the paper's \"preprocessed "
            f'image" lifts the 2-conv network from {_pct(est("raw", "sim", "final", "precision"))}'
            f" to {_pct(est('mask', 'sim', 'final', 'precision'))} final and "
            f"{_pct(est('mask', 'sim', 'best', 'precision'))} with the weights chosen on D_val, "
            "and scores "
            f"{_pct(est('mask', 'real', 'final', 'balanced_precision'))} class-balanced on the "
            f"real presses ({len(inputs['seeds'])} seeds, chapter 8)."
        )
    if transfer is not None:
        from sfdqn.experiments.transfer import TransferRules, transfer_verdict
        from sfdqn.networks import NetworkConfig

        default, goal = NetworkConfig().image_input, TransferRules()
        if default in transfer["kinds"]:
            out = transfer_verdict(transfer["runs"][default], goal)
            real = out["real"]
            verdict = {
                "met on average": "met on average, its interval reaching below it",
                "too few seeds": "not judged (too few seeds)",
            }.get(out["verdict"], out["verdict"])
            text += (
                f" For a real sensor, the default input ({_INPUT_NAMES.get(default, default)}) "
                f"scores {real['estimate']:.2f} [{real['low']:.2f}, {real['high']:.2f}] "
                f"class-balanced on the real presses over {real['n']} seeds, "
                f"{out['simulated']['estimate']:.2f} on simulated states of the same ContactRate: "
                f"the goal of at least {goal.real_target:g} is {verdict} (chapter 8's rule)."
            )
    return text


# ------------------------------------------------------------------------ the map
_PAPER_PRECISION = 0.8  # "about 80 %" of Sec. V-B, the level the map is read against


def map_findings(summary: Any, metric: str = "final_precision") -> str:
    """Chapter 8's reading of a conditions map (:func:`~sfdqn.experiments.sweep.summarise_sweep`).

    Names the cell with the highest mean ``metric`` and its interval, the cells whose interval
    reaches the paper's ~80 % (or that none does), and the spread across the cells. Descriptive:
    no verdict is drawn here.
    """
    if summary is None or len(summary) == 0:
        return "- The map has not run: no cell to read."
    fields = [c for c in summary.columns[: list(summary.columns).index("seeds")] if c != "point"]

    def cell(row: Any) -> str:
        def shown(v: Any) -> str:
            return f"{v:g}" if isinstance(v, int | float | np.number) else str(v)

        return ", ".join(f"{f} = {shown(row[f])}" for f in fields)

    def value(row: Any) -> str:
        lo, hi = row[f"{metric} low"], row[f"{metric} high"]
        if np.isnan(lo):
            return f"{_pct(row[metric])} (one seed)"
        return f"{_pct(row[metric])} [{_pct(lo)}, {_pct(hi)}]"

    name = metric.replace("_", " ")
    best = summary.loc[summary[metric].idxmax()]
    worst = summary.loc[summary[metric].idxmin()]
    upper = summary[f"{metric} high"].fillna(summary[metric])
    reach = summary[upper >= _PAPER_PRECISION]
    top = summary.loc[upper.idxmax()]
    closest = f"none (the highest upper end: {100 * upper.max():.1f} % at {cell(top)})"
    few, many = int(summary["seeds"].min()), int(summary["seeds"].max())
    seeds = f"{few}" if few == many else f"{few}-{many}"
    lines = [
        f"- Highest {name}: {value(best)} at {cell(best)}; lowest {value(worst)} at "
        f"{cell(worst)} ({len(summary)} cells, {seeds} {'seed' if seeds == '1' else 'seeds'} "
        "each).",
        "- Cells whose interval reaches the paper's ~80 %: "
        + ("; ".join(cell(r) for _, r in reach.iterrows()) if len(reach) else closest)
        + ".",
    ]
    if {"test_share_in_band", "final_precision_in"} <= set(summary.columns):
        fewer = best["test_share_in_band"] < worst["test_share_in_band"] - _CLEAR_GAP
        reading = (
            "the highest cell scores high with fewer states in the band, the class the paper's "
            'rule judges hardest ("unchanged" only)'
            if fewer
            else "the in-band share does not explain the difference"
        )
        lines.append(
            f"- The precision is a weighted sum over the band classes: in the highest cell "
            f"{_pct(best['test_share_in_band'])} of D_test's states lie in the band (in the "
            f"lowest {_pct(worst['test_share_in_band'])}), and the in-band precision there is "
            f"{_pct(best['final_precision_in'])} ({_pct(worst['final_precision_in'])}): "
            f"{reading}."
        )
    failed = int(summary["failed"].sum()) if "failed" in summary else 0
    if failed:
        lines.append(f"- {failed} runs failed and are left out (the table's error column).")
    return "\n".join(lines)


_INPUT_FIELD = "dqn.network.image_input"
_NOISE_FIELD = "env.arm.position_noise"
_DELTA_FIELD = "env.arm.delta"
_GAMMA_FIELD = "dqn.gamma"


def factor_findings(
    summary: Any,
    metric: str = "final_precision",
    *,
    delta: float | None = None,
    gamma: float | None = None,
) -> str:
    """Chapter 8: the map's crossed factors, read cell against cell.

    ``delta`` and ``gamma`` are the preset's (the map's most frequent values when None).

    For each step δ at which the map has the raw image and another input (same γ, exact arm):
    the other input's ``metric`` against the raw image's, the difference and whether their
    intervals overlap; for each position noise of the arm (same δ and γ, raw image): the
    ``metric`` against the exact arm's. Says so where the map lacks these factors.
    """
    if summary is None or len(summary) == 0:
        return "- The map has not run: no cell to read."
    columns = set(summary.columns)
    if not {_INPUT_FIELD, _DELTA_FIELD} <= columns:
        return (
            "- This map holds no crossed factors (the input and the arm's noise): run the "
            "current `sweeps/conditions-map.toml`."
        )
    summary = summary.copy()  # a map that does not vary gamma or the noise holds one of each
    if _GAMMA_FIELD not in columns:
        summary[_GAMMA_FIELD] = np.nan if gamma is None else gamma
    if _NOISE_FIELD not in columns:
        summary[_NOISE_FIELD] = 0.0
    if summary[_GAMMA_FIELD].isna().all():
        summary[_GAMMA_FIELD] = 0.0
    gamma = summary[_GAMMA_FIELD].mode().iloc[0] if gamma is None else gamma
    base = summary[summary[_GAMMA_FIELD] == gamma]

    def iv(row: Any) -> str:
        lo, hi = row[f"{metric} low"], row[f"{metric} high"]
        if np.isnan(lo):
            return _pct(row[metric])
        return f"{_pct(row[metric])} [{_pct(lo)}, {_pct(hi)}]"

    def apart(a: Any, b: Any) -> bool:
        return bool(
            a[f"{metric} low"] > b[f"{metric} high"] or b[f"{metric} low"] > a[f"{metric} high"]
        )

    exact = base[base[_NOISE_FIELD] == 0.0]
    lines = []
    for step, at in exact.groupby(_DELTA_FIELD, sort=True):
        raw = at[at[_INPUT_FIELD] == "raw"]
        others = at[at[_INPUT_FIELD] != "raw"]
        if len(raw) != 1 or len(others) == 0:
            continue
        r = raw.iloc[0]
        parts = [
            f"{o[_INPUT_FIELD]} {iv(o)} ({(o[metric] - r[metric]) * 100:+.1f} points, "
            + (
                "one seed: no interval"
                if np.isnan(o[f"{metric} low"]) or np.isnan(r[f"{metric} low"])
                else "intervals apart"
                if apart(o, r)
                else "intervals overlap"
            )
            + ")"
            for _, o in others.iterrows()
        ]
        lines.append(f"- δ = {step:g} rad: raw {iv(r)}; " + "; ".join(parts) + ".")
    if lines:
        lines.insert(
            0, f"- **The input at each step** ({metric.replace('_', ' ')}, γ = {gamma:g}):"
        )
    delta0 = summary[_DELTA_FIELD].mode().iloc[0] if delta is None else delta
    noisy = base[(base[_DELTA_FIELD] == delta0) & (base[_INPUT_FIELD] == "raw")]
    noisy = noisy.sort_values(_NOISE_FIELD)
    if len(noisy) > 1 and (noisy[_NOISE_FIELD] == 0.0).any():
        r0 = noisy[noisy[_NOISE_FIELD] == 0.0].iloc[0]
        parts = [
            f"{row[_NOISE_FIELD]:g} rad {iv(row)} ({(row[metric] - r0[metric]) * 100:+.1f})"
            for _, row in noisy.iterrows()
            if row[_NOISE_FIELD] > 0
        ]
        lines.append(
            f"- **The arm's position noise** (raw image, δ = {delta0:g} rad): exact arm "
            f"{iv(r0)}; " + "; ".join(parts) + "."
        )
    return "\n".join(lines) if lines else "- The map holds no crossed cells yet."


def map_closed_loop_findings(result: dict[str, Any] | None, summary: Any = None) -> str:
    """Chapter 8: the map's cells in closed loop (:mod:`sfdqn.experiments.map_closed_loop`).

    Names the cell whose SFDQN keeps the largest share of steps in the band, its paired
    difference to the proportional controller, the cells where SFDQN is not measurably behind it
    (the difference's interval reaches 0), and, with the map's ``summary``, how the cell with the
    highest offline precision does in closed loop; or how to run the study.
    """
    if result is None:
        return (
            "- The map's closed loop has not run here: `sfdqn map-closed-loop --workers 2` "
            "(after the map) fills this part."
        )
    cells = result["cells"]

    def where(cell: dict[str, Any]) -> str:
        return _fields_in_words(cell["fields"])

    iv = _iv_dict

    best = max(cells, key=lambda c: c["sfdqn"]["estimate"])
    level = [c for c in cells if c["difference"]["high"] >= 0.0]
    lines = [
        f"- Highest closed-loop share in band of SFDQN: {iv(best['sfdqn'])} at {where(best)}; "
        f"the proportional controller there {iv(best['proportional'])}, the paired difference "
        f"{iv(best['difference'])} ({best['pairs']} surface-world pairs, "
        f"{len(best['policy_seeds'])} training seeds).",
        "- Cells where SFDQN is not measurably behind the proportional controller: "
        + ("; ".join(where(c) for c in level) if level else "none")
        + f" (of {len(cells)}).",
    ]
    if summary is not None and len(summary):
        top = summary.loc[summary["final_precision"].idxmax()]
        match = [c for c in cells if c["point"] == int(top["point"])]
        if match:
            c = match[0]
            lines.append(
                f"- The cell with the highest offline precision ({where(c)}, final "
                f"{_pct(top['final_precision'])}) keeps {iv(c['sfdqn'])} of its steps in the "
                f"band in closed loop, {c['difference']['estimate'] * 100:+.1f} points against "
                "the proportional controller: "
                + (
                    "a higher offline score does not make a better controller."
                    if c["difference"]["high"] < 0
                    else "there it matches the simple controller."
                )
            )
    return "\n".join(lines)


def map_real_findings(result: dict[str, Any] | None, rules: ClaimRules = ClaimRules()) -> str:
    """Chapter 8: the map's cells on the real presses (``map_closed_loop.map_real_frames``).

    Names the cell whose final policies score the highest class-balanced precision on the real
    presses, that score's interval, the same policies on simulated states of the same
    ContactRate, and whether the real-frame goal (``precision_target``, within 5 points of the
    simulated figure) is met in any cell; or how to run the study.
    """
    if result is None:
        return (
            "- The map's real-frame scores have not run here: `sfdqn map-closed-loop` (after "
            "the map) fills this part."
        )
    cells = result["cells"]

    def where(cell: dict[str, Any]) -> str:
        return _fields_in_words(cell["fields"])

    iv = _iv_dict

    def real(c: dict[str, Any]) -> dict[str, Any]:
        return c["real"]["balanced_precision"]

    def sim(c: dict[str, Any]) -> dict[str, Any]:
        return c["simulated-real"]["balanced_precision"]

    best = max(cells, key=lambda c: real(c)["estimate"])
    met = [
        c
        for c in cells
        if real(c)["estimate"] >= rules.precision_target
        and sim(c)["estimate"] - real(c)["estimate"] <= 0.05
    ]
    lines = [
        f"- Highest class-balanced precision on the real presses: {iv(real(best))} at "
        f"{where(best)}; the same policies on simulated states of the same ContactRate "
        f"{iv(sim(best))} ({len(cells)} cells, final weights).",
        f"- At or above {_pct(rules.precision_target)} on the real presses and within 5 points "
        "of simulation, on the means of the cells' seeds (readings: the goal's verdict needs "
        "more seeds, see the input section): "
        + ("; ".join(where(c) for c in met) if met else "no cell")
        + ".",
    ]
    with_joints = [c for c in cells if c.get("joints")]
    if with_joints:

        def at(c: dict[str, Any], offset: float) -> dict[str, Any] | None:
            rows = [j for j in c["joints"] if np.isclose(j["offset"], offset)]
            return rows[0] if rows else None

        offsets = [j["offset"] for j in with_joints[0]["joints"] if j["offset"] > 0]
        shown = [c for c in with_joints if c is best or c in met]
        parts = []
        for c in shown:
            steps = "; ".join(
                f"{o:g} rad: {_pct(r['agreement']['estimate'])} of the actions kept, "
                f"class-balanced {_pct(r['balanced_precision']['estimate'])}"
                for o in offsets
                if (r := at(c, o)) is not None
            )
            parts.append(f"{where(c)} ({steps})")
        far = at(best, max(offsets)) if offsets else None
        leans = far is not None and far["agreement"]["estimate"] < 0.5
        lines.append(
            "- **Joints away from the training mean** (joint 3 or 4 moved up or down by each "
            "offset; the joints' training spread is about 0.01 rad): "
            + "; ".join(parts)
            + (
                ". The best cell's policies change most of their actions when the joints read "
                f"{max(offsets):g} rad away: they lean on the joints, and a robot whose readings "
                "lie far outside the training range should expect the lower figures."
                if leans
                else ". Most actions survive even the largest offset."
            )
        )
    return "\n".join(lines)


def gap_answer(
    results: dict[str, Any], summary: Any = None, inputs: Any = None, loop: Any = None
) -> str:
    """Chapter 8: which of objective, representation, data and learner the gap to ~80 % is in.

    Reads the optimal-Q ceiling (objective), the tabular learner against the 2-conv network
    (representation), the offline alternatives (learner) and, when ``summary`` (the conditions
    map's :func:`~sfdqn.experiments.sweep.summarise_sweep`) is given, the map's best cell
    (data); with ``inputs`` (:func:`sfdqn.experiments.inputs.stored_input_study`), what the
    network's input changes (representation); with ``loop`` (the map in closed loop,
    :func:`sfdqn.experiments.map_closed_loop.map_closed_loop`), what it changes in control.
    Each line says what its numbers show on this run; nothing is asserted without one.
    """
    lines = []
    curves = results.get("learning_curves", {})
    net = (
        final_interval(curves["shallow"]["precision"], "answer/shallow")
        if "shallow" in curves
        else None
    )
    ceiling = results.get("ceiling")
    if ceiling:
        exp = ceiling["eq2_greedy"]["paper"]["expected"]
        best = ceiling["eq2_greedy"]["paper"]["best"]
        caps = exp["precision"] < _PAPER_PRECISION
        lines.append(
            f"- **Objective.** A perfect learner of Eq. 2 scores {_pct(exp['precision'])} on the "
            f"paper's metric when it breaks its ties at random and {_pct(best['precision'])} only "
            "if every tie goes to an 'unchanged' action: "
            + (
                "Eq. 2 alone does not lead to the paper's ~80 % on this D_test; a learner must "
                "also prefer staying still among actions Eq. 2 pays the same."
                if caps
                else "Eq. 2 allows the paper's ~80 % on this D_test."
            )
        )
    fitted = _fitted_row(results)
    if net is not None and fitted is not None:
        gap = fitted["precision"] - net.estimate
        lines.append(
            f"- **Representation.** On the same D_train units, a table over ContactRate "
            f"reaches {_pct(fitted['precision'])} and the 2-conv network {_iv(net)}: "
            + (
                f"the network loses {100 * gap:.0f} points that the objective and the data allow."
                if gap > _CLEAR_GAP
                else "the network is not the limit."
            )
        )
    if inputs is not None and {"raw", "mask"} <= set(inputs["kinds"]):
        sim = {k: inputs["summary"][k]["sim"] for k in ("raw", "mask")}

        def est(kind: str, when: str) -> float:
            return float(sim[kind][when]["precision"]["estimate"])

        lines.append(
            f"- **Input.** The same network and schedule on the thresholded mask instead of the "
            f"raw frame ({len(inputs['seeds'])} seeds): final {_pct(est('mask', 'final'))} "
            f"against {_pct(est('raw', 'final'))}, best weights {_pct(est('mask', 'best'))} "
            f"against {_pct(est('raw', 'best'))}: "
            + (
                'how the paper\'s "preprocessed image" is read is a large part of the gap.'
                if est("mask", "final") - est("raw", "final") > _CLEAR_GAP
                else "the input is not what holds the network back."
            )
        )
    alts = results.get("offline_alternatives", {})
    if alts:
        finals = {
            name: final_interval(c["precision"], f"answer/{name}") for name, c in alts.items()
        }
        top = max(finals, key=lambda k: finals[k].estimate)
        parts = "; ".join(f"{n} {_iv(iv)}" for n, iv in finals.items())
        others = [iv for n, iv in finals.items() if n != top]
        clear = all(
            finals[top].has_interval and iv.has_interval and finals[top].low > iv.high
            for iv in others
        )
        lines.append(
            f"- **Learner.** The offline alternatives on the same data end at {parts}: "
            + (
                f"{top} is clearly above the others."
                if clear and others
                else f"{top} is highest, but the intervals overlap: no update rule is clearly "
                "better."
            )
        )
    if summary is not None and len(summary):
        row = summary.loc[summary["final_precision"].idxmax()]
        hi = row["final_precision high"]
        reach = np.isfinite(hi) and hi >= _PAPER_PRECISION
        share = row.get("test_share_in_band", np.nan)
        ours = results.get("test_class_shares", [np.nan, np.nan, np.nan])[1]

        def one(x: float) -> str:
            return f"{100 * x:.1f} %"

        text = (
            f"- **Data.** Across the map shown above the highest final precision is "
            f"{one(row['final_precision'])} [{one(row['final_precision low'])}, {one(hi)}] "
            f"({_cell_label(row)}), with "
            f"{_pct(share)} of its D_test in the band (the book's D_test: {_pct(ours)}): "
        )
        if reach:
            low = row["final_precision low"]
            text += (
                "its interval lies above the paper's ~80 %."
                if np.isfinite(low) and low > _PAPER_PRECISION
                else "its interval reaches the paper's ~80 %."
            )
        else:
            text += "no cell's interval reaches the paper's ~80 %"
            if np.isfinite(share) and np.isfinite(ours) and share < ours - _CLEAR_GAP:
                text += (
                    "; the best cell holds fewer in-band states, the class the paper's rule "
                    "judges hardest."
                )
            else:
                text += "."
        lines.append(text)
    elif summary is None:
        lines.append(
            "- **Data.** The conditions map has not run here (`sfdqn sweep "
            "sweeps/conditions-map.toml`)."
        )
    if loop is not None:
        lines.append(_control_line(loop))
    return "\n".join(lines) if lines else "- Nothing to read in these results."


def _iv_dict(d: dict[str, Any]) -> str:
    """A stored interval (``estimate``, ``low``, ``high``) as "50 % [40 %, 60 %]".

    The estimate alone where the interval is missing (None, or NaN: one seed).
    """
    lo, hi = d["low"], d["high"]
    if lo is None or hi is None or not (np.isfinite(lo) and np.isfinite(hi)):
        return _pct(d["estimate"])
    return f"{_pct(d['estimate'])} [{_pct(lo)}, {_pct(hi)}]"


def _fields_in_words(fields: dict[str, Any]) -> str:
    """A map cell's varying fields as "env.arm.delta = 0.001, dqn.network.image_input = mask"."""
    return ", ".join(
        f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in fields.items()
    )


def _points(x: float) -> str:
    """``|x|`` in percentage points, whole: "1 point", "54 points"."""
    n = round(abs(x) * 100)
    return f"{n} point" if n == 1 else f"{n} points"


def _cell_label(row: Any) -> str:
    """A map cell in words: its step and discount, and its input and arm where not the book's."""
    parts = [f"delta = {row[_DELTA_FIELD]:g} rad"]
    if _GAMMA_FIELD in row:
        parts.append(f"gamma = {row[_GAMMA_FIELD]:g}")
    if _INPUT_FIELD in row and row[_INPUT_FIELD] != "raw":
        parts.append(f"input {row[_INPUT_FIELD]}")
    if _NOISE_FIELD in row and row[_NOISE_FIELD] > 0:
        parts.append(f"position noise {row[_NOISE_FIELD]:g} rad")
    return ", ".join(parts)


def _control_line(loop: dict[str, Any]) -> str:
    """The gap answer's control line: each input at the map's most common step, in closed loop."""
    cells = [c for c in loop["cells"] if c["fields"].get(_NOISE_FIELD, 0.0) == 0.0]
    deltas = [c["fields"].get(_DELTA_FIELD) for c in cells]
    delta = max(set(deltas), key=deltas.count)
    gammas = [
        c["fields"].get(_GAMMA_FIELD) for c in cells if c["fields"].get(_DELTA_FIELD) == delta
    ]
    gamma = max(set(gammas), key=gammas.count)
    here = [
        c
        for c in cells
        if c["fields"].get(_DELTA_FIELD) == delta and c["fields"].get(_GAMMA_FIELD) == gamma
    ]
    by_input = {c["fields"].get(_INPUT_FIELD, "raw"): c for c in here}
    if not by_input:
        return "- **Control.** The map's closed loop holds no cell at one step to compare."

    def share(c: dict[str, Any]) -> str:
        return _iv_dict(c["sfdqn"])

    prop = next(iter(by_input.values()))["proportional"]["estimate"]
    best = max(by_input, key=lambda k: by_input[k]["sfdqn"]["estimate"])
    return (
        f"- **Control.** In closed loop at delta = {delta:g} rad (share of steps in the band, "
        "chapter 7's surfaces and worlds): "
        + "; ".join(f"{k} {share(c)}" for k, c in by_input.items())
        + f"; the proportional controller {_pct(prop)}. The network that reads "
        f"{_INPUT_NAMES.get(best, best)} comes "
        f"{_points(by_input[best]['difference']['estimate'])} "
        + ("below" if by_input[best]["difference"]["estimate"] < 0 else "above")
        + " it"
        + (
            f", {_points(lift)} above the raw frame's network: the input decides the "
            "control as well as the offline score."
            if "raw" in by_input
            and (lift := by_input[best]["sfdqn"]["estimate"] - by_input["raw"]["sfdqn"]["estimate"])
            > _CLEAR_GAP
            else "."
        )
    )


_NOT_PAPER = {"centred_mask", "disc"}
"""Inputs that are remedies for a real sensor, not readings of the paper's "preprocessed image"."""

_INPUT_NAMES = {
    "raw": "the raw gray frame",
    "difference": "the background-subtracted image |I - B|",
    "mask": "the thresholded mask",
    "centred_mask": "the thresholded mask centred on its contact",
    "disc": "the mask's area drawn as a disc",
}


def input_findings(study: dict[str, Any] | None, rules: ClaimRules = ClaimRules()) -> str:
    """Chapter 8's reading of the network-input study (:mod:`sfdqn.experiments.inputs`).

    Names, for each input, the final and the best (chosen on D_val) paper precision on D_test
    with their intervals over seeds, which input the precision claim's own rule (final within
    ``precision_target`` ± ``precision_tolerance``) accepts, and the class-balanced precision on
    the real presses; or says how to run the study when it has not run.
    """
    if study is None:
        return (
            "- The input study has not run here: `sfdqn input-study --preset "
            "companion` (about 6 minutes on the 2-core machine) fills this section."
        )
    s, kinds = study["summary"], list(study["kinds"])

    iv = _iv_dict

    def value(kind: str, where: str, when: str, metric: str) -> dict[str, Any]:
        return s[kind][where][when][metric]

    lo = rules.precision_target - rules.precision_tolerance
    hi = rules.precision_target + rules.precision_tolerance
    passes = [
        k
        for k in kinds
        if (d := value(k, "sim", "final", "precision"))["low"] is not None
        and d["low"] <= hi
        and d["high"] >= lo
    ]
    top = max(kinds, key=lambda k: value(k, "sim", "final", "precision")["estimate"])
    real_top = max(kinds, key=lambda k: value(k, "real", "final", "balanced_precision")["estimate"])
    n, steps = len(study["seeds"]), int(study["num_steps"])
    lines = [
        f"- **In simulation** ({n} seeds each, M = {steps:,}), final paper precision on D_test: "
        + "; ".join(f"{k} {iv(value(k, 'sim', 'final', 'precision'))}" for k in kinds)
        + ". With the best weights (chosen on D_val): "
        + "; ".join(f"{k} {iv(value(k, 'sim', 'best', 'precision'))}" for k in kinds)
        + ".",
        f"- The highest final precision comes with {_INPUT_NAMES.get(top, top)}. The precision "
        f"claim's rule (final within {_pct(rules.precision_target)} ± "
        f"{_pct(rules.precision_tolerance)}) accepts "
        + (
            ", ".join(
                k + (" (not a reading of the paper)" if k in _NOT_PAPER else "") for k in passes
            )
            if passes
            else "none of the inputs"
        )
        + ".",
        "- **On the real presses** (class-balanced precision of the final weights, the mean of "
        "the per-class precisions): "
        + "; ".join(f"{k} {iv(value(k, 'real', 'final', 'balanced_precision'))}" for k in kinds)
        + f". The best transfer comes with {_INPUT_NAMES.get(real_top, real_top)}. With "
        f"{n} seed{'s' if n != 1 else ''} these are readings, not the goal's verdict: its rule "
        "asks for more seeds (the next section).",
    ]
    if all("sets" in s[k] for k in kinds):

        def balanced(k: str, where: str) -> dict[str, Any]:
            return s[k]["sets"][where]["final"]["balanced_precision"]

        gaps = {
            k: balanced(k, "simulated-real")["estimate"] - balanced(k, "real")["estimate"]
            for k in kinds
        }
        lines.append(
            "- **Real against simulated states of the same ContactRate** (the D_test state "
            "nearest to each press, class-balanced, final weights): "
            + "; ".join(
                f"{k} {iv(balanced(k, 'simulated-real'))} in simulation, "
                f"{gaps[k] * 100:+.1f} points above real"
                for k in kinds
            )
            + ". On the semi-real set (each press scaled toward and away from the real "
            "background, which adds states below and above the band): "
            + "; ".join(f"{k} {iv(balanced(k, 'semi-real'))}" for k in kinds)
            + ". Within 5 points of simulated: "
            + (
                ", ".join(k for k in kinds if gaps[k] <= 0.05)
                if any(gaps[k] <= 0.05 for k in kinds)
                else "none"
            )
            + "."
        )
    if "mask" in kinds:
        lines.append(
            "- Why the mask helps: its non-zero pixels are ContactRate itself (Eq. 1), so that "
            "input hands the network the very quantity the paper's rule of proper actions is "
            "defined on, free of the sensor's own background; the raw frame carries it only as "
            "a faint change of shading against one gel's look."
        )
    return "\n".join(lines)


def transfer_findings(
    study: dict[str, Any] | None,
    real_rates: Any = None,
    reward: Any = None,
    rules: Any = None,
) -> str:
    """Chapter 8: the real-frame goal's verdict for each input of the longer input study.

    ``study`` is :func:`sfdqn.experiments.inputs.input_study`'s result over many seeds; each
    input is judged by :func:`sfdqn.experiments.transfer.transfer_verdict` with ``rules``
    (:class:`~sfdqn.experiments.transfer.TransferRules`, the defaults when None). Names the
    verdict, the seeds whose policy fails on the real presses outright (plain precision below
    a random policy's third) and what the default input is. With ``real_rates`` (the presses'
    ContactRates) and ``reward`` (the :class:`~sfdqn.config.RewardConfig` of the band), it also
    says how close the presses outside the band lie to its edges.
    """
    from sfdqn.experiments.transfer import TransferRules, transfer_verdict
    from sfdqn.networks import NetworkConfig

    rules = TransferRules() if rules is None else rules
    if study is None:
        return (
            "- The longer study has not run here: `sfdqn input-study --preset "
            "companion --kinds centred_mask disc --seeds 0 1 2 3 4 5 6 7 8 9` (about 10 minutes "
            "on the 2-core machine) fills this part."
        )
    from dataclasses import replace

    from sfdqn.metrics import BAND_CLASSES

    default = NetworkConfig().image_input
    other = "best" if rules.weights == "final" else "final"
    verdicts: dict[str, dict[str, dict[str, Any]]] = {}  # kind -> weights -> verdict
    lines = []
    for kind in study["kinds"]:
        runs = study["runs"][kind]
        out = transfer_verdict(runs, rules)
        verdicts[kind] = {rules.weights: out}
        scores = [r["real"][rules.weights] for r in runs]
        sim = [s["sets"]["simulated-real"]["balanced_precision"] for s in scores]
        failed = [i for i, s in enumerate(scores) if s["precision"] < 1 / 3]
        if failed:
            rest = [i for i in range(len(runs)) if i not in failed]
            seeds = ", ".join(str(runs[i]["seed"]) for i in failed)
            s_fail = float(np.mean([sim[i] for i in failed]))
            tail = (
                f" {len(failed)} of {len(runs)} seeds {'fails' if len(failed) == 1 else 'fail'} "
                f"on the real presses outright (plain precision below a random policy's 33 %: "
                f"seed{'s' if len(failed) != 1 else ''} {seeds}); on the simulated states of "
                f"the same ContactRate {'it scores' if len(failed) == 1 else 'they score'} "
                f"{_pct(s_fail)}"
                + (
                    f" against {_pct(float(np.mean([sim[i] for i in rest])))} for the others."
                    if rest
                    else "."
                )
            )
        else:
            tail = " No seed fails on the real presses outright."
        per_class = []
        for c in range(len(BAND_CLASSES)):
            values = [
                s["class_precision"][c] for s in scores if s["class_precision"][c] is not None
            ]
            per_class.append(_pct(float(np.mean(values))) if values else "–")
        classes = ", ".join(f"{n} {p}" for n, p in zip(BAND_CLASSES, per_class, strict=True))
        has_other = all(other in r["real"] for r in runs)
        alt = transfer_verdict(runs, replace(rules, weights=other)) if has_other else None
        if alt is not None:
            verdicts[kind][other] = alt
        mark = " (the default, `NetworkConfig().image_input`)" if kind == default else ""
        plain = [float(s["precision"]) for s in scores]
        lines.append(
            f"- **{kind}**{mark}: {out['reading']}. Per class on the real presses (mean over "
            f"seeds): {classes}; plain precision {_pct(float(np.mean(plain)))} (seeds "
            f"{_pct(min(plain))} to {_pct(max(plain))}).{tail}"
            + (
                f" A reading, not the verdict: with the {other} weights"
                + (" (chosen on the simulated D_val)" if other == "best" else "")
                + f", {alt['reading']}."
                if alt is not None
                else ""
            )
        )
    if {"final", "best"} <= set(verdicts.get(default, {})):
        final, best = verdicts[default]["final"], verdicts[default]["best"]
        lines.append(
            f"- **What a hardware user should expect**: a policy on the default input "
            f"({_INPUT_NAMES.get(default, default)}) scores a class-balanced precision of "
            f"{_pct(best['real']['estimate'])} on these presses with the weights chosen on the "
            f"simulated D_val, and {_pct(final['real']['estimate'])} with the final ones; "
            "deploy the former. "
            + (
                "It sees ContactRate and the joints and nothing of the contact's shape, so it "
                "cannot use the shape to choose between the two joints. An input that keeps the "
                "shape needs a simulated contact that looks like a real press, which this "
                "simulator's does not: that is what is still open."
                if default == "disc"
                else ""
            )
        )
    if real_rates is not None and reward is not None:
        rates = np.asarray(real_rates, dtype=np.float64)
        below = rates[rates < reward.cr_min]
        above = rates[rates > reward.cr_max]
        inside = len(rates) - len(below) - len(above)
        parts = []
        if len(below):
            parts.append(
                f"the {len(below)} below at ContactRate {below.min():.1f}-{below.max():.1f} "
                f"(bound {reward.cr_min:g})"
            )
        if len(above):
            parts.append(
                f"the {len(above)} above at {above.min():.1f}-{above.max():.1f} (bound "
                f"{reward.cr_max:g})"
            )
        steps = [1 / (3 * n) for n in (len(below), len(above)) if n]
        lines.append(
            f"- Read the scores with the real set's make-up in mind: the class-balanced precision "
            f"weighs the {len(below)} presses below and the {len(above)} above the band as much "
            f"as the {inside} in it, so one press moves a seed's score by up to "
            f"{max(steps):.2f}; "
            + " and ".join(parts)
            + ". The presses outside the band lie close to its edges, where a policy must tell "
            f"ContactRate 41 from 39. A constant action proper in the band scores a plain "
            f"precision of {_pct(inside / len(rates))} on this set and a class-balanced one of "
            f"{_pct(1 / sum(n > 0 for n in (len(below), inside, len(above))))}: a policy "
            "below that plain precision chooses worse than it inside the band, whatever its "
            "class-balanced score."
        )
    return "\n".join(lines)


def contact_location_findings(real: Any, sim: Any) -> str:
    """Chapter 8: where the real and the simulated contacts lie on the 48 x 64 image.

    ``real`` and ``sim`` are the (n, 2) mask centroids of
    :func:`sfdqn.experiments.inputs.contact_centroids`. Names both ranges and how many real
    presses lie outside the simulated range.
    """
    real, sim = np.asarray(real, dtype=np.float64), np.asarray(sim, dtype=np.float64)
    if len(real) == 0 or len(sim) == 0:
        return "- No contact to locate."
    lo, hi = sim.min(axis=0), sim.max(axis=0)
    outside = int(np.sum(np.any((real < lo) | (real > hi), axis=1)))
    return (
        f"- **Where the contacts lie** (the mask's centroid, row and column of the 48 x 64 "
        f"image): the {len(real)} real presses at rows {real[:, 0].min():.0f}-"
        f"{real[:, 0].max():.0f}, columns {real[:, 1].min():.0f}-{real[:, 1].max():.0f}; the "
        f"{len(sim):,} simulated states near the band at rows {lo[0]:.0f}-{hi[0]:.0f}, columns "
        f"{lo[1]:.0f}-{hi[1]:.0f}. {outside} of the {len(real)} real presses lie outside the "
        "simulated range: there the network reads a contact where it has never seen one, which "
        "the centred mask removes by construction."
    )


def sensor_findings(
    study: dict[str, Any] | None,
    randomized: dict[str, Any] | None,
    rules: ClaimRules = ClaimRules(),
) -> str:
    """Chapter 8: the input study on the randomised simulated sensor, beside the preset's.

    For each input both studies hold, the final paper precision on D_test (each on its own
    simulated data) and the class-balanced precision on the real presses, from the preset's
    sensor and from :meth:`~sfdqn.sim.gelsight.GelSightConfig.randomized`; or how to run the
    randomised study when it has not run.
    """
    if randomized is None or study is None:
        return (
            "- The randomised-sensor study has not run here: `sfdqn input-study "
            "--preset companion --sensor randomized` (a new dataset, then the same runs, about "
            "7 minutes on the 2-core machine) fills this part."
        )
    kinds = [k for k in study["kinds"] if k in randomized["kinds"]]

    def est(result: dict[str, Any], kind: str, where: str, metric: str) -> float:
        return float(result["summary"][kind][where]["final"][metric]["estimate"])

    iv = _iv_dict

    rows = []
    for k in kinds:
        real = randomized["summary"][k]["real"]["final"]["balanced_precision"]
        delta = est(randomized, k, "real", "balanced_precision") - est(
            study, k, "real", "balanced_precision"
        )
        rows.append(
            f"{k}: simulation {_pct(est(study, k, 'sim', 'precision'))} → "
            f"{_pct(est(randomized, k, 'sim', 'precision'))}, real (class-balanced) "
            f"{_pct(est(study, k, 'real', 'balanced_precision'))} → {iv(real)} "
            f"({delta * 100:+.1f} points)"
        )
    best = max(kinds, key=lambda k: est(randomized, k, "real", "balanced_precision"))
    top = est(randomized, best, "real", "balanced_precision")
    return "\n".join(
        [
            "- **Trained on the randomised sensor** (final weights, preset's sensor → "
            "randomised): " + "; ".join(rows) + ".",
            f"- The best real-frame score with the randomised sensor comes with "
            f"{_INPUT_NAMES.get(best, best)}: {_pct(top)}, "
            + (
                "at or above"
                if top >= rules.precision_target
                else f"{(rules.precision_target - top) * 100:.0f} points short of"
            )
            + f" the goal's {_pct(rules.precision_target)} ({len(randomized['seeds'])} seeds: a "
            "reading, not the goal's verdict, which the next section gives for the preset's "
            "sensor).",
        ]
    )


def image_only_findings(
    study: dict[str, Any] | None,
    image_only: dict[str, Any] | None,
    rules: ClaimRules = ClaimRules(),
) -> str:
    """Chapter 8: the input study's networks without their joint input, beside Fig. 5's.

    For each input both studies hold, the final paper precision on D_test and the
    class-balanced precision on the real presses with and without the joints; or how to run the
    image-only study when it has not run.
    """
    if image_only is None:
        return (
            "- The image-only variant has not run here: `sfdqn input-study "
            "--preset companion --kinds raw mask centred_mask --image-only` (about 5 minutes) "
            "fills it."
        )
    kinds = [k for k in image_only["kinds"] if study is not None and k in study["kinds"]]
    if not kinds:
        return "- The image-only study holds no input that the input study also holds."

    def est(result: dict[str, Any], kind: str, where: str, metric: str) -> float:
        return float(result["summary"][kind][where]["final"][metric]["estimate"])

    parts, changes = [], []
    for k in kinds:
        sim_with, sim_without = (
            est(study, k, "sim", "precision"),
            est(image_only, k, "sim", "precision"),
        )
        real_with = est(study, k, "real", "balanced_precision")
        real_without = est(image_only, k, "real", "balanced_precision")
        parts.append(
            f"{k}: D_test {_pct(sim_without)} without the joints against {_pct(sim_with)} with "
            f"them, real presses (class-balanced) {_pct(real_without)} against {_pct(real_with)}"
        )
        changes.append(real_without - real_with)
    verdict = (
        "dropping the joints helps the transfer"
        if min(changes) > _CLEAR_GAP
        else "dropping the joints hurts the transfer"
        if max(changes) < -_CLEAR_GAP
        else "the joints make no clear difference on the real presses"
    )
    lo = rules.precision_target - rules.precision_tolerance
    hi = rules.precision_target + rules.precision_tolerance
    accepted = [
        k
        for k in image_only["kinds"]
        if (d := image_only["summary"][k]["sim"]["final"]["precision"])["low"] is not None
        and d["low"] <= hi
        and d["high"] >= lo
    ]
    rule = (
        f" The precision claim's rule (final within {_pct(rules.precision_target)} ± "
        f"{_pct(rules.precision_tolerance)}) accepts the image-only " + ", ".join(accepted) + "."
        if accepted
        else ""
    )
    return (
        f"- **Without the joints** (the image-only network, `joint_units = 0`, "
        f"{len(image_only['seeds'])} seeds): " + "; ".join(parts) + f". So {verdict}." + rule
    )
