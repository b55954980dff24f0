"""Reading a study's stored JSON into typed fields: each check names the field it rejects.

A study's frozen result reads its JSON (``from_json``) with these helpers and writes it back
(``to_json``) unchanged: a number keeps its JSON type (an ``int`` stays an ``int``), so a result
read and written again is equal to what was stored, byte for byte once dumped.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TypeVar

from sfdqn.intervals import CONFIDENCE, Interval, format_value

__all__ = [
    "StoredInterval",
    "count",
    "counts",
    "format_stored",
    "mapping",
    "number",
    "numbers",
    "optional_number",
    "record",
    "text",
    "value",
]

T = TypeVar("T")
Number = int | float


def record(d: object, where: str) -> Mapping[str, object]:
    """``d`` as a JSON object, or a ValueError naming ``where``."""
    if not isinstance(d, Mapping):
        raise ValueError(f"{where} must be a JSON object, got {type(d).__name__}")
    return d


def value(d: Mapping[str, object], key: str, where: str) -> object:
    """``d[key]``, or a ValueError naming ``where.key`` when it is missing."""
    if key not in d:
        raise ValueError(f"{where}.{key} is missing")
    return d[key]


def number(d: Mapping[str, object], key: str, where: str) -> Number:
    """``d[key]`` as a number (an int stays an int), or a ValueError naming the field."""
    v = value(d, key, where)
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ValueError(f"{where}.{key} must be a number, got {v!r}")
    return v


def optional_number(d: Mapping[str, object], key: str, where: str) -> Number | None:
    """``d[key]`` as a number or None, or a ValueError naming the field."""
    return None if value(d, key, where) is None else number(d, key, where)


def count(d: Mapping[str, object], key: str, where: str) -> int:
    """``d[key]`` as a whole number, or a ValueError naming the field."""
    v = value(d, key, where)
    if isinstance(v, bool) or not isinstance(v, int):
        raise ValueError(f"{where}.{key} must be an integer, got {v!r}")
    return v


def text(d: Mapping[str, object], key: str, where: str) -> str:
    """``d[key]`` as a string, or a ValueError naming the field."""
    v = value(d, key, where)
    if not isinstance(v, str):
        raise ValueError(f"{where}.{key} must be a string, got {v!r}")
    return v


def numbers(d: Mapping[str, object], key: str, where: str) -> tuple[Number, ...]:
    """``d[key]`` as a list of numbers, or a ValueError naming the field."""
    v = value(d, key, where)
    if not isinstance(v, list | tuple):
        raise ValueError(f"{where}.{key} must be a list, got {type(v).__name__}")
    return tuple(number({"x": x}, "x", f"{where}.{key}[{i}]") for i, x in enumerate(v))


def counts(d: Mapping[str, object], key: str, where: str) -> tuple[int, ...]:
    """``d[key]`` as a list of whole numbers, or a ValueError naming the field."""
    v = value(d, key, where)
    if not isinstance(v, list | tuple):
        raise ValueError(f"{where}.{key} must be a list, got {type(v).__name__}")
    return tuple(count({"x": x}, "x", f"{where}.{key}[{i}]") for i, x in enumerate(v))


def mapping(
    d: Mapping[str, object], key: str, where: str, read: Callable[[object, str], T]
) -> dict[str, T]:
    """``d[key]`` as a JSON object whose every value ``read(value, where)`` checks."""
    inner = record(value(d, key, where), f"{where}.{key}")
    return {str(k): read(v, f"{where}.{key}.{k}") for k, v in inner.items()}


@dataclass(frozen=True)
class StoredInterval:
    """An interval as a study stores it: ``estimate``, ``low``, ``high``, each a number or None.

    None (or NaN) ends mean no interval (one seed); a None estimate, no value at all. ``n``, the
    number of values resampled, where the study stores it.
    """

    estimate: Number | None
    low: Number | None
    high: Number | None
    n: int | None = None

    @classmethod
    def from_json(cls, d: object, where: str = "interval") -> StoredInterval:
        """Raises ValueError naming the field that is missing or not a number."""
        d = record(d, where)
        n = count(d, "n", where) if "n" in d else None
        return cls(*(optional_number(d, k, where) for k in ("estimate", "low", "high")), n)

    def to_json(self) -> dict[str, Number | None]:
        """The JSON this part is stored as."""
        out = {"estimate": self.estimate, "low": self.low, "high": self.high}
        return out if self.n is None else out | {"n": self.n}

    def interval(self, n: int) -> Interval:
        """As an :class:`~sfdqn.intervals.Interval` over ``n`` values (NaN for None)."""
        nan = float("nan")

        def f(x: Number | None) -> float:
            return nan if x is None else float(x)

        return Interval(f(self.estimate), f(self.low), f(self.high), n, CONFIDENCE)


def format_stored(d: StoredInterval | Mapping[str, object]) -> str:
    """A stored interval (``estimate``, ``low``, ``high``) in whole percents: "50 % [40 %, 60 %]".

    The estimate alone where the interval is missing (None, or NaN: one seed).
    """
    iv = d if isinstance(d, StoredInterval) else StoredInterval.from_json(d)
    lo, hi = iv.low, iv.high
    est = format_value(iv.estimate, digits=0)
    if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)):
        return est
    return f"{est} [{format_value(lo, digits=0)}, {format_value(hi, digits=0)}]"
