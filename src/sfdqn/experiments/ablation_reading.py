"""Chapter 8's readings of its ablations: the literal network, the learner sweep, seed tables.

Each function takes a study's result (:func:`sfdqn.experiments.ablations.network_ablation`'s
rows, the learner sweep's summary) and returns Markdown whose every comparison is computed from
it; intervals print with :func:`sfdqn.intervals.format_interval`. :func:`seed_table` is the
table of runs compared over a few seeds: each value with its interval and, with
:data:`SHOW_SEEDS` seeds or fewer, the seeds' own values.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from sfdqn.experiments.ablations import NetworkRow
from sfdqn.intervals import Interval, bootstrap_interval, format_interval
from sfdqn.seeding import rng

if TYPE_CHECKING:
    import pandas as pd

    from sfdqn.experiments.store import TrainRecord

__all__ = ["SHOW_SEEDS", "learner_findings", "network_findings", "seed_cell", "seed_table"]

SHOW_SEEDS: int = 3
"""With this many seeds or fewer a cell shows the seeds' own values beside the interval: a
bootstrap over so few values covers the truth well below 95 % (appendix C measures it)."""


def seed_cell(values: Sequence[float], name: str, digits: int = 3) -> str:
    """``0.276 [0.209, 0.382] (seeds 0.236, 0.209, 0.382)``: mean, interval, the seeds' values.

    The interval is the book's percentile bootstrap, from the generator named ``name``
    (``rng(0, "findings/<name>")``, as :func:`sfdqn.experiments.reading.final_interval`); the
    seeds' values are listed when there are :data:`SHOW_SEEDS` or fewer. NaN values (unfinished
    seeds) are left out and counted.

    Raises:
        ValueError: No finite value.
    """
    x = np.asarray(values, dtype=np.float64)
    finite = x[np.isfinite(x)]
    if finite.size == 0:
        raise ValueError(f"seed_cell({name!r}): no finite value among {len(x)}")
    iv = bootstrap_interval(finite, rng(0, f"findings/{name}"))
    text = format_interval(iv, "number", digits)
    if finite.size <= SHOW_SEEDS and iv.has_interval:
        text += " (seeds " + ", ".join(f"{v:.{digits}f}" for v in finite) + ")"
    if finite.size < x.size:
        text += f"; {x.size - finite.size} unfinished"
    return text


def seed_table(runs: Mapping[str, Sequence[TrainRecord]], name: str) -> pd.DataFrame:
    """One row per set of runs: seeds, final and final true precision, best precision, time.

    Each metric over the set's seeds is a :func:`seed_cell` (interval, and the seeds' values with
    three seeds or fewer); *final* is the mean of the last
    :data:`sfdqn.metrics.FINAL_EVALUATIONS` evaluations, as on every page. ``name`` names the
    bootstrap's generators (with the row and the metric).
    """
    import pandas as pd

    from sfdqn.metrics import curve_final

    rows = {}
    for label, recs in runs.items():
        finals = [float(curve_final(np.asarray(r.precision))) for r in recs]
        trues = [float(curve_final(np.asarray(r.true_precision))) for r in recs]
        bests = [float(r.meta["best_precision"]) for r in recs]
        seconds = [float(r.meta.get("seconds_this_call", np.nan)) for r in recs]
        rows[label] = {
            "seeds": len(recs),
            "final precision": seed_cell(finals, f"{name}/{label}/final"),
            "final true precision": seed_cell(trues, f"{name}/{label}/true"),
            "best precision (chosen on D_val)": seed_cell(bests, f"{name}/{label}/best"),
            "seconds per run": round(float(np.nanmean(seconds)), 1) if recs else np.nan,
        }
    return pd.DataFrame(rows).T.rename_axis(index=name)


def _apart(a: Interval, b: Interval) -> str:
    """Interval ``a`` against ``b``: clearly above, clearly below (apart) or neither."""
    if a.low > b.high:
        return "clearly above"
    if a.high < b.low:
        return "clearly below"
    return "not clearly different from"


def network_findings(rows: Mapping[str, object]) -> str:
    """The literal stride-1 network against the strided default, in words.

    ``rows`` is :func:`~sfdqn.experiments.ablations.network_ablation`'s result (``"shallow"``
    and ``"shallow_literal"``). Each network's final paper precision with its 95 % bootstrap
    interval over seeds, which lies clearly above the other (intervals apart) or neither, and
    what each costs (weights, milliseconds a step).

    Raises:
        ValueError: A row is missing or malformed (the message names the field).
    """
    for name in ("shallow", "shallow_literal"):
        if name not in rows:
            raise ValueError(f"network ablation: the row {name!r} is missing")
    strided = NetworkRow.from_json(rows["shallow"], "network ablation.shallow")
    literal = NetworkRow.from_json(rows["shallow_literal"], "network ablation.shallow_literal")

    def final(row: NetworkRow, name: str) -> Interval:
        return bootstrap_interval(row.runs.final_precision, rng(0, f"findings/network/{name}"))

    s_iv, l_iv = final(strided, "shallow"), final(literal, "shallow_literal")
    verdict = _apart(l_iv, s_iv)
    ms = {n: 1000 * r.seconds / r.steps for n, r in (("s", strided), ("l", literal))}
    cost = f"{literal.parameters:,} weights against {strided.parameters:,}" + (
        f", {ms['l']:.1f} against {ms['s']:.1f} ms a step"
        if np.isfinite(ms["l"]) and np.isfinite(ms["s"])
        else ""
    )
    text = (
        f"- On this short protocol ({strided.steps:,} minibatch timeSteps, "
        f"{len(strided.runs.seeds)} seeds; not the paper's M), the literal stride-1 network ends "
        f"at {format_interval(l_iv, digits=0)} final paper precision and the strided default at "
        f"{format_interval(s_iv, digits=0)}: the literal network is {verdict} the strided one, "
        f"at {cost}."
    )
    if verdict == "clearly above":
        text += (
            " The strides cost precision here: the book's networks are strided for their cost, "
            "so its precisions are those of a cheaper network than Fig. 5 read literally, and "
            "the literal one might close part of the gap to the paper with the full M (not "
            "measured: it would cost more than the rest of the book)."
        )
    elif verdict == "clearly below":
        text += (
            " The strides do not cost precision here: the literal network, with far more "
            "weights to fit in the same steps, ends lower."
        )
    else:
        text += " At these seeds the strides neither clearly cost nor clearly buy precision."
    return text


def learner_findings(summary: pd.DataFrame | None) -> str:
    """Chapter 8's reading of ``sweeps/learner-readings.toml``: DQN and CQL in both readings.

    ``summary`` is :func:`~sfdqn.experiments.sweep.summarise_sweep`'s table with the fields
    ``dqn.cql_alpha`` and ``dqn.update``. For each update reading: each learner's final paper
    precision with its interval, and whether CQL's interval lies clearly above DQN's.
    """
    from sfdqn.intervals import CONFIDENCE, format_value

    if summary is None or len(summary) == 0:
        return "- The learner sweep has not run: no cell to read."

    def pct(x: float) -> str:
        return format_value(x, "percent", 0)

    def interval(row: pd.Series, metric: str = "final_precision") -> Interval:
        lo, hi = float(row[f"{metric} low"]), float(row[f"{metric} high"])
        n = int(row["seeds"]) if "seeds" in row.index else 1 if np.isnan(lo) else 2
        return Interval(float(row[metric]), lo, hi, n, CONFIDENCE)

    def value(row: pd.Series) -> str:
        return format_interval(interval(row), "percent", 0)

    lines = []
    for update in sorted(set(summary["dqn.update"])):
        rows = summary[summary["dqn.update"] == update].set_index("dqn.cql_alpha")
        if not {0.0} <= set(rows.index) or len(rows) < 2:
            continue
        dqn = rows.loc[0.0]
        for alpha, row in rows.drop(index=0.0).iterrows():
            verdict = _apart(interval(row), interval(dqn))
            lines.append(
                f"- {update.replace('_', ' ')} updates: CQL (alpha {alpha:g}) ends at "
                f"{value(row)} (true {pct(row['final_true_precision'])}), DQN at {value(dqn)} "
                f"(true {pct(dqn['final_true_precision'])}): CQL is {verdict} DQN; its best "
                f"evaluation (chosen on D_val) {pct(row['best_precision'])}."
            )
    return "\n".join(lines) if lines else "- The sweep holds no DQN point to compare with."
