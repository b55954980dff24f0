"""The network-input study's result, typed: what ``inputs*.json`` holds (chapter 11).

:meth:`InputStudyResult.from_json` reads :func:`sfdqn.experiments.input_study.input_study`'s JSON:
its inputs (``kinds``), seeds, per input the summary over seeds (each score an interval) and
each seed's run (:class:`InputRun`: its scores on D_test and on the real presses, read by
:func:`sfdqn.experiments.transfer.transfer_verdict`), checking every field it reads (a
ValueError names the one it rejects); what no reader reads (the method, costs, the datasets'
checks) stays as stored. :meth:`InputStudyResult.to_json` writes the same JSON back, key for key.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from sfdqn.experiments.stored import (
    Number,
    StoredInterval,
    count,
    counts,
    mapping,
    number,
    optional_number,
    record,
    text,
    value,
)

__all__ = [
    "InputRun",
    "InputStudyResult",
    "InputSummary",
    "LearnedBoundaries",
    "RealScores",
    "SimScores",
]

Scores = Mapping[str, Mapping[str, StoredInterval]]
"""Weights ("final", "best") -> metric -> its interval over the seeds."""


def _scores(d: object, where: str) -> dict[str, dict[str, StoredInterval]]:
    by_weights = record(d, where)
    return {
        str(w): {
            str(m): StoredInterval.from_json(iv, f"{where}.{w}.{m}")
            for m, iv in record(metrics, f"{where}.{w}").items()
        }
        for w, metrics in by_weights.items()
    }


def _scores_json(s: Scores) -> dict[str, object]:
    return {w: {m: iv.to_json() for m, iv in metrics.items()} for w, metrics in s.items()}


@dataclass(frozen=True)
class InputSummary:
    """One input's scores over the seeds: in simulation, on the real presses, on each set.

    ``sim`` on D_test, ``real`` on the real presses, ``sets`` on each set of the real-frame
    benchmark (None in a result from before it), ``thresholds`` on the real presses with the
    threshold filter moved (``"-1"``, ``"+1"`` grey levels; None in a result without them).
    """

    sim: Scores
    real: Scores
    sets: Mapping[str, Scores] | None = None
    thresholds: Mapping[str, Scores] | None = None

    def score(self, where: str, weights: str, metric: str) -> StoredInterval:
        """The interval of ``metric`` with ``weights`` in ``where`` ("sim", "real" or a set)."""
        scores = {"sim": self.sim, "real": self.real}.get(where)
        if scores is None:
            scores = (self.sets or {}).get(where)
        try:
            return scores[weights][metric]  # type: ignore[index]
        except (KeyError, TypeError):
            raise ValueError(f"the input study holds no {where}.{weights}.{metric}") from None

    @classmethod
    def from_json(cls, d: object, where: str) -> InputSummary:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)

        def by_name(key: str) -> dict[str, dict[str, dict[str, StoredInterval]]] | None:
            if key not in d:
                return None
            return {
                str(k): _scores(v, f"{where}.{key}.{k}")
                for k, v in record(d[key], f"{where}.{key}").items()
            }

        return cls(
            _scores(value(d, "sim", where), f"{where}.sim"),
            _scores(value(d, "real", where), f"{where}.real"),
            by_name("sets"),
            by_name("thresholds"),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this input's summary is stored as."""
        out: dict[str, object] = {"sim": _scores_json(self.sim), "real": _scores_json(self.real)}
        if self.sets is not None:
            out["sets"] = {k: _scores_json(v) for k, v in self.sets.items()}
        if self.thresholds is not None:
            out["thresholds"] = {k: _scores_json(v) for k, v in self.thresholds.items()}
        return out


def _optional_numbers(d: Mapping[str, object], key: str, where: str) -> tuple[Number | None, ...]:
    v = value(d, key, where)
    if not isinstance(v, list | tuple):
        raise ValueError(f"{where}.{key} must be a list, got {type(v).__name__}")
    return tuple(optional_number({"x": x}, "x", f"{where}.{key}[{i}]") for i, x in enumerate(v))


