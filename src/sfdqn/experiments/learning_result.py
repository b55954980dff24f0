"""The learning-curve study's typed result: each run's curves over seeds and the references.

:class:`CurveSummary` is one run's curves (``results.json``'s ``learning_curves[model]``),
:class:`References` the floors and ceilings of precision on D_test, :class:`LearningCurvesResult`
the study of chapter 6 (:mod:`sfdqn.experiments.learning_curves`), each with ``to_json`` and a
``from_json`` that names a bad field.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from sfdqn.experiments import result_json as rj
from sfdqn.metrics import BAND_CLASSES

if TYPE_CHECKING:
    from sfdqn.experiments.store import TrainRecord

__all__ = ["CurveSummary", "LearningCurvesResult", "References"]


@dataclass(frozen=True, eq=False)
class CurveSummary:
    """The curves and best evaluations of the seeds of one run (Algorithm 2, Fig. 7).

    The form ``results.json`` holds per model (``learning_curves``, ``update_modes``,
    ``offline_alternatives``) and :func:`sfdqn.claims.claims_table` reads.

    Attributes:
        eval_steps: (K,) the timeSteps of the evaluations (every E of Algorithm 2).
        seeds: (S,) the training seeds.
        precision: (S, K) paper precision on D_test (Sec. V-B) per seed and evaluation.
        true_precision: (S, K) the same judged by the simulator's ground truth.
        val_precision: (S, K) paper precision on D_val, on which the best weights are chosen.
        class_precision: (S, K, 3) precision below, in and above the band.
        best_step: (S,) the step chosen on D_val (0: none).
        best_precision: (S,) paper precision on D_test at that step.
        best_true_precision: (S,) true precision on D_test at that step (NaN without one).
        seconds: (S,) training seconds of the call that ran each seed (NaN where unknown).
    """

    eval_steps: NDArray[np.int64]
    seeds: NDArray[np.int64]
    precision: NDArray[np.float64]
    true_precision: NDArray[np.float64]
    val_precision: NDArray[np.float64]
    class_precision: NDArray[np.float64]
    best_step: NDArray[np.int64]
    best_precision: NDArray[np.float64]
    best_true_precision: NDArray[np.float64]
    seconds: NDArray[np.float64]

    SCHEMA = 1
    """The version of :meth:`to_json`'s layout that :meth:`from_json` reads."""

    def __post_init__(self) -> None:
        s, k = len(self.seeds), len(self.eval_steps)
        for name in ("precision", "true_precision", "val_precision"):
            if np.shape(getattr(self, name)) != (s, k):
                raise ValueError(f"{name} must have shape ({s}, {k}) (seeds, evaluations)")
        if np.shape(self.class_precision) != (s, k, len(BAND_CLASSES)):
            raise ValueError(f"class_precision must have shape ({s}, {k}, {len(BAND_CLASSES)})")
        for name in ("best_step", "best_precision", "best_true_precision", "seconds"):
            if np.shape(getattr(self, name)) != (s,):
                raise ValueError(f"{name} must have one value per seed ({s})")

    @classmethod
    def from_records(cls, recs: list[TrainRecord]) -> CurveSummary:
        """The summary of the training runs ``recs`` (one per seed, the same protocol)."""
        if not recs:
            raise ValueError("a curve summary needs at least one training run")

        def at_best(r: TrainRecord, curve: str) -> float:
            step = int(r.meta["best_step"])
            row = int(np.searchsorted(r.curves["eval_steps"], step))
            return float(r.curves[curve][row]) if step > 0 else float("nan")

        def stack(curve: str) -> NDArray[np.float64]:
            return np.stack([r.curves[curve] for r in recs]).astype(np.float64)

        return cls(
            eval_steps=np.asarray(recs[0].curves["eval_steps"], dtype=np.int64),
            seeds=np.array([int(r.meta["seed"]) for r in recs], dtype=np.int64),
            precision=stack("precision"),
            true_precision=stack("true_precision"),
            val_precision=stack("val_precision"),
            class_precision=stack("class_precision"),
            best_step=np.array([int(r.meta["best_step"]) for r in recs], dtype=np.int64),
            best_precision=np.array([float(r.meta["best_precision"]) for r in recs]),
            best_true_precision=np.array([at_best(r, "true_precision") for r in recs]),
            seconds=np.array([float(r.meta.get("seconds_this_call", np.nan)) for r in recs]),
        )

    def to_json(self) -> dict[str, object]:
        """The layout of ``results.json`` (lists of numbers, in the order of the attributes)."""
        return {
            "eval_steps": self.eval_steps.tolist(),
            "seeds": self.seeds.tolist(),
            "precision": self.precision.tolist(),
            "true_precision": self.true_precision.tolist(),
            "val_precision": self.val_precision.tolist(),
            "class_precision": self.class_precision.tolist(),
            "best_step": self.best_step.tolist(),
            "best_precision": self.best_precision.tolist(),
            "best_true_precision": self.best_true_precision.tolist(),
            "seconds": self.seconds.tolist(),
        }

    @classmethod
    def from_json(cls, d: object, where: str = "learning curve") -> CurveSummary:
        """A summary from :meth:`to_json`'s layout.

        Raises:
            ValueError: a field is missing, not a list of numbers, or of the wrong shape.
        """
        d = rj.record(d, where)
        rj.check_schema(d, cls.SCHEMA, where)

        def arr(key: str, ndim: int, integers: bool = False) -> NDArray:
            return rj.array(d, key, where, ndim, integers=integers)

        try:
            return cls(
                eval_steps=arr("eval_steps", 1, True),
                seeds=arr("seeds", 1, True),
                precision=arr("precision", 2),
                true_precision=arr("true_precision", 2),
                val_precision=arr("val_precision", 2),
                class_precision=arr("class_precision", 3),
                best_step=arr("best_step", 1, True),
                best_precision=arr("best_precision", 1),
                best_true_precision=arr("best_true_precision", 1),
                seconds=arr("seconds", 1),
            )
        except ValueError as err:
            if str(err).startswith(where):
                raise
            raise ValueError(f"{where}: {err}") from None


