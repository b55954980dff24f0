"""The real-frame study's result, typed: what ``real_frames.json`` (and ``results.json``) hold.

:meth:`RealFrameResult.from_json` reads :func:`~sfdqn.experiments.real_frames.real_frame_study`'s
JSON and checks every field (a ValueError names the one it rejects);
:meth:`RealFrameResult.to_json` writes the same JSON back, key for key.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from sfdqn.experiments.stored import (
    Number,
    StoredInterval,
    count,
    counts,
    mapping,
    number,
    numbers,
    record,
    text,
    value,
)

__all__ = ["RealFrameResult", "RealReferences", "RealSummaryRow", "ReferenceScore"]

SCORE_COLUMNS: tuple[str, ...] = (
    "precision",
    "balanced_precision",
    "precision_below",
    "precision_in",
    "precision_above",
)
"""The scores of each summary row, each an interval over the training seeds."""


@dataclass(frozen=True)
class RealSummaryRow:
    """One model's final or best weights on one set: each score's mean over seeds, interval."""

    model: str
    weights: str
    set: str
    seeds: int
    scores: Mapping[str, StoredInterval]

    @classmethod
    def from_json(cls, d: object, where: str) -> RealSummaryRow:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        return cls(
            text(d, "model", where),
            text(d, "weights", where),
            text(d, "set", where),
            count(d, "seeds", where),
            {
                c: StoredInterval.from_json(value(d, c, where), f"{where}.{c}")
                for c in SCORE_COLUMNS
            },
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this part is stored as."""
        out: dict[str, object] = {
            "model": self.model,
            "weights": self.weights,
            "set": self.set,
            "seeds": self.seeds,
        }
        return out | {c: self.scores[c].to_json() for c in SCORE_COLUMNS}


@dataclass(frozen=True)
class ReferenceScore:
    """A reference policy's precision and class-balanced precision on one set."""

    precision: Number
    balanced_precision: Number

    @classmethod
    def from_json(cls, d: object, where: str) -> ReferenceScore:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        return cls(number(d, "precision", where), number(d, "balanced_precision", where))

    def to_json(self) -> dict[str, object]:
        """The JSON this part is stored as."""
        return {"precision": self.precision, "balanced_precision": self.balanced_precision}


@dataclass(frozen=True)
class RealReferences:
    """On one set: a uniformly random policy, the best constant action and the ContactRate rule.

    ``contact_rate_rule`` (:func:`~sfdqn.experiments.real_frames.contact_rate_rule`) scores 1 by
    construction: the bound for a policy whose input carries ContactRate.
    """

    random: ReferenceScore
    best_constant: ReferenceScore
    best_constant_action: int
    contact_rate_rule: ReferenceScore

    @classmethod
    def from_json(cls, d: object, where: str) -> RealReferences:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        return cls(
            ReferenceScore.from_json(value(d, "random", where), f"{where}.random"),
            ReferenceScore.from_json(value(d, "best-constant", where), f"{where}.best-constant"),
            count(d, "best_constant_action", where),
            ReferenceScore.from_json(
                value(d, "contact-rate-rule", where), f"{where}.contact-rate-rule"
            ),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this part is stored as."""
        return {
            "random": self.random.to_json(),
            "best-constant": self.best_constant.to_json(),
            "best_constant_action": self.best_constant_action,
            "contact-rate-rule": self.contact_rate_rule.to_json(),
        }


def _pair(d: Mapping[str, object], key: str, where: str) -> tuple[Number, ...]:
    v = numbers(d, key, where)
    if len(v) != 2:
        raise ValueError(f"{where}.{key} must hold 2 numbers, got {len(v)}")
    return v


@dataclass(frozen=True)
class RealFrameResult:
    """Chapter 12's real-frame study: see :func:`~sfdqn.experiments.real_frames.real_frame_study`.

    Keys of ``class_counts``, ``rate_gaps`` and ``references`` are the sets; of
    ``real_actions`` and ``joint_offsets`` ``"<model>/<weights>"``; ``joint_offsets`` maps each
    offset (rad, as text) to the share of real presses whose action stays the same.
    """

    summary: tuple[RealSummaryRow, ...]
    references: Mapping[str, RealReferences]
    class_counts: Mapping[str, tuple[int, ...]]
    real_actions: Mapping[str, tuple[int, ...]]
    rate_gaps: Mapping[str, tuple[Number, ...]]
    real_rates: tuple[Number, ...]
    alphas: tuple[Number, ...]
    joints: str
    joint_offsets: Mapping[str, Mapping[str, Number]]
    joint_spread: tuple[Number, ...] | None
    near_edges: int

    def row(self, model: str, weights: str, set_name: str) -> RealSummaryRow | None:
        """The summary row of ``model``'s ``weights`` on ``set_name``, or None."""
        return next(
            (r for r in self.summary if (r.model, r.weights, r.set) == (model, weights, set_name)),
            None,
        )

    def real_balanced(self) -> list[float]:
        """The class-balanced precisions on the real presses of every summarised group."""
        return [
            float(est)
            for r in self.summary
            if r.set == "real" and (est := r.scores["balanced_precision"].estimate) is not None
        ]

    @classmethod
    def from_json(cls, d: object) -> RealFrameResult:
        """The typed result of ``real_frame_study``'s JSON; ValueError names a bad field."""
        w = "real_frames"
        d = record(d, w)
        rows = value(d, "summary", w)
        if not isinstance(rows, list):
            raise ValueError(f"{w}.summary must be a list, got {type(rows).__name__}")

        def ints(v: object, where: str) -> tuple[int, ...]:
            return counts({"x": v}, "x", where)

        def nums(v: object, where: str) -> tuple[Number, ...]:
            return numbers({"x": v}, "x", where)

        def shares(v: object, where: str) -> dict[str, Number]:
            return mapping({"x": v}, "x", where, lambda s, at: number({"x": s}, "x", at))

        spread = d.get("joint_spread")
        return cls(
            summary=tuple(
                RealSummaryRow.from_json(r, f"{w}.summary[{i}]") for i, r in enumerate(rows)
            ),
            references=mapping(d, "references", w, RealReferences.from_json),
            class_counts=mapping(d, "class_counts", w, ints),
            real_actions=mapping(d, "real_actions", w, ints),
            rate_gaps=mapping(d, "rate_gaps", w, nums),
            real_rates=_pair(d, "real_rates", w),
            alphas=numbers(d, "alphas", w),
            joints=text(d, "joints", w),
            joint_offsets=mapping(d, "joint_offsets", w, shares),
            joint_spread=None if spread is None else _pair(d, "joint_spread", w),
            near_edges=count(d, "near_edges", w),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON ``real_frame_study`` stores: ``from_json(d).to_json() == d``."""
        out: dict[str, object] = {
            "summary": [r.to_json() for r in self.summary],
            "references": {k: v.to_json() for k, v in self.references.items()},
            "class_counts": {k: list(v) for k, v in self.class_counts.items()},
            "real_actions": {k: list(v) for k, v in self.real_actions.items()},
            "rate_gaps": {k: list(v) for k, v in self.rate_gaps.items()},
            "real_rates": list(self.real_rates),
            "alphas": list(self.alphas),
            "joints": self.joints,
            "joint_offsets": {k: dict(v) for k, v in self.joint_offsets.items()},
            "near_edges": self.near_edges,
        }
        if self.joint_spread is not None:
            out["joint_spread"] = list(self.joint_spread)
        return out