@dataclass(frozen=True)
class SimScores:
    """One set of weights of one run scored on D_test (the final or the best weights).

    Attributes:
        precision: Paper precision (Sec. V-B); for the final weights the book's "final", the
            mean of the last evaluations.
        true_precision: The same judged by the simulator's ground truth (None: not measured).
        class_precision: Precision below, in and above the band (None where a class is empty).
        extra: What the weights add, as stored: ``last_precision`` (the last evaluation) for
            the final weights; ``step`` and ``val_precision`` (where D_val chose them) for the
            best.
    """

    precision: Number
    true_precision: Number | None
    class_precision: tuple[Number | None, ...]
    extra: Mapping[str, Number]

    _READ = ("precision", "true_precision", "class_precision")

    @classmethod
    def from_json(cls, d: object, where: str) -> SimScores:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        return cls(
            number(d, "precision", where),
            optional_number(d, "true_precision", where),
            _optional_numbers(d, "class_precision", where),
            {str(k): number(d, k, where) for k in d if k not in cls._READ},
        )

    def to_json(self) -> dict[str, object]:
        """The JSON these scores are stored as, key for key."""
        return {
            "precision": self.precision,
            "true_precision": self.true_precision,
            "class_precision": list(self.class_precision),
        } | dict(self.extra)