@dataclass(frozen=True)
class References:
    """:func:`reference_precisions` typed: the floors and ceilings of precision on D_test.

    Attributes:
        random: A uniformly random policy, by the paper's good sets (Sec. V-B).
        behaviour: The behaviour policy's own actions (Algorithm 1), by the paper's good sets.
        constant: The best single action for every state, by the paper's good sets.
        random_true: ``random`` judged by the simulator's ground truth.
        behaviour_true: ``behaviour`` judged by the ground truth.
        constant_true: ``constant`` judged by the ground truth.
        oracle: The share of test states where some action is truly good.
        oracle_paper: The same share for the paper's good sets (1.0 in results without it).
    """

    random: float
    behaviour: float
    constant: float
    random_true: float
    behaviour_true: float
    constant_true: float
    oracle: float
    oracle_paper: float = 1.0

    def to_json(self) -> dict[str, float]:
        """The layout of ``results.json``'s ``references``."""
        return {
            "random": self.random,
            "behaviour": self.behaviour,
            "constant": self.constant,
            "random_true": self.random_true,
            "behaviour_true": self.behaviour_true,
            "constant_true": self.constant_true,
            "oracle": self.oracle,
            "oracle_paper": self.oracle_paper,
        }

    @classmethod
    def from_json(cls, d: object, where: str = "references") -> References:
        """The references from :meth:`to_json`'s layout; ValueError naming a bad field."""
        d = rj.record(d, where)
        keys = ("random", "behaviour", "constant", "random_true", "behaviour_true")
        values = {k: rj.number(d, k, where) for k in (*keys, "constant_true", "oracle")}
        paper = rj.optional_number(d, "oracle_paper", where)
        return cls(**values, oracle_paper=1.0 if paper is None else paper)


@dataclass(frozen=True, eq=False)
class LearningCurvesResult:
    """The study of chapter 6: every model's curves over seeds, the references, the weights.

    Attributes:
        curves: Model name -> its :class:`CurveSummary` (the book's update mode).
        references: The floors and ceilings of precision on D_test (:class:`References`).
        class_shares: (3,) shares of D_test's distinct states below, in and above the band
            (:func:`class_shares`); None in results without them.
    """

    curves: Mapping[str, CurveSummary]
    references: References
    class_shares: NDArray[np.float64] | None = None

    SCHEMA = 1
    """The version of :meth:`to_json`'s layout that :meth:`from_json` reads."""

    def to_json(self) -> dict[str, object]:
        """``results.json``'s keys ``learning_curves``, ``references``, ``test_class_shares``."""
        out: dict[str, object] = {
            "references": self.references.to_json(),
            "learning_curves": {m: c.to_json() for m, c in self.curves.items()},
        }
        if self.class_shares is not None:
            out["test_class_shares"] = self.class_shares.tolist()
        return out

    @classmethod
    def from_json(cls, d: object) -> LearningCurvesResult:
        """The study from :meth:`to_json`'s keys, e.g. ``results.json`` itself.

        Raises:
            ValueError: a key is missing or a field is not of its type (the error names it).
        """
        d = rj.record(d, "learning curves")
        rj.check_schema(d, cls.SCHEMA, "learning curves")
        curves = rj.mapping(d, "learning_curves", "results")
        shares = None
        if d.get("test_class_shares") is not None:
            shares = rj.array(d, "test_class_shares", "results", 1)
            if shares.shape != (len(BAND_CLASSES),):
                raise ValueError(f"results: 'test_class_shares' must hold {len(BAND_CLASSES)}")
        return cls(
            curves={
                m: CurveSummary.from_json(c, f"learning curve {m!r}") for m, c in curves.items()
            },
            references=References.from_json(rj.mapping(d, "references", "results")),
            class_shares=shares,
        )
