"""The ceiling study's result, typed: what ``ceiling.json`` and ``results.json``'s ``ceiling`` hold.

:meth:`CeilingResult.from_json` reads :func:`~sfdqn.experiments.ceiling.ceiling_study`'s JSON
and checks every field (a ValueError names the one it rejects); :meth:`CeilingResult.to_json`
writes the same JSON back, key for key.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass

from sfdqn.experiments.ceiling.config import CeilingConfig
from sfdqn.experiments.stored import (
    Number,
    count,
    counts,
    mapping,
    number,
    numbers,
    optional_number,
    record,
    text,
    value,
)

__all__ = [
    "CeilingCost",
    "CeilingResult",
    "CeilingState",
    "ClassScores",
    "InBandGaps",
    "MonteCarlo",
    "ShareForTarget",
    "ShareSolveRecord",
    "TieBreaks",
    "TieRefinement",
]

_CLASSES = ("below", "in", "above")


@dataclass(frozen=True)
class ClassScores:
    """:func:`~sfdqn.experiments.ceiling.class_summary`'s scores of a set of states.

    ``precision`` weighted by D_test's class shares, ``class_precision`` per band class (None
    for a class without a state) and ``subset_mean`` unweighted.
    """

    precision: Number
    class_precision: Mapping[str, Number | None]
    subset_mean: Number

    @classmethod
    def from_json(cls, d: object, where: str) -> ClassScores:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        per = record(value(d, "class_precision", where), f"{where}.class_precision")
        return cls(
            number(d, "precision", where),
            {k: optional_number(per, k, f"{where}.class_precision") for k in _CLASSES},
            number(d, "subset_mean", where),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this part is stored as."""
        return {
            "precision": self.precision,
            "class_precision": dict(self.class_precision),
            "subset_mean": self.subset_mean,
        }


