"""Algorithm 2 against d3rlpy's learners on the same split and network, as stored. Chapter 6.

``benchmarks/d3rlpy/compare.py`` runs in its own environment (``make d3rlpy-env``: d3rlpy 2.8.1
pins gymnasium 1.0.0, so it stays out of the main lock) and stores its result here, in the
preset's results folder, under a key of what it ran and a checksum of its content
(:meth:`sfdqn.experiments.store.Store.cached_json`). This module reads it back, typed, for the
book; it imports nothing of d3rlpy.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from sfdqn.experiments import result_json as rj
from sfdqn.experiments.store import Store, fingerprint
from sfdqn.intervals import Interval, format_interval, format_value

__all__ = [
    "ALGORITHM2_LABELS",
    "ALGORITHM2_READINGS",
    "D3RLPY_ALGOS",
    "STORE_NAME",
    "LibraryComparison",
    "LibraryRow",
    "algorithm2_label",
    "comparison_key",
    "d3rlpy_findings",
    "stored_comparison",
]

STORE_NAME = "d3rlpy.json"
D3RLPY_ALGOS: tuple[str, ...] = ("dqn", "double_dqn", "discrete_cql")
# Algorithm 2's readings run beside d3rlpy's learners: (update, loss)
ALGORITHM2_READINGS: tuple[tuple[str, str], ...] = (
    ("per_unit", "squared"),
    ("minibatch", "squared"),
    ("minibatch", "huber"),
)


def algorithm2_label(update: str, loss: str) -> str:
    """``Algorithm 2 (per-unit, squared)``, ... : a reading of Algorithm 2 as the table names it."""
    if update not in ("per_unit", "minibatch"):
        raise ValueError(f"unknown update {update!r}: choose per_unit or minibatch")
    if loss not in ("squared", "huber"):
        raise ValueError(f"unknown loss {loss!r}: choose squared or huber")
    name = "squared" if loss == "squared" else "Huber"
    return f"Algorithm 2 ({update.replace('_', '-')}, {name})"


ALGORITHM2_LABELS: tuple[str, ...] = tuple(algorithm2_label(*r) for r in ALGORITHM2_READINGS)


def comparison_key(
    preset: str,
    steps: int,
    seeds: Sequence[int],
    algos: Sequence[str],
    readings: Sequence[tuple[str, str]] = ALGORITHM2_READINGS,
) -> str:
    """The key the comparison is stored under: what it ran."""
    return fingerprint(
        {
            "preset": preset,
            "steps": int(steps),
            "seeds": list(seeds),
            "algos": list(algos),
            "readings": [list(r) for r in readings],
        }
    )


@dataclass(frozen=True)
class LibraryRow:
    """One learner over its seeds.

    Attributes:
        label: ``Algorithm 2 (minibatch, squared)``, ..., ``d3rlpy dqn``.
        finals: Final paper precision on D_test of each seed (mean of the last 10 evaluations).
        seeds: The training seed of each of ``finals``.
        final: Their mean and 95 % bootstrap interval.
        ms_per_step: Mean wall milliseconds per timeStep of T units (one gradient step for
            d3rlpy and the minibatch reading, T for the per-unit one; one thread, evaluation
            excluded).
    """

    label: str
    finals: tuple[float, ...]
    final: Interval
    ms_per_step: float
    seeds: tuple[int, ...] = ()


@dataclass(frozen=True)
class LibraryComparison:
    """The comparison as stored: the run's settings and one row per learner."""

    preset: str
    steps: int
    seeds: tuple[int, ...]
    image_input: str
    versions: Mapping[str, str]
    rows: tuple[LibraryRow, ...]

    @classmethod
    def from_json(cls, d: object) -> LibraryComparison:
        """The comparison from the script's JSON; ValueError naming a bad field."""
        where = "d3rlpy comparison"
        d = rj.record(d, where)
        learners = rj.mapping(d, "learners", where)
        rows = []
        for label, v in learners.items():
            v = rj.record(v, label)
            runs = rj.records(v.get("runs"), label)
            rows.append(
                LibraryRow(
                    label=label,
                    finals=tuple(rj.number(r, "final", label) for r in runs),
                    final=Interval.from_json(rj.record(v.get("final"), label)),
                    ms_per_step=rj.number(v, "ms_per_step", label),
                    seeds=tuple(rj.integer(r, "seed", label) for r in runs),
                )
            )
        versions = rj.mapping(d, "versions", where)
        return cls(
            preset=rj.text(d, "preset", where),
            steps=rj.integer(d, "steps", where),
            seeds=tuple(int(s) for s in d["seeds"]),  # type: ignore[union-attr]
            image_input=rj.text(d, "image_input", where),
            versions={k: str(v) for k, v in versions.items()},
            rows=tuple(rows),
        )

    def row(self, label: str) -> LibraryRow | None:
        """The row of ``label``, or None."""
        return next((r for r in self.rows if r.label == label), None)


