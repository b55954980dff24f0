"""The conditions map's studies' results, typed: its cells in closed loop and on the real presses.

:class:`MapClosedLoopResult` is what :func:`sfdqn.experiments.map_closed_loop.map_closed_loop`
stores (``<map>-closed-loop.json``), :class:`MapRealResult` what
:func:`~sfdqn.experiments.map_closed_loop.map_real_frames` stores (``<map>-real-frames.json``).
``from_json`` checks every field (a ValueError names the one it rejects); ``to_json`` writes the
same JSON back, key for key.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from sfdqn.experiments.stored import (
    Number,
    StoredInterval,
    count,
    counts,
    number,
    record,
    text,
    value,
)

__all__ = [
    "JointReading",
    "MapClosedLoopResult",
    "MapLoopCell",
    "MapRealCell",
    "MapRealResult",
    "MapRealSeed",
]

Scalar = str | int | float | bool | None
"""A value of a map cell's field, or of one closed-loop row."""

LOOP_SHARES: tuple[str, ...] = ("sfdqn", "proportional", "oracle", "difference")
"""The intervals of a closed-loop cell: SFDQN's share of steps in band, the references', and
SFDQN − proportional paired by surface and world."""

REAL_SETS: tuple[str, ...] = ("real", "semi-real", "simulated-real")
"""The real-frame benchmark's sets a map cell keeps."""

_METRICS: tuple[str, ...] = ("precision", "balanced_precision")


def _scalars(v: object, where: str) -> dict[str, Scalar]:
    d = record(v, where)
    for k, x in d.items():
        if x is not None and not isinstance(x, str | int | float | bool):
            raise ValueError(f"{where}.{k} must be a number, a string or null, got {x!r}")
    return dict(d)


def _list(d: Mapping[str, object], key: str, where: str) -> list[object]:
    v = value(d, key, where)
    if not isinstance(v, list):
        raise ValueError(f"{where}.{key} must be a list, got {type(v).__name__}")
    return v


def _texts(d: Mapping[str, object], key: str, where: str) -> tuple[str, ...]:
    return tuple(
        text({"x": x}, "x", f"{where}.{key}[{i}]") for i, x in enumerate(_list(d, key, where))
    )


def fields_in_words(fields: Mapping[str, Scalar]) -> str:
    """A map cell's varying fields as "env.arm.delta = 0.001, dqn.network.image_input = mask"."""
    return ", ".join(
        f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in fields.items()
    )


