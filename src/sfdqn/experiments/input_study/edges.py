"""Where each input's policies put the band's edges: the learned boundaries, read (chapter 11).

An input that carries ContactRate (the mask's pixel count, the disc) lets a policy draw two
boundaries on it: below the lower one its greedy action increases the contact, above the upper
one it decreases it (:func:`sfdqn.experiments.boundaries.switch_points`, stored per run as
:class:`~sfdqn.experiments.input_study.result.LearnedBoundaries`). Read against the band
[cr_min, cr_max] of Eq. 2 they say where a policy loses the paper's precision: Eq. 2 is
indifferent inside the band (every action that keeps the contact in it is paid the same), so a
lower boundary above cr_min calls a light in-band press "increase", which Eq. 2 pays as well as
staying and the paper's precision counts wrong.

:func:`threshold_findings` reads the other edge a real-frame score rests on: each press's class
is its own ContactRate at the threshold chapter 1 chose, so the study scores every policy again
with the threshold filter one grey level either way.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise
from typing import TYPE_CHECKING

import numpy as np

from sfdqn.actions import ActionSubsets
from sfdqn.config import RewardConfig
from sfdqn.experiments.input_study.result import InputRun, InputStudyResult
from sfdqn.experiments.reading import and_list
from sfdqn.intervals import Interval, bootstrap_interval, format_interval, format_value
from sfdqn.seeding import rng

if TYPE_CHECKING:
    from sfdqn.experiments.transfer import TransferRules

__all__ = [
    "boundary_findings",
    "boundary_intervals",
    "boundary_table",
    "goal_at_thresholds",
    "press_findings",
    "press_table",
    "threshold_findings",
    "threshold_table",
]


def boundary_intervals(
    study: InputStudyResult, kind: str, weights: str = "final"
) -> tuple[Interval | None, Interval | None, int, int]:
    """The lower and upper boundary of ``kind``'s ``weights`` over its seeds, with intervals.

    Returns:
        (lower, upper, seeds without a lower, seeds without an upper): each boundary's mean over
        the seeds that have one, with its 95 % bootstrap interval (None where no seed has one).

    Raises:
        ValueError: The study holds no runs of ``kind`` or none with ``weights``.
    """
    runs = study.runs.get(kind, ())
    found = [r.boundaries[weights] for r in runs if weights in r.boundaries]
    if not found:
        raise ValueError(f"the input study holds no learned boundaries of {kind!r} ({weights})")

    def over_seeds(values: Sequence[float | None], name: str) -> tuple[Interval | None, int]:
        known = np.array([v for v in values if v is not None], dtype=np.float64)
        missing = len(values) - len(known)
        if not len(known):
            return None, missing
        return bootstrap_interval(known, rng(0, f"findings/edges/{kind}/{weights}/{name}")), missing

    lower, no_lower = over_seeds([b.lower for b in found], "lower")
    upper, no_upper = over_seeds([b.upper for b in found], "upper")
    return lower, upper, no_lower, no_upper


def _side(iv: Interval, edge: float) -> str:
    """Where an interval lies against an edge: "above", "below" or "on" (it holds the edge)."""
    low, high = (iv.low, iv.high) if iv.has_interval else (iv.estimate, iv.estimate)
    return "above" if low > edge else "below" if high < edge else "on"


_SHOWN_SEEDS = 5
"""Most seeds whose values a reading lists beside their interval (more would bury it)."""


@dataclass(frozen=True)
class _Boundary:
    """One learned boundary of one input, over its seeds, read against its band edge."""

    interval: Interval | None  # None where no seed's policy crosses it
    seeds: tuple[float, ...]  # each seed's boundary that has one
    missing: int  # seeds whose policy never takes that class
    edge: float  # the band edge it should sit on (cr_min or cr_max)
    side: str  # "above", "below" or "on" the edge ("" where interval is None)
    between: int | None  # real presses between it and the edge (None: no presses, or "on")


def _boundaries(
    study: InputStudyResult, kind: str, reward: RewardConfig, rates: np.ndarray | None
) -> tuple[_Boundary, _Boundary]:
    lower, upper, no_lower, no_upper = boundary_intervals(study, kind)
    out = []
    for attr, iv, edge, missing in (
        ("lower", lower, reward.cr_min, no_lower),
        ("upper", upper, reward.cr_max, no_upper),
    ):
        found = tuple(
            v for r in study.runs[kind] if (v := getattr(r.boundaries["final"], attr)) is not None
        )
        side = "" if iv is None else _side(iv, edge)
        between = None
        if iv is not None and rates is not None and side != "on":
            lo, hi = sorted((edge, iv.estimate))
            between = int(np.sum((rates > lo) & (rates < hi)))
        out.append(_Boundary(iv, found, missing, edge, side, between))
    return out[0], out[1]


def _checked(study: InputStudyResult | None) -> InputStudyResult | None:
    if study is not None and not isinstance(study, InputStudyResult):
        raise TypeError(f"study must be an InputStudyResult, got {type(study).__name__}")
    return study


def boundary_table(
    study: InputStudyResult | None,
    reward: RewardConfig | None = None,
    real_rates: Sequence[float] | None = None,
) -> list[dict[str, str]]:
    """Each input's learned boundaries (final weights) against the band: a row per input.

    The ContactRate below which its greedy action increases the contact and above which it
    decreases it (mean over seeds with its interval, and the seeds themselves where they are
    few; how many seeds never take that class), where each lies against its band edge, and,
    with ``real_rates`` (the real presses' ContactRates), how many presses lie between a
    boundary and its edge: the presses that boundary misreads. Empty where the study has not
    run.
    """
    if _checked(study) is None:
        return []
    assert study is not None
    reward = RewardConfig() if reward is None else reward
    rates = None if real_rates is None else np.asarray(real_rates, dtype=np.float64)
    rows = []
    for kind in study.kinds:
        if not study.runs.get(kind):
            continue
        n = len(study.runs[kind])
        row = {"input": f"{kind} ({n} seed{'s' if n != 1 else ''})"}
        for name, b, verb in zip(
            ("increase below", "decrease above"),
            _boundaries(study, kind, reward, rates),
            ("increases", "decreases"),
            strict=True,
        ):
            if b.interval is None:
                cell = f"never (no seed's policy {verb})"
            else:
                cell = format_interval(b.interval, "number", 1)
                if 1 < len(b.seeds) <= _SHOWN_SEEDS:
                    cell += f" ({', '.join(f'{v:.1f}' for v in b.seeds)})"
                if b.missing:
                    cell += f"; {b.missing} seed{'s' if b.missing > 1 else ''} never"
            row[name] = cell
            side = "–" if not b.side else "holds it" if b.side == "on" else b.side
            if b.between is not None:
                side += f"; {b.between} press{'es' if b.between != 1 else ''} between"
            row[f"against {b.edge:g}"] = side
        agree = np.mean([r.boundaries["final"].agreement for r in study.runs[kind]])
        row["greedy classes reproduced"] = format_value(float(agree), "percent", 0)
        rows.append(row)
    return rows


def boundary_findings(
    study: InputStudyResult | None,
    reward: RewardConfig | None = None,
    real_rates: Sequence[float] | None = None,
) -> str:
    """What :func:`boundary_table` shows, read: where the inputs put each boundary.

    Which inputs' lower (upper) boundary lies above, below or on its band edge, what a boundary
    inside the band does to the paper's precision, and, with ``real_rates``, the boundary that
    misreads the most real presses. Empty where the study has not run.
    """
    if _checked(study) is None:
        return ""
    assert study is not None
    reward = RewardConfig() if reward is None else reward
    rates = None if real_rates is None else np.asarray(real_rates, dtype=np.float64)
    kinds = [k for k in study.kinds if study.runs.get(k)]
    if not kinds:
        return ""
    found = {k: _boundaries(study, k, reward, rates) for k in kinds}
    parts = []
    for i, name in enumerate(("lower", "upper")):
        edge = found[kinds[0]][i].edge
        by_side: dict[str, list[str]] = {}
        for k in kinds:
            by_side.setdefault(found[k][i].side, []).append(k)
        where = {
            "above": f"above {edge:g}",
            "below": f"below {edge:g}",
            "on": f"on {edge:g} (its interval holds it)",
            "": "nowhere (no seed's policy reaches it)",
        }
        groups = [
            f"{where[side]} for " + ("every input" if len(ks) == len(kinds) else and_list(ks))
            for side, ks in by_side.items()
        ]
        parts.append(f"the {name} boundary lies " + "; ".join(groups))
    text = (
        f"Learned boundaries on D_test, against the band [{reward.cr_min:g}, "
        f"{reward.cr_max:g}]: " + "; ".join(parts) + ". A lower boundary above "
        f"{reward.cr_min:g} calls light in-band states 'increase', an upper one below "
        f"{reward.cr_max:g} calls heavy ones 'decrease': Eq. 2 pays either as well as staying "
        "while the contact stays in the band, and the paper's precision counts both wrong."
    )
    counted = [
        (b.between, k, name)
        for k in kinds
        for name, b in zip(("lower", "upper"), found[k], strict=True)
        if b.between
    ]
    if counted and rates is not None:
        n, k, name = max(counted)
        text += (
            f" The boundary that misreads the most real presses is {k}'s {name} one: {n} of "
            f"the {len(rates)} lie between it and its edge."
        )
    return text


def _seeds(values: Sequence[float]) -> str:
    return ", ".join(f"{v:.3f}" for v in values)


def _class_counts_line(
    study: InputStudyResult, levels: Sequence[tuple[str, int]], threshold: int
) -> str:
    """The presses' band classes at each threshold level, in words (empty where not stored)."""
    stored = study.stored.get("real_frames", {})
    if not isinstance(stored, dict):
        return ""
    here, shifted = stored.get("class_counts"), stored.get("threshold_class_counts")
    if not here or not shifted:
        return ""
    by_level = {"0": here} | dict(shifted)
    n = sum(int(v) for v in here.values())
    parts, notes, most = [], [], (0, "")
    for s, level in levels:
        c = by_level.get(s)
        if not c:
            continue
        part = f"at {level}, {c['below']}/{c['in']}/{c['above']}"
        # a press that changes class leaves one count and joins another: half the sum
        moved = sum(abs(int(c[k]) - int(here[k])) for k in ("below", "in", "above")) // 2
        if s != "0" and moved:
            part += f" ({moved} or more presses in another class)"
            if moved > most[0] and int(c["in"]) != int(here["in"]):
                most = (moved, f"at {level} the band holds {c['in']} of the {n} presses, "
                               f"against {here['in']} at {threshold}")  # fmt: skip
        parts.append(part)
        empty = [k for k in ("below", "above") if int(c[k]) == 0]
        single = [k for k in ("below", "above") if int(c[k]) == 1]
        if empty:
            notes.append(
                f"at {level} no press lies {' or '.join(empty)} the band, so the class-balanced "
                "precision there is the mean of fewer classes"
            )
        if single:
            notes.append(
                f"at {level} one press alone lies {' and one '.join(single)} the band and "
                "weighs as much as its whole class"
            )
    text = (
        "The real presses below/in/above the band with the filter's threshold at each level "
        f"({'; '.join(parts)}): a press's class, so its right actions, moves with the "
        "threshold, while the ContactRate rule scores 1.00 at every level by construction"
    )
    text += f"; {most[1]}" if most[0] else ""
    said = "; ".join(notes)
    text += f". {said[:1].upper()}{said[1:]}." if notes else "."
    return text


@dataclass(frozen=True)
class _Shifted:
    """The final weights' real-frame scores of each input at each threshold level."""

    levels: tuple[tuple[str, int], ...]  # (shift, grey level), the study's own as "0"
    kinds: tuple[str, ...]
    balanced: dict[str, dict[str, list[float]]]  # kind -> shift -> one per seed
    plain: dict[str, dict[str, list[float]]]

    def interval(self, kind: str, shift: str) -> Interval:
        values = np.array(self.balanced[kind][shift])
        return bootstrap_interval(values, rng(0, f"findings/threshold/{kind}/{shift}"))

    def move(self, kind: str) -> float:
        """The largest move of one seed's class-balanced score from the study's threshold."""
        base = np.array(self.balanced[kind]["0"])
        return max(float(np.max(np.abs(np.array(v) - base))) for v in self.balanced[kind].values())

    def mean(self, kind: str, shift: str) -> float:
        return float(np.mean(self.balanced[kind][shift]))


def _shifted(study: InputStudyResult | None, threshold: int) -> _Shifted | None:
    if _checked(study) is None:
        return None
    if isinstance(threshold, bool) or not isinstance(threshold, int):
        raise TypeError(f"threshold must be an integer number of grey levels, got {threshold!r}")
    kinds = tuple(k for k in study.kinds if study.runs.get(k))
    shifts = sorted(
        {s for k in kinds for r in study.runs[k] for s in r.scores("final").thresholds},
        key=int,
    )
    if not kinds or not shifts:
        return None
    levels = [(s, threshold + int(s)) for s in shifts]
    levels.insert(next(i for i, (s, _) in enumerate(levels) if int(s) > 0), ("0", threshold))

    def scores(kind: str, shift: str, metric: str) -> list[float]:
        out = []
        for r in study.runs[kind]:
            real = r.scores("final")
            if shift == "0":
                out.append(float(getattr(real, metric)))
            elif shift in real.thresholds:
                out.append(float(real.thresholds[shift][metric]))
            else:
                raise ValueError(f"run of seed {r.seed} ({kind}) holds no score at shift {shift}")
        return out

    return _Shifted(
        tuple(levels),
        kinds,
        {k: {s: scores(k, s, "balanced_precision") for s, _ in levels} for k in kinds},
        {k: {s: scores(k, s, "precision") for s, _ in levels} for k in kinds},
    )


def threshold_table(study: InputStudyResult | None, threshold: int) -> list[dict[str, str]]:
    """Each input's real-frame scores with the threshold filter one grey level either way.

    One row per input: the final weights' class-balanced precision on the real presses at each
    level (the mean over seeds with its interval and, for at most five seeds, the seeds), the
    plain precision (the share of all presses given a right action) at each level, and the
    largest move of one seed's class-balanced score from ``threshold``, the study's own level
    (Sec. III-A; chapter 1 chose it). Empty where the study has not run or holds no shifted
    scores.
    """
    found = _shifted(study, threshold)
    if found is None:
        return []
    rows = []
    for kind in found.kinds:
        row = {"input": kind}
        for s, level in found.levels:
            cell = format_interval(found.interval(kind, s), "number", 3)
            values = found.balanced[kind][s]
            if len(values) <= _SHOWN_SEEDS:
                cell += f" (seeds {_seeds(values)})"
            row[f"class-balanced at {level}"] = cell
        row["plain precision at " + " / ".join(str(lv) for _, lv in found.levels)] = " / ".join(
            f"{float(np.mean(found.plain[kind][s])):.3f}" for s, _ in found.levels
        )
        row["largest move of one seed"] = f"{found.move(kind):.3f}"
        rows.append(row)
    return rows


def threshold_findings(
    study: InputStudyResult | None, threshold: int, *, brief: bool = False
) -> str:
    """What :func:`threshold_table` shows, read, with the presses' classes at each level.

    ``threshold`` is the study's threshold of the filter (Sec. III-A; chapter 1 chose it on the
    real presses). The presses' band classes at each level (how many change, and where a class
    empties or holds one press, which changes what the class-balanced precision averages); the
    largest move of one seed's class-balanced score, and whether the inputs' means keep their
    order (and which neighbours in it their intervals do not tell apart); with ``brief``, that
    last sentence alone (for the chapter's short answer). Empty where the study has not run or
    holds no shifted scores.
    """
    found = _shifted(study, threshold)
    if found is None:
        return ""
    assert study is not None  # _shifted returns None for None
    counts_line = _class_counts_line(study, found.levels, threshold)
    kinds, levels = found.kinds, found.levels
    moves = {k: found.move(k) for k in kinds}
    orders = [tuple(sorted(kinds, key=lambda k, s=s: -found.mean(k, s))) for s, _ in levels]
    worst = max(moves, key=moves.__getitem__)
    if len(kinds) > 1:
        verdict = (
            f"the inputs' means keep their order at the {len(levels)} levels"
            if len(set(orders)) == 1
            else "the inputs' order by mean changes with the level ("
            + "; ".join(
                f"at {lv}: {' > '.join(o)}" for (_, lv), o in zip(levels, orders, strict=True)
            )
            + ")"
        )
        here = orders[[s for s, _ in levels].index("0")]
        at = {k: found.interval(k, "0") for k in kinds}
        close = [
            f"{a} and {b}"
            for a, b in pairwise(here)
            if at[a].has_interval and at[b].has_interval and at[a].low <= at[b].high
        ]
        if close:
            verdict += (
                f"; at {threshold} the intervals of neighbours in that order overlap "
                f"({', '.join(close)}): a ranking of means, not a separation"
            )
    else:
        verdict = "it is the only input studied"
    last = (
        f"One grey level of the threshold filter either way moves one seed's class-balanced "
        f"score on the real presses by up to {moves[worst]:.3f} ({worst}), and {verdict}."
    )
    if brief:
        return last
    return "\n\n".join([counts_line, last] if counts_line else [last])


_CLASS_NAMES = ("increase", "unchanged", "decrease")
_BANDS = ("below", "in", "above")


def _press_counts(
    study: InputStudyResult,
    real_rates: Sequence[float],
    subsets: ActionSubsets,
    reward: RewardConfig,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The presses per band and, per input, a (seed, band, greedy class) table of counts."""
    from sfdqn.experiments.boundaries import action_classes
    from sfdqn.metrics import band_class

    rates = np.asarray(real_rates, dtype=np.float64)
    bands = band_class(rates, reward)  # 0 below, 1 in, 2 above: the class each band asks for
    out = {}
    for kind in study.kinds:
        runs = study.runs.get(kind, ())
        if not runs:
            continue
        tables = np.zeros((len(runs), 3, 3))
        for i, run in enumerate(runs):
            acts = run.scores("final").actions
            if len(acts) != len(rates):
                raise ValueError(
                    f"run of seed {run.seed} ({kind}) holds {len(acts)} greedy actions for "
                    f"{len(rates)} presses"
                )
            chosen = action_classes(np.asarray(acts, dtype=np.int64), subsets)
            np.add.at(tables[i], (bands, chosen), 1)
        out[kind] = tables
    return np.bincount(bands, minlength=3), out


def _miss(tables: np.ndarray) -> tuple[int, int] | None:
    """The (band, class) of the most common miss over the seeds' mean, None where none."""
    misses = tables.mean(axis=0)
    np.fill_diagonal(misses, 0)
    b, c = np.unravel_index(int(np.argmax(misses)), misses.shape)
    return (int(b), int(c)) if misses[b, c] > 0 else None


def _where(band: int) -> str:
    return "in-band presses" if band == 1 else f"presses {_BANDS[band]} the band"


def press_table(
    study: InputStudyResult | None,
    real_rates: Sequence[float],
    subsets: ActionSubsets,
    reward: RewardConfig | None = None,
) -> list[dict[str, str]]:
    """What each input's final policies do with the real presses: the boundaries figure, counted.

    One row per input: the mean over seeds of the presses below, in and above the band whose
    greedy action has the class the paper's rule asks for there (increase below, unchanged in,
    decrease above: Algorithm 1's A_ic, A_uc, A_dc), with each seed's count where they are
    few, and the most common miss with each seed's count of it (a mean over seeds can describe
    none of them). Empty where the study has not run.

    Raises:
        ValueError: A run holds no greedy action per press.
    """
    if _checked(study) is None:
        return []
    assert study is not None
    reward = RewardConfig() if reward is None else reward
    sizes, counts = _press_counts(study, real_rates, subsets, reward)
    rows = []
    for kind, tables in counts.items():
        few = len(tables) <= _SHOWN_SEEDS and len(tables) > 1

        def cell(b: int, c: int, tables: np.ndarray = tables, few: bool = few) -> str:
            seeds = ", ".join(str(int(t[b, c])) for t in tables)
            return f"{tables[:, b, c].mean():.1f}" + (f" ({seeds})" if few else "")

        n = len(tables)
        row = {"input": f"{kind} ({n} seed{'s' if n != 1 else ''})"}
        for b in (0, 1, 2):
            if sizes[b]:
                row[f"right {_BANDS[b]} the band (of {sizes[b]})"] = cell(b, b)
        miss = _miss(tables)
        row["most common miss"] = (
            "none"
            if miss is None
            else f"{cell(*miss)} {_where(miss[0])} called '{_CLASS_NAMES[miss[1]]}'"
        )
        rows.append(row)
    return rows


def press_findings(
    study: InputStudyResult | None,
    real_rates: Sequence[float],
    subsets: ActionSubsets,
    reward: RewardConfig | None = None,
    threshold: int | None = None,
) -> str:
    """What :func:`press_table` shows, read: the inputs' range in each band and their misses.

    For each band, the range over inputs of the presses given the class the paper's rule asks
    for (or that every input gets all of them right), and which inputs miss most by which
    class: the table's boundaries seen on the real presses. ``threshold``, the filter's level
    the presses' ContactRates were measured at, is named where given. Empty where the study has
    not run.
    """
    if _checked(study) is None:
        return ""
    assert study is not None
    reward = RewardConfig() if reward is None else reward
    sizes, counts = _press_counts(study, real_rates, subsets, reward)
    if not counts:
        return ""
    right = {k: t.mean(axis=0).diagonal() for k, t in counts.items()}
    parts = []
    for b in (1, 0, 2):
        if not sizes[b]:
            continue
        values = {k: float(r[b]) for k, r in right.items()}
        lo, hi = min(values, key=values.__getitem__), max(values, key=values.__getitem__)
        if values[lo] == values[hi]:
            same = (
                f"all {sizes[b]}" if values[lo] == sizes[b] else f"{values[lo]:.1f} of {sizes[b]}"
            )
            parts.append(f"{_BANDS[b]} the band {same} for every input")
        else:
            parts.append(
                f"{_BANDS[b]} the band {values[lo]:.1f} ({lo}) to {values[hi]:.1f} ({hi}) of "
                f"{sizes[b]}"
            )
    by_miss: dict[str, list[str]] = {}
    for k, t in counts.items():
        miss = _miss(t)
        if miss is not None:
            key = f"{_where(miss[0])} called '{_CLASS_NAMES[miss[1]]}'"
            by_miss.setdefault(key, []).append(k)
    level = "" if threshold is None else f" (ContactRate at the filter's threshold {threshold})"
    text = (
        f"Counted{level}, the presses given the class the paper's rule asks for, mean over "
        "seeds: " + "; ".join(parts) + "."
    )
    if by_miss:
        text += (
            " The most common miss: "
            + "; ".join(f"{m} for {and_list(ks)}" for m, ks in by_miss.items())
            + "."
        )
    return text


def goal_at_thresholds(
    runs: Sequence[InputRun], weights: str, target: float, rules: TransferRules | None = None
) -> str:
    """The goal read with the threshold filter moved, in words.

    For the real-frame goal (:class:`~sfdqn.experiments.transfer.TransferRules`' ``real_target``
    as ``target``): the mean over ``runs`` of the class-balanced score on the real presses at
    each shift of the filter, and whether any lies on the other side of ``target`` than the
    mean at the chosen threshold. With ``rules``, where the runs hold both halves of the goal
    at every shift (studies since ``INPUTS_VERSION`` 7), the whole rule's verdict at each shift
    too (:func:`~sfdqn.experiments.transfer.transfer_verdict` with ``shift``), its gap to the
    simulated states matched at that threshold included. Empty where the runs hold no shifted
    scores.
    """
    shifts = sorted({s for r in runs for s in r.scores(weights).thresholds}, key=int)
    if not runs or not shifts:
        return ""
    here = float(np.mean([float(r.scores(weights).balanced_precision) for r in runs]))
    moved = {
        s: float(
            np.mean([float(r.scores(weights).thresholds[s]["balanced_precision"]) for r in runs])
        )
        for s in shifts
        if all(s in r.scores(weights).thresholds for r in runs)
    }
    if not moved:
        return ""
    crosses = [s for s, v in moved.items() if (v >= target) != (here >= target)]
    by = " and ".join(f"{int(s):+d}" for s in moved)
    means = " and ".join(f"{v:.2f}" for v in moved.values())
    text = (
        f"With the threshold filter moved by {by} grey level its mean is {means} ({here:.2f} "
        "at the chosen threshold), "
        + (
            f"across the goal's {target:g}: the verdict rests on the threshold chapter 1 chose."
            if crosses
            else f"on the same side of the goal's {target:g}."
        )
    )
    both = all("simulated_real" in r.scores(weights).thresholds[s] for r in runs for s in moved)
    if rules is not None and both:
        from dataclasses import replace

        from sfdqn.experiments.transfer import transfer_verdict

        judged = replace(rules, weights=weights)
        verdicts = {s: transfer_verdict(runs, judged, shift=s) for s in moved}
        text += (
            " The whole rule, its gap to the simulated states matched at each threshold "
            "included: "
            + "; ".join(
                f"at {int(s):+d}, {v.verdict} (gap {format_interval(v.gap, 'signed', 2)})"
                for s, v in verdicts.items()
            )
            + "."
        )
    return text