def stored_comparison(
    store: Store,
    preset: str,
    steps: int,
    seeds: Sequence[int] = (0, 1, 2),
    algos: Sequence[str] = D3RLPY_ALGOS,
) -> LibraryComparison | None:
    """The stored comparison of these settings, or None (not run, another run, or edited)."""
    found = store.stored_json(STORE_NAME, comparison_key(preset, steps, seeds, algos))
    return None if found is None else LibraryComparison.from_json(found)


def _overlap(a: Interval, b: Interval) -> bool:
    return a.low <= b.high and b.low <= a.high


def d3rlpy_findings(c: LibraryComparison, book_finals: Mapping[int, float] | None = None) -> str:
    """The comparison in words: do the DQN readings agree, how do the others do, what a step costs.

    Agreement is read as the overlap of the two 95 % intervals over seeds (the expectation
    written before the run: the DQN readings agree within their intervals). ``book_finals``
    (training seed -> final precision of the book's own runs of the same model and update,
    chapter 6) checks that the comparison's environment trains the per-unit reading as the
    book's does: the same seeds should give the same finals.
    """
    ours = c.row("Algorithm 2 (minibatch, Huber)")
    theirs = c.row("d3rlpy dqn")
    out = []
    if ours is not None and theirs is not None:
        agree = _overlap(ours.final, theirs.final)
        out.append(
            f"With the same loss (Huber), d3rlpy's DQN ends at {format_interval(theirs.final)} "
            f"and Algorithm 2's minibatch reading at {format_interval(ours.final)}: "
            + (
                "the intervals overlap, so on this split and network Algorithm 2 behaves as the "
                "DQN a library gives (three seeds each: a coarse test)"
                if agree
                else "the intervals do not overlap: the two DQNs differ here"
            )
            + f" (d3rlpy's seeds range from {format_value(min(theirs.finals))} to "
            f"{format_value(max(theirs.finals))}, Algorithm 2's from "
            f"{format_value(min(ours.finals))} to {format_value(max(ours.finals))})."
        )
    squared = c.row("Algorithm 2 (minibatch, squared)")
    if squared is not None:
        out.append(
            f"With Eq. 5's squared error Algorithm 2 ends at {format_interval(squared.final)}."
        )
    per_unit = c.row(algorithm2_label("per_unit", "squared"))
    if per_unit is not None:
        text = (
            f"The book's own reading (per-unit: T gradient steps of one unit each, as the box "
            f"reads) ends at {format_interval(per_unit.final)}"
        )
        if theirs is not None:
            text += (
                ", its intervals overlapping d3rlpy's DQN"
                if _overlap(per_unit.final, theirs.final)
                else (
                    ", above d3rlpy's DQN"
                    if per_unit.final.low > theirs.final.high
                    else ", below d3rlpy's DQN"
                )
            )
        out.append(text + ".")
        shared = [
            (f, book_finals[sd]) for sd, f in zip(per_unit.seeds, per_unit.finals, strict=False)
            if book_finals is not None and sd in book_finals
        ]  # fmt: skip
        if shared:
            apart = max(abs(a - b) for a, b in shared)
            out.append(
                f"Its {len(shared)} seeds end where this chapter's runs of the same seeds end"
                + (
                    (" (to the bit)" if apart == 0 else f" (at most {apart:.1e} apart)")
                    + ": the comparison's own environment trains what the book's does."
                    if apart <= 1e-6
                    else f" only to within {apart:.3f}: the comparison's environment does not "
                    "train exactly what the book's does (another library version or floating-"
                    "point path), so read its rows against each other, not against chapter 6."
                )
            )
    double = c.row("d3rlpy double_dqn")
    if double is not None:
        out.append(f"d3rlpy's DoubleDQN ends at {format_interval(double.final)}.")
    cql = c.row("d3rlpy discrete_cql")
    if cql is not None:
        dqns = [r for r in (ours, theirs, squared, per_unit, double) if r is not None]
        above = all(cql.final.low > r.final.high for r in dqns)
        out.append(
            f"DiscreteCQL (alpha = 1) ends at {format_interval(cql.final)}"
            + (
                ", above the interval of every DQN reading here: on this dataset its penalty on "
                "the Q values of actions the data did not take is worth more than every reading "
                "of Algorithm 2 (chapter 8 compares the project's own conservative option with "
                "the per-unit default)."
                if above
                else ", not clearly above the DQN readings."
            )
        )
    if ours is not None and theirs is not None:
        out.append(
            f"One gradient step costs {theirs.ms_per_step:.1f} ms in d3rlpy and "
            f"{ours.ms_per_step:.2f} ms in the project's engine "
            f"({theirs.ms_per_step / ours.ms_per_step:.0f}x; one thread a run, two runs at a time)"
            + (
                f"; the per-unit reading's timeStep (T = 10 one-unit steps) costs "
                f"{per_unit.ms_per_step:.2f} ms."
                if per_unit is not None
                else "."
            )
        )
    return " ".join(out)