@dataclass(frozen=True)
class MapLoopCell:
    """One map cell in closed loop: its point, varying fields, policy seeds and shares in band."""

    point: int
    fields: Mapping[str, Scalar]
    policy_seeds: tuple[int, ...]
    pairs: int
    shares: Mapping[str, StoredInterval]

    @property
    def sfdqn(self) -> StoredInterval:
        """SFDQN's share of steps in the band (mean over surface-world pairs)."""
        return self.shares["sfdqn"]

    @property
    def proportional(self) -> StoredInterval:
        """The proportional controller's share of steps in the band."""
        return self.shares["proportional"]

    @property
    def difference(self) -> StoredInterval:
        """SFDQN − proportional, paired by surface and world."""
        return self.shares["difference"]

    @classmethod
    def from_json(cls, d: object, where: str) -> MapLoopCell:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        if count(d, "cell", where) != count(d, "point", where):
            raise ValueError(f"{where}.cell must equal its point")
        return cls(
            count(d, "point", where),
            _scalars(value(d, "fields", where), f"{where}.fields"),
            counts(d, "policy_seeds", where),
            count(d, "pairs", where),
            {k: StoredInterval.from_json(value(d, k, where), f"{where}.{k}") for k in LOOP_SHARES},
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this cell is stored as."""
        out: dict[str, object] = {
            "point": self.point,
            "fields": dict(self.fields),
            "policy_seeds": list(self.policy_seeds),
            "cell": self.point,
            "pairs": self.pairs,
        }
        return out | {k: self.shares[k].to_json() for k in LOOP_SHARES}


@dataclass(frozen=True)
class MapClosedLoopResult:
    """The map's cells in closed loop, with the runs they summarise (``rows``, no traces)."""

    version: int
    spec: str
    surfaces: tuple[str, ...]
    worlds: tuple[int, ...]
    cells: tuple[MapLoopCell, ...]
    rows: tuple[Mapping[str, Scalar], ...]
    seconds: Number

    @classmethod
    def from_json(cls, d: object) -> MapClosedLoopResult:
        """The typed result of ``map_closed_loop``'s JSON; ValueError names a bad field."""
        w = "map_closed_loop"
        d = record(d, w)
        return cls(
            count(d, "version", w),
            text(d, "spec", w),
            _texts(d, "surfaces", w),
            counts(d, "worlds", w),
            tuple(
                MapLoopCell.from_json(c, f"{w}.cells[{i}]")
                for i, c in enumerate(_list(d, "cells", w))
            ),
            tuple(_scalars(r, f"{w}.rows[{i}]") for i, r in enumerate(_list(d, "rows", w))),
            number(d, "seconds", w),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON ``map_closed_loop`` stores: ``from_json(d).to_json() == d``."""
        return {
            "version": self.version,
            "spec": self.spec,
            "surfaces": list(self.surfaces),
            "worlds": list(self.worlds),
            "cells": [c.to_json() for c in self.cells],
            "rows": [dict(r) for r in self.rows],
            "seconds": self.seconds,
        }


@dataclass(frozen=True)
class JointReading:
    """Joints 3 and 4 moved by ``offset`` rad: actions kept and the class-balanced precision."""

    offset: Number
    agreement: StoredInterval
    balanced_precision: StoredInterval

    @classmethod
    def from_json(cls, d: object, where: str) -> JointReading:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)
        return cls(
            number(d, "offset", where),
            StoredInterval.from_json(value(d, "agreement", where), f"{where}.agreement"),
            StoredInterval.from_json(
                value(d, "balanced_precision", where), f"{where}.balanced_precision"
            ),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this reading is stored as."""
        return {
            "offset": self.offset,
            "agreement": self.agreement.to_json(),
            "balanced_precision": self.balanced_precision.to_json(),
        }


@dataclass(frozen=True)
class MapRealSeed:
    """One training seed of a cell: its scores per set and its joint sensitivity, as stored."""

    seed: int
    sets: Mapping[str, Mapping[str, Number]]
    joints: tuple[Mapping[str, Number], ...]

    @classmethod
    def from_json(cls, d: object, where: str) -> MapRealSeed:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)

        def scores(v: object, at: str) -> dict[str, Number]:
            inner = record(v, at)
            return {m: number(inner, m, at) for m in inner}

        return cls(
            count(d, "seed", where),
            {s: scores(value(d, s, where), f"{where}.{s}") for s in REAL_SETS},
            tuple(
                scores(j, f"{where}.joints[{i}]") for i, j in enumerate(_list(d, "joints", where))
            ),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this seed is stored as."""
        out: dict[str, object] = {"seed": self.seed}
        out |= {s: dict(self.sets[s]) for s in REAL_SETS}
        return out | {"joints": [dict(j) for j in self.joints]}


@dataclass(frozen=True)
class MapRealCell:
    """One map cell's final policies on the real presses and the matched simulated sets."""

    point: int
    fields: Mapping[str, Scalar]
    seeds: tuple[MapRealSeed, ...]
    sets: Mapping[str, Mapping[str, StoredInterval]]
    joints: tuple[JointReading, ...] = ()

    def balanced(self, set_name: str) -> StoredInterval:
        """The class-balanced precision on ``set_name``, with its interval over seeds."""
        return self.sets[set_name]["balanced_precision"]

    def joints_at(self, offset: float) -> JointReading | None:
        """The reading with the joints moved by ``offset`` rad, or None."""
        return next((j for j in self.joints if abs(j.offset - offset) <= 1e-9), None)

    @classmethod
    def from_json(cls, d: object, where: str) -> MapRealCell:
        """Read the JSON at ``where``; a ValueError names the field it rejects."""
        d = record(d, where)

        def scores(v: object, at: str) -> dict[str, StoredInterval]:
            inner = record(v, at)
            return {m: StoredInterval.from_json(value(inner, m, at), f"{at}.{m}") for m in _METRICS}

        return cls(
            count(d, "point", where),
            _scalars(value(d, "fields", where), f"{where}.fields"),
            tuple(
                MapRealSeed.from_json(s, f"{where}.seeds[{i}]")
                for i, s in enumerate(_list(d, "seeds", where))
            ),
            {s: scores(value(d, s, where), f"{where}.{s}") for s in REAL_SETS},
            tuple(
                JointReading.from_json(j, f"{where}.joints[{i}]")
                for i, j in enumerate(_list(d, "joints", where) if "joints" in d else [])
            ),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON this cell is stored as."""
        out: dict[str, object] = {
            "point": self.point,
            "fields": dict(self.fields),
            "seeds": [s.to_json() for s in self.seeds],
        }
        out |= {s: {m: iv.to_json() for m, iv in self.sets[s].items()} for s in REAL_SETS}
        if not self.joints:  # a result from before the joints' sensitivity was measured
            return out
        return out | {"joints": [j.to_json() for j in self.joints]}


@dataclass(frozen=True)
class MapRealResult:
    """The map's cells on the real-frame benchmark (final weights)."""

    version: int
    spec: str
    cells: tuple[MapRealCell, ...]

    def cell(self, point: int) -> MapRealCell | None:
        """The cell of ``point``, or None where it has no real-frame scores."""
        return next((c for c in self.cells if c.point == point), None)

    @classmethod
    def from_json(cls, d: object) -> MapRealResult:
        """The typed result of ``map_real_frames``' JSON; ValueError names a bad field."""
        w = "map_real_frames"
        d = record(d, w)
        return cls(
            count(d, "version", w),
            text(d, "spec", w),
            tuple(
                MapRealCell.from_json(c, f"{w}.cells[{i}]")
                for i, c in enumerate(_list(d, "cells", w))
            ),
        )

    def to_json(self) -> dict[str, object]:
        """The JSON ``map_real_frames`` stores: ``from_json(d).to_json() == d``."""
        return {
            "version": self.version,
            "spec": self.spec,
            "cells": [c.to_json() for c in self.cells],
        }