@dataclass(frozen=True)
class RealScores:
    """One set of weights of one run scored on the real presses and the benchmark's sets.

    Attributes:
        precision: Paper precision on the 48 real presses.
        balanced_precision: The mean of the three band classes' precisions there.
        class_precision: Precision below, in and above the band (None where a class is empty).
        action_counts: (9,) how often each action is the greedy one on the presses.
        sets: Benchmark set (``real``, ``semi-real``, ``simulated-real``, ...) -> its
            ``precision`` and ``balanced_precision``.
        actions: The greedy action on each real press, in the presses' order.
        thresholds: Threshold shift (``"-1"``, ``"+1"`` grey levels) -> ``precision`` and
            ``balanced_precision`` on the real presses with the threshold filter so moved, and
            (``simulated_real``) the class-balanced precision on the D_test states matched to
            them by ContactRate at that threshold.
    """

    precision: Number
    balanced_precision: Number
    class_precision: tuple[Number | None, ...]
    action_counts: tuple[int, ...]
    sets: Mapping[str, Mapping[str, Number]]
    actions: tuple[int, ...]
    thresholds: Mapping[str, Mapping[str, Number]]

    @classmethod
    def from_json(cls, d: object, where: str) -> RealScores:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)

        def metrics(v: object, at: str) -> dict[str, Number]:
            m = record(v, at)
            return {k: number(m, k, at) for k in ("precision", "balanced_precision")}

        def shifted(v: object, at: str) -> dict[str, Number]:
            extra = {"simulated_real"} & set(record(v, at))  # absent in studies before v7
            return metrics(v, at) | {k: number(record(v, at), k, at) for k in extra}

        return cls(
            number(d, "precision", where),
            number(d, "balanced_precision", where),
            _optional_numbers(d, "class_precision", where),
            counts(d, "action_counts", where),
            mapping(d, "sets", where, metrics),
            counts(d, "actions", where),
            mapping(d, "thresholds", where, shifted),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON these scores are stored as, key for key."""
        return {
            "precision": self.precision,
            "balanced_precision": self.balanced_precision,
            "class_precision": list(self.class_precision),
            "action_counts": list(self.action_counts),
            "sets": {k: dict(v) for k, v in self.sets.items()},
            "actions": list(self.actions),
            "thresholds": {k: dict(v) for k, v in self.thresholds.items()},
        }

    def on(self, benchmark_set: str, metric: str = "balanced_precision") -> Number:
        """``metric`` on one of the benchmark's sets; ValueError where the set is missing."""
        try:
            return self.sets[benchmark_set][metric]
        except KeyError:
            raise ValueError(f"the run holds no {benchmark_set}.{metric}") from None


@dataclass(frozen=True)
class LearnedBoundaries:
    """Where one policy's greedy action switches class along ContactRate on D_test.

    :func:`sfdqn.experiments.boundaries.switch_points` of the policy's greedy actions on D_test's
    distinct states: ``lower``, below which it increases the contact (None: it never does);
    ``upper``, above which it decreases it (None: never); ``agreement``, the share of states
    whose class the two reproduce.
    """

    lower: Number | None
    upper: Number | None
    agreement: Number

    @classmethod
    def from_json(cls, d: object, where: str) -> LearnedBoundaries:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        return cls(
            optional_number(d, "lower", where),
            optional_number(d, "upper", where),
            number(d, "agreement", where),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON these boundaries are stored as."""
        return {"lower": self.lower, "upper": self.upper, "agreement": self.agreement}


@dataclass(frozen=True)
class InputRun:
    """One training seed of one input in the input study.

    Attributes:
        seed: The training seed.
        final: The final weights on D_test.
        best: The weights chosen on D_val, on D_test.
        real: Weights (``final``, ``best``) -> their scores on the real presses.
        boundaries: Weights -> their learned boundaries on D_test.
        training_key: The key of the run (as a stored training run of the same settings has).
    """

    seed: int
    final: SimScores
    best: SimScores
    real: Mapping[str, RealScores]
    boundaries: Mapping[str, LearnedBoundaries]
    training_key: str

    @classmethod
    def from_json(cls, d: object, where: str) -> InputRun:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        return cls(
            count(d, "seed", where),
            SimScores.from_json(value(d, "final", where), f"{where}.final"),
            SimScores.from_json(value(d, "best", where), f"{where}.best"),
            mapping(d, "real", where, RealScores.from_json),
            mapping(d, "boundaries", where, LearnedBoundaries.from_json),
            text(d, "training_key", where),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON the run is stored as, key for key."""
        return {
            "seed": self.seed,
            "final": self.final.to_json(),
            "best": self.best.to_json(),
            "real": {w: r.to_json() for w, r in self.real.items()},
            "boundaries": {w: b.to_json() for w, b in self.boundaries.items()},
            "training_key": self.training_key,
        }

    def scores(self, weights: str) -> RealScores:
        """The real-frame scores of ``weights``; ValueError where the run holds none."""
        if weights not in self.real:
            raise ValueError(
                f"run of seed {self.seed} holds no real-frame scores of its {weights} weights"
            )
        return self.real[weights]


_READ = ("kinds", "seeds", "num_steps", "summary", "runs")


@dataclass(frozen=True)
class InputStudyResult:
    """The input study: per input (``kinds``) over ``seeds``, its summary and its runs.

    ``num_steps`` is M of the runs (None where not stored); ``runs`` maps each input to its
    :class:`InputRun` per seed; ``stored`` holds the result's other fields as stored.
    """

    kinds: tuple[str, ...]
    seeds: tuple[int, ...]
    num_steps: int | None
    summary: Mapping[str, InputSummary]
    runs: Mapping[str, tuple[InputRun, ...]]
    stored: Mapping[str, object]

    def has(self, kinds: Sequence[str]) -> bool:
        """Whether the study holds every input of ``kinds``."""
        return set(kinds) <= set(self.kinds)

    def score(self, kind: str, where: str, weights: str, metric: str) -> StoredInterval:
        """:meth:`InputSummary.score` of input ``kind``."""
        return self.summary[kind].score(where, weights, metric)

    def estimate(self, kind: str, where: str, weights: str, metric: str) -> float:
        """The estimate of :meth:`score` as a float (NaN where it is missing)."""
        est = self.score(kind, where, weights, metric).estimate
        return float("nan") if est is None else float(est)

    @classmethod
    def from_json(cls, d: object) -> InputStudyResult:
        """The typed result of ``input_study``'s JSON; ValueError names a bad field."""
        w = "inputs"
        d = record(d, w)
        kinds = tuple(text({"x": k}, "x", f"{w}.kinds") for k in _list(d, "kinds", w))
        summary = record(value(d, "summary", w), f"{w}.summary")
        missing = [k for k in kinds if k not in summary]
        if missing:
            raise ValueError(f"{w}.summary lacks the inputs {missing}")
        runs = record(d.get("runs", {}), f"{w}.runs")
        return cls(
            kinds,
            counts(d, "seeds", w),
            count(d, "num_steps", w) if "num_steps" in d else None,
            {str(k): InputSummary.from_json(v, f"{w}.summary.{k}") for k, v in summary.items()},
            {
                str(k): tuple(
                    InputRun.from_json(r, f"{w}.runs.{k}[{i}]")
                    for i, r in enumerate(_list(runs, k, f"{w}.runs"))
                )
                for k in runs
            },
            {k: v for k, v in d.items() if k not in _READ},
        )

    def to_json(self) -> dict[str, object]:
        """The JSON ``input_study`` stores: ``from_json(d).to_json() == d``."""
        out: dict[str, object] = dict(self.stored)
        out |= {"kinds": list(self.kinds), "seeds": list(self.seeds)}
        if self.num_steps is not None:
            out["num_steps"] = self.num_steps
        out["summary"] = {k: v.to_json() for k, v in self.summary.items()}
        if self.runs:
            out["runs"] = {k: [r.to_json() for r in v] for k, v in self.runs.items()}
        return out


def _list(d: Mapping[str, object], key: str, where: str) -> list[object]:
    v = value(d, key, where)
    if not isinstance(v, list):
        raise ValueError(f"{where}.{key} must be a list, got {type(v).__name__}")
    return v