@dataclass(frozen=True)
class TieBreaks:
    """The Eq. 2-greedy policy's scores with its near-ties broken uniformly, at best, at worst."""

    expected: ClassScores
    best: ClassScores
    worst: ClassScores

    @classmethod
    def from_json(cls, d: object, where: str) -> TieBreaks:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        return cls(
            *(ClassScores.from_json(value(d, k, where), f"{where}.{k}") for k in _TIE_BREAKS)
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this part is stored as."""
        return {k: getattr(self, k).to_json() for k in _TIE_BREAKS}


_TIE_BREAKS = ("expected", "best", "worst")


@dataclass(frozen=True)
class InBandGaps:
    """``max_a Q - max_{a in A_uc} Q`` on the in-band states, their errors and histogram."""

    values: tuple[Number, ...]
    se: tuple[Number, ...]
    edges: tuple[Number, ...]
    counts: tuple[int, ...]
    share_within_eps: Number | None
    min: Number | None
    median: Number | None
    mean: Number | None
    max: Number | None

    @classmethod
    def from_json(cls, d: object, where: str) -> InBandGaps:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        return cls(
            numbers(d, "values", where),
            numbers(d, "se", where),
            numbers(d, "edges", where),
            counts(d, "counts", where),
            *(optional_number(d, k, where) for k in _GAP_STATS),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this part is stored as."""
        out: dict[str, object] = {
            "values": list(self.values),
            "se": list(self.se),
            "edges": list(self.edges),
            "counts": list(self.counts),
        }
        return out | {k: getattr(self, k) for k in _GAP_STATS}


_GAP_STATS = ("share_within_eps", "min", "median", "mean", "max")


@dataclass(frozen=True)
class ShareSolveRecord:
    """The in-band share of test states at which the target precision is reached (or None)."""

    p_in: Number | None
    share: Number | None
    note: str

    @classmethod
    def from_json(cls, d: object, where: str) -> ShareSolveRecord:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        return cls(
            optional_number(d, "p_in", where),
            optional_number(d, "share", where),
            text(d, "note", where),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this part is stored as."""
        return {"p_in": self.p_in, "share": self.share, "note": self.note}


@dataclass(frozen=True)
class ShareForTarget:
    """:func:`~sfdqn.experiments.ceiling.share_for_precision` for each tie-breaking."""

    target: Number
    p_in: Number | None
    solves: Mapping[str, ShareSolveRecord]
    test_in_band_share: Number
    precision_at_test_share: Number | None

    @classmethod
    def from_json(cls, d: object, where: str) -> ShareForTarget:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        return cls(
            number(d, "target", where),
            optional_number(d, "p_in", where),
            mapping(d, "solves", where, ShareSolveRecord.from_json),
            number(d, "test_in_band_share", where),
            optional_number(d, "precision_at_test_share", where),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this part is stored as."""
        return {
            "target": self.target,
            "p_in": self.p_in,
            "solves": {k: v.to_json() for k, v in self.solves.items()},
            "test_in_band_share": self.test_in_band_share,
            "precision_at_test_share": self.precision_at_test_share,
        }


@dataclass(frozen=True)
class CeilingState:
    """One studied state: its frame of the dataset, Q of each action and its good sets."""

    frame: int
    contact_rate: Number
    band_class: str
    q: tuple[Number, ...]
    se: tuple[Number, ...]
    strict: tuple[int, ...]
    paper: tuple[int, ...]
    true: tuple[int, ...]
    oracle_first: int
    probe: tuple[Number, ...]
    rollouts: int | None = None
    """Rollouts of this state where the study gave near-ties more (None: the config's)."""
    open_ties: tuple[int, ...] | None = None
    """The actions whose Eq. 2-greedy verdict the rollouts leave open after the refinement
    (:func:`~sfdqn.experiments.ceiling.study.near_ties`; None where the study gave no more)."""

    @classmethod
    def from_json(cls, d: object, where: str) -> CeilingState:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        band = text(d, "class", where)
        if band not in _CLASSES:
            raise ValueError(f"{where}.class must be one of {_CLASSES}, got {band!r}")
        return cls(
            count(d, "frame", where),
            number(d, "contact_rate", where),
            band,
            numbers(d, "q", where),
            numbers(d, "se", where),
            counts(d, "strict", where),
            counts(d, "paper", where),
            counts(d, "true", where),
            count(d, "oracle_first", where),
            numbers(d, "probe", where),
            count(d, "rollouts", where) if "rollouts" in d else None,
            counts(d, "open", where) if "open" in d else None,
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this part is stored as."""
        return (
            {
                "frame": self.frame,
                "contact_rate": self.contact_rate,
                "class": self.band_class,
                "q": list(self.q),
                "se": list(self.se),
                "strict": list(self.strict),
                "paper": list(self.paper),
                "true": list(self.true),
                "oracle_first": self.oracle_first,
                "probe": list(self.probe),
            }
            | ({} if self.rollouts is None else {"rollouts": self.rollouts})
            | ({} if self.open_ties is None else {"open": list(self.open_ties)})
        )


@dataclass(frozen=True)
class CeilingCost:
    """What the study cost: seconds (wall and CPU) to collect again and to estimate Q."""

    recollect_seconds: Number
    recollect_cpu_seconds: Number
    q_seconds: Number
    q_cpu_seconds: Number
    rollouts: int
    steps: int
    seconds_per_state_action_rollout: Number
    cpu_seconds_per_state_action_rollout: Number
    seconds_per_step: Number
    total_seconds: Number
    total_cpu_seconds: Number

    @classmethod
    def from_json(cls, d: object, where: str) -> CeilingCost:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        return cls(
            **{
                f: count(d, f, where) if f in ("rollouts", "steps") else number(d, f, where)
                for f in cls.__dataclass_fields__
            }
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this part is stored as."""
        return asdict(self)


@dataclass(frozen=True)
class MonteCarlo:
    """The Monte-Carlo errors of Q and of the in-band gaps, and the decisions they could flip."""

    q_se_mean: Number
    q_se_max: Number
    gap_se_mean: Number | None
    gap_se_max: Number | None
    decisions_within_2se_of_eps: int
    terminated_rollouts: int

    @classmethod
    def from_json(cls, d: object, where: str) -> MonteCarlo:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        return cls(
            number(d, "q_se_mean", where),
            number(d, "q_se_max", where),
            optional_number(d, "gap_se_mean", where),
            optional_number(d, "gap_se_max", where),
            count(d, "decisions_within_2se_of_eps", where),
            count(d, "terminated_rollouts", where),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this part is stored as."""
        return asdict(self)


@dataclass(frozen=True)
class TieRefinement:
    """More rollouts where the first left a near-tie (``sfdqn lookahead``; None in the book's).

    Attributes:
        rollouts: Rollouts in all of a state that held a near-tie.
        first_rollouts: Rollouts every state got first (the config's).
        states: States that got more.
        decisions_before: Near-tie decisions after the first rollouts (the monte-carlo count
            is the one after the refinement).
        states_changed: States whose Eq. 2-greedy set the refinement changed.
        paper_expected_before: The estimate (paper precision, ties at random, class-weighted)
            before the refinement; None where a weighted class had no state.
        seconds: Wall seconds of the further rollouts.
        cpu_seconds: Their CPU seconds.
    """

    rollouts: int
    first_rollouts: int
    states: int
    decisions_before: int
    states_changed: int
    paper_expected_before: Number | None
    seconds: Number
    cpu_seconds: Number

    @classmethod
    def from_json(cls, d: object, where: str) -> TieRefinement:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        ints = ("rollouts", "first_rollouts", "states", "decisions_before", "states_changed")
        return cls(
            *(count(d, f, where) for f in ints),
            optional_number(d, "paper_expected_before", where),
            number(d, "seconds", where),
            number(d, "cpu_seconds", where),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this part is stored as."""
        return asdict(self)


def _config(d: object, where: str) -> CeilingConfig:
    d = record(d, where)
    try:
        return CeilingConfig(
            **{
                k: tuple(v) if isinstance(v, list) else v
                for k, v in d.items()
                if k in CeilingConfig.__dataclass_fields__
            }
        )
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from exc


def _listed(d: dict[str, object]) -> dict[str, object]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


@dataclass(frozen=True)
class CeilingResult:
    """The lookahead estimate on D_test (chapter 9), as :func:`~.ceiling_study` stores it.

    ``eq2_greedy`` holds the Eq. 2-greedy policy's scores judged by the paper's rule (``paper``)
    and by the true good sets (``true``); ``references`` each reference policy's scores on the
    strict, true and paper good sets; ``ties`` the further rollouts of the states that held a
    near-tie, where the study ran them (:class:`TieRefinement`).
    """

    config: CeilingConfig
    truncation_bound: Number
    r_max: Number
    gamma_networks: Number
    num_test_states: int
    num_states: int
    test_class_shares: Mapping[str, Number]
    subset_class_counts: Mapping[str, int]
    eq2_greedy: Mapping[str, TieBreaks]
    strict_set_size: ClassScores
    references: Mapping[str, Mapping[str, ClassScores]]
    in_band_gaps: InBandGaps
    share_for_target: ShareForTarget
    monte_carlo: MonteCarlo
    cost: CeilingCost
    states: tuple[CeilingState, ...]
    method: Mapping[str, str]
    ties: TieRefinement | None = None

    @property
    def paper(self) -> TieBreaks:
        """The Eq. 2-greedy policy judged by the paper's rule (Sec. V-B)."""
        return self.eq2_greedy["paper"]

    @classmethod
    def from_json(cls, d: object) -> CeilingResult:
        """The typed result of ``ceiling_study``'s JSON; ValueError names a bad field."""
        w = "ceiling"
        d = record(d, w)
        states = value(d, "states", w)
        if not isinstance(states, list):
            raise ValueError(f"{w}.states must be a list, got {type(states).__name__}")
        if "paper" not in record(value(d, "eq2_greedy", w), f"{w}.eq2_greedy"):
            raise ValueError(f"{w}.eq2_greedy.paper is missing")

        def refs(v: object, where: str) -> dict[str, ClassScores]:
            return mapping({"x": v}, "x", where, ClassScores.from_json)

        def nums(v: object, where: str) -> Number:
            return number({"x": v}, "x", where)

        def opt(v: object, where: str) -> Number | None:
            return optional_number({"x": v}, "x", where)

        def ints(v: object, where: str) -> int:
            return count({"x": v}, "x", where)

        def words(v: object, where: str) -> str:
            return text({"x": v}, "x", where)

        return cls(
            config=_config(value(d, "config", w), f"{w}.config"),
            truncation_bound=number(d, "truncation_bound", w),
            r_max=number(d, "r_max", w),
            gamma_networks=number(d, "gamma_networks", w),
            num_test_states=count(d, "num_test_states", w),
            num_states=count(d, "num_states", w),
            test_class_shares=mapping(d, "test_class_shares", w, nums),
            subset_class_counts=mapping(d, "subset_class_counts", w, ints),
            eq2_greedy=mapping(d, "eq2_greedy", w, TieBreaks.from_json),
            strict_set_size=ClassScores.from_json(
                value(d, "strict_set_size", w), f"{w}.strict_set_size"
            ),
            references=mapping(d, "references", w, refs),
            in_band_gaps=InBandGaps.from_json(value(d, "in_band_gaps", w), f"{w}.in_band_gaps"),
            share_for_target=ShareForTarget.from_json(
                value(d, "share_for_target", w), f"{w}.share_for_target"
            ),
            monte_carlo=MonteCarlo.from_json(value(d, "monte_carlo", w), f"{w}.monte_carlo"),
            cost=CeilingCost.from_json(value(d, "cost", w), f"{w}.cost"),
            states=tuple(
                CeilingState.from_json(s, f"{w}.states[{i}]") for i, s in enumerate(states)
            ),
            method=mapping(d, "method", w, words),
            ties=(
                TieRefinement.from_json(d["tie_refinement"], f"{w}.tie_refinement")
                if "tie_refinement" in d
                else None
            ),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON ``ceiling_study`` stores: ``from_json(d).to_json() == d``."""
        return {
            "config": _listed(asdict(self.config)),
            "truncation_bound": self.truncation_bound,
            "r_max": self.r_max,
            "gamma_networks": self.gamma_networks,
            "num_test_states": self.num_test_states,
            "num_states": self.num_states,
            "test_class_shares": dict(self.test_class_shares),
            "subset_class_counts": dict(self.subset_class_counts),
            "eq2_greedy": {k: v.to_json() for k, v in self.eq2_greedy.items()},
            "strict_set_size": self.strict_set_size.to_json(),
            "references": {
                name: {k: v.to_json() for k, v in ref.items()}
                for name, ref in self.references.items()
            },
            "in_band_gaps": self.in_band_gaps.to_json(),
            "share_for_target": self.share_for_target.to_json(),
            "monte_carlo": self.monte_carlo.to_json(),
            "cost": self.cost.to_json(),
            "states": [s.to_json() for s in self.states],
            "method": dict(self.method),
        } | ({} if self.ties is None else {"tie_refinement": self.ties.to_json()})
