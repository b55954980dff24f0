"""The network-input study's result, typed: what ``inputs*.json`` holds (chapter 10).

:meth:`InputStudyResult.from_json` reads :func:`sfdqn.experiments.input_study.input_study`'s JSON:
its inputs (``kinds``), seeds, and per input the summary over seeds (each score an interval),
checking every field it reads (a ValueError names the one it rejects); each seed's run stays as
stored, for :func:`sfdqn.experiments.transfer.transfer_verdict`, and so does what no reader
reads (the method, costs, the datasets' checks). :meth:`InputStudyResult.to_json` writes the
same JSON back, key for key.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from sfdqn.experiments.stored import StoredInterval, count, counts, record, text, value

__all__ = ["InputStudyResult", "InputSummary"]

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
    benchmark (None in a result from before it).
    """

    sim: Scores
    real: Scores
    sets: Mapping[str, Scores] | None = None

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
        sets = None
        if "sets" in d:
            sets = {
                str(k): _scores(v, f"{where}.sets.{k}")
                for k, v in record(d["sets"], f"{where}.sets").items()
            }
        return cls(
            _scores(value(d, "sim", where), f"{where}.sim"),
            _scores(value(d, "real", where), f"{where}.real"),
            sets,
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this input's summary is stored as."""
        out: dict[str, object] = {"sim": _scores_json(self.sim), "real": _scores_json(self.real)}
        if self.sets is not None:
            out["sets"] = {k: _scores_json(v) for k, v in self.sets.items()}
        return out


_READ = ("kinds", "seeds", "num_steps", "summary", "runs")


@dataclass(frozen=True)
class InputStudyResult:
    """The input study: per input (``kinds``) over ``seeds``, its summary and its runs.

    ``num_steps`` is M of the runs (None where not stored); ``runs`` maps each input to one
    stored record per seed; ``stored`` holds the result's other fields as stored.
    """

    kinds: tuple[str, ...]
    seeds: tuple[int, ...]
    num_steps: int | None
    summary: Mapping[str, InputSummary]
    runs: Mapping[str, tuple[Mapping[str, object], ...]]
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
                    record(r, f"{w}.runs.{k}[{i}]")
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
            out["runs"] = {k: [dict(r) for r in v] for k, v in self.runs.items()}
        return out


def _list(d: Mapping[str, object], key: str, where: str) -> list[object]:
    v = value(d, key, where)
    if not isinstance(v, list):
        raise ValueError(f"{where}.{key} must be a list, got {type(v).__name__}")
    return v
