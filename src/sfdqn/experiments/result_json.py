"""Reading a study's stored JSON into its typed result: each field checked, errors named.

A study's result is a frozen dataclass with ``to_json()`` (the layout ``results.json`` and the
study's cache file hold) and ``from_json()``, which reads that layout back through these
functions: a missing field or one of the wrong type raises :class:`ValueError` naming the study
and the field (``"learning curve 'shallow': 'precision' must be ..."``). A stored result may
carry ``"schema"``; :func:`check_schema` refuses one the reader does not know.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "array",
    "check_schema",
    "integer",
    "mapping",
    "number",
    "optional_integer",
    "optional_number",
    "record",
    "records",
    "text",
]


def record(d: object, where: str) -> Mapping[str, object]:
    """``d`` as a JSON object, or a ValueError naming ``where``."""
    if not isinstance(d, Mapping):
        raise ValueError(f"{where} must be a JSON object, got {type(d).__name__}")
    return d


def records(d: object, where: str) -> list[Mapping[str, object]]:
    """``d`` as a list of JSON objects, or a ValueError naming ``where``."""
    if isinstance(d, str | bytes) or not isinstance(d, Sequence):
        raise ValueError(f"{where} must be a list of JSON objects, got {type(d).__name__}")
    return [record(row, f"{where}[{i}]") for i, row in enumerate(d)]


def check_schema(d: Mapping[str, object], schema: int, where: str) -> None:
    """Refuse a stored ``"schema"`` other than ``schema`` (a record without one is read as it)."""
    found = d.get("schema", schema)
    if found != schema:
        raise ValueError(f"{where}: schema {found!r}, this reader knows schema {schema}")


def _get(d: Mapping[str, object], key: str, where: str) -> object:
    if key not in d:
        raise ValueError(f"{where}: missing {key!r}")
    return d[key]


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def number(d: Mapping[str, object], key: str, where: str) -> float:
    """The number ``d[key]`` as a float (NaN allowed: JSON's NaN is a missing value)."""
    v = _get(d, key, where)
    if not _is_number(v):
        raise ValueError(f"{where}: {key!r} must be a number, got {v!r}")
    return float(v)  # type: ignore[arg-type]


def optional_number(d: Mapping[str, object], key: str, where: str) -> float | None:
    """``d[key]`` as a float, None where the key is missing or null."""
    return None if d.get(key) is None else number(d, key, where)


def integer(d: Mapping[str, object], key: str, where: str) -> int:
    """The whole number ``d[key]``."""
    v = _get(d, key, where)
    if not _is_number(v) or not math.isfinite(v) or v != int(v):  # type: ignore[arg-type]
        raise ValueError(f"{where}: {key!r} must be a whole number, got {v!r}")
    return int(v)  # type: ignore[arg-type]


def optional_integer(d: Mapping[str, object], key: str, where: str) -> int | None:
    """``d[key]`` as an int, None where the key is missing or null."""
    return None if d.get(key) is None else integer(d, key, where)


def text(d: Mapping[str, object], key: str, where: str) -> str:
    """The string ``d[key]``."""
    v = _get(d, key, where)
    if not isinstance(v, str):
        raise ValueError(f"{where}: {key!r} must be a string, got {v!r}")
    return v


def mapping(d: Mapping[str, object], key: str, where: str) -> Mapping[str, object]:
    """The JSON object ``d[key]``."""
    return record(_get(d, key, where), f"{where}: {key!r}")


def array(
    d: Mapping[str, object], key: str, where: str, ndim: int, *, integers: bool = False
) -> NDArray[np.float64] | NDArray[np.int64]:
    """``d[key]``, a (nested) list of numbers of ``ndim`` dimensions, as an array.

    Float64, or int64 with ``integers`` (every value whole). An empty list is accepted as an
    array of shape ``(0,)`` and ``ndim`` zeros after it.
    """
    v = _get(d, key, where)
    name = f"{where}: {key!r}"
    try:
        a = np.asarray(v)
    except ValueError as err:  # ragged lists
        raise ValueError(f"{name} must be a {ndim}-D list of numbers: {err}") from None
    if a.size == 0 and a.ndim <= ndim:
        a = a.reshape((0,) * ndim)
    if a.ndim != ndim or (a.size and a.dtype.kind not in "iuf"):
        raise ValueError(f"{name} must be a {ndim}-D list of numbers, got {_short(v)}")
    if integers:
        if a.dtype.kind == "f" and not np.all(np.isfinite(a) & (a == np.round(a))):
            raise ValueError(f"{name} must hold whole numbers, got {_short(v)}")
        return a.astype(np.int64)
    return a.astype(np.float64)


def _short(v: object) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."
