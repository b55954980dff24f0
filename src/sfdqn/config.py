"""Frozen configuration dataclasses, one per stage of the paper's pipeline, and their checks.

Every field that comes from the paper names its place (section, equation, algorithm). Every
field the paper does not give is marked ``assumption`` with the reason; the book's appendices A
and B list them all.

Every config of the package checks every field in ``__post_init__`` with the ``check_*``
functions below, so that a nonsensical value (a NaN learning rate, a step count of 1.5, a
negative Huber threshold, a string for a number) is refused where it is made, with a message
naming the field, instead of failing later or never:

* an integer field takes an ``int`` (or a NumPy integer, stored as ``int``), never a ``bool``
  or a float: ``TypeError``;
* a real field takes an ``int`` or a ``float`` (a NumPy number is stored as a Python one), never
  a ``bool`` or a string (``TypeError``), and must be finite (``ValueError``);
* a range is checked after the type (``ValueError``);
* a tuple field takes a tuple or a list (stored as a tuple) of such values.

The checks never change a valid value: a config keeps its fields, its ``asdict`` and the
fingerprints made from it.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

__all__ = [
    "KEY_NEUTRAL_DEFAULTS",
    "ContactConfig",
    "RewardConfig",
    "ThresholdSelection",
    "check_bools",
    "check_choice",
    "check_counts",
    "check_instance",
    "check_ints",
    "check_names",
    "check_range_pair",
    "check_reals",
    "check_tuple",
    "from_plain",
    "key_view",
    "stored_config",
]

T = TypeVar("T")

_MAX_RATE = 1000.0  # the largest ContactRate, per mille (sfdqn.reward.MAX_CONTACT_RATE)


@dataclass(frozen=True)
class ContactConfig:
    """The GelSight image pipeline and ContactRate (Sec. III-A, Eq. 1). Chapter 1.

    Attributes:
        frame_height: Rows of a raw GelSight frame, px. Sec. III-A: the sensor outputs 640x480.
        frame_width: Columns of a raw GelSight frame, px. Sec. III-A.
        image_height: Rows after resizing, px. Sec. III-A: "64x48" is width x height, so the
            NumPy shape of the image SFDQN sees is (48, 64).
        image_width: Columns after resizing, px. Sec. III-A.
        threshold: Threshold filter on the background-subtracted 64x48 grayscale image, in grey
            levels (0-255); a pixel counts as changed when ``|image - background| > threshold``.
            Assumption: the paper uses "a threshold filter to remove noisy pixels" without a
            value. 10 is chosen from the 48 real GelSight ball presses shipped by ``taxim``: it
            is the smallest threshold that leaves (almost) no changed pixel away from the
            contact, and it puts the median real press near the middle of the paper's band
            (chapter 1 shows the sweep; ``tests/test_contact.py`` checks it on the real frames).
        scale: ContactRate units per unit fraction of changed pixels. Eq. 1: "x 1000" (per
            mille).
    """

    frame_height: int = 480
    frame_width: int = 640
    image_height: int = 48
    image_width: int = 64
    threshold: int = 10
    scale: float = 1000.0

    @property
    def frame_shape(self) -> tuple[int, int, int]:
        """NumPy shape of a raw BGR frame, (rows, cols, channels)."""
        return (self.frame_height, self.frame_width, 3)

    @property
    def image_shape(self) -> tuple[int, int]:
        """NumPy shape of the preprocessed grayscale image, (rows, cols)."""
        return (self.image_height, self.image_width)

    def __post_init__(self) -> None:
        check_ints(self, "frame_height", "frame_width", "image_height", "image_width", low=1)
        check_ints(self, "threshold", low=0, high=254)
        check_reals(self, "scale", low=0.0, low_open=True)
        for image, frame in (("image_height", "frame_height"), ("image_width", "frame_width")):
            if getattr(self, image) > getattr(self, frame):
                raise ValueError(
                    f"ContactConfig.{image} must not exceed {frame} (the frame is resized "
                    f"down), got {getattr(self, image)} > {getattr(self, frame)}"
                )


@dataclass(frozen=True)
class RewardConfig:
    """The reward of Eq. 2 and its desired ContactRate band (Sec. III-B, IV-C). Chapter 2.

    Attributes:
        cr_min: Lower end of the desired ContactRate band, inclusive. Sec. IV-C: 20.
        cr_max: Upper end of the desired ContactRate band, inclusive. Sec. IV-C: 40.
        reward_in_band: Reward when ContactRate of s' is in [cr_min, cr_max]. Eq. 2: 10.
        reward_outside: Reward otherwise. Eq. 2: 0.
    """

    cr_min: float = 20.0
    cr_max: float = 40.0
    reward_in_band: float = 10.0
    reward_outside: float = 0.0

    @property
    def cr_ideal(self) -> float:
        """The band's median, ``(cr_min + cr_max) / 2`` (Algorithm 1, line 3)."""
        return (self.cr_min + self.cr_max) / 2.0

    def __post_init__(self) -> None:
        check_reals(self, "cr_min", "cr_max", low=0.0, high=_MAX_RATE)
        check_reals(self, "reward_in_band", "reward_outside")
        if not self.cr_min <= self.cr_max:
            raise ValueError(
                f"RewardConfig needs cr_min <= cr_max, got cr_min={self.cr_min}, "
                f"cr_max={self.cr_max}"
            )
        if not self.reward_in_band > self.reward_outside:
            raise ValueError(
                f"RewardConfig.reward_in_band must exceed reward_outside (the band is the "
                f"desired contact), got {self.reward_in_band} <= {self.reward_outside}"
            )


@dataclass(frozen=True)
class ThresholdSelection:
    """How chapter 1 chooses ``ContactConfig.threshold`` from real GelSight presses.

    The paper gives no threshold (Sec. III-A). The rule: the smallest threshold at which the
    pixels *away from* every real contact count for at most ``max_false_rate`` ContactRate.

    Attributes:
        max_false_rate: Largest ContactRate (per mille) that noise and illumination drift away
            from the contact may produce. Assumption: ``cr_min / 10`` = 2, so noise alone can
            never move a state a tenth of the way into the paper's band (Sec. IV-C).
        exclusion_factor: Pixels within ``exclusion_factor x touch_radius`` of a press centre
            count as contact, not noise. Assumption: 1.6, because the real presses light up a
            ring of shading around the labelled contact radius.
    """

    max_false_rate: float = 2.0
    exclusion_factor: float = 1.6

    def __post_init__(self) -> None:
        check_reals(self, "max_false_rate", low=0.0, high=_MAX_RATE)
        check_reals(self, "exclusion_factor", low=0.0, low_open=True)


# ------------------------------------------------------------------ stable keys
KEY_NEUTRAL_DEFAULTS: dict[tuple[str, str], Any] = {
    ("network", "image_input"): "raw",
    ("arm", "position_noise"): 0.0,
    ("gelsight", "background_shift_px"): 0,
    ("gelsight", "lighting_gradient"): 0.0,
    ("gelsight", "noise_scale_range"): (1.0, 1.0),
}
"""Fields added after results were stored, each with the value that reproduces those results
byte for byte: ``(parent config, field) -> value``.

A stored result is found again by a fingerprint of the configs it was made from
(:func:`sfdqn.experiments.store.fingerprint`). A new field would change every fingerprint and
retrain every stored run although, at this value, nothing it computes changes; so
:func:`key_view` leaves each of these fields out of the fingerprint while it holds this value,
and puts it in as soon as it differs. ``tests/test_image_input.py`` checks that each value is the
value the field had before it existed (the default of every field but
``NetworkConfig.image_input``, whose default since became ``disc``; the paper presets
keep ``raw``); the tests of each field check that this value reproduces the earlier data. A
stored config that lacks one of these fields was made before it existed, so
:func:`stored_config` reads it at this value, not at today's default."""


def stored_config(cls: type[T], values: Any, parent: str) -> T:
    """``cls(**values)`` for a config read back from a file, as it was when it was stored.

    A field of :data:`KEY_NEUTRAL_DEFAULTS` (under ``parent``) that ``values`` lacks was added
    after the file was written; it takes its neutral value, the one the file's results were made
    with, rather than today's default. Other missing fields take their defaults; unknown ones
    raise ``TypeError`` as ``cls(**values)`` would.
    """
    if not isinstance(values, dict):
        raise TypeError(f"a stored {cls.__name__} must be a dict, got {type(values).__name__}")
    filled = dict(values)
    for (where, name), neutral in KEY_NEUTRAL_DEFAULTS.items():
        if where == parent and name not in filled:
            filled[name] = neutral
    return cls(**filled)


def from_plain(cls: type[T], values: Any, label: str) -> T:
    """A frozen config ``cls`` from plain data: the inverse of ``dataclasses.asdict``.

    ``values`` is a dict of field values; a field whose type is a config dataclass takes a dict
    of its own, a tuple field takes a list (as JSON gives a tuple back). Missing fields take
    their defaults; an unknown field is a ``TypeError`` that names it (``label.field``); the
    values are then checked by ``cls`` itself.
    """
    if not isinstance(values, dict):
        raise TypeError(f"{label} must be a dict of {cls.__name__}'s fields, got {values!r:.80}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(values) - names)
    if unknown:
        raise TypeError(f"{label}: {cls.__name__} has no field(s) {unknown}")
    kwargs = {name: _plain_value(hints[name], v, f"{label}.{name}") for name, v in values.items()}
    return cls(**kwargs)


def _plain_value(hint: Any, value: Any, label: str) -> Any:
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return value if isinstance(value, hint) else from_plain(hint, value, label)
    if typing.get_origin(hint) is tuple and isinstance(value, list | tuple):
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_plain_value(args[0], v, label) for v in value)
        if len(args) == len(value):
            return tuple(_plain_value(a, v, label) for a, v in zip(args, value, strict=True))
        return tuple(value)
    return value


def key_view(obj: Any, parent: str = "") -> Any:
    """``obj`` (JSON-able, e.g. ``asdict`` of a config) without the key-neutral defaults.

    Every dict entry ``name: value`` found under a dict entry named ``parent`` (at any depth) is
    dropped where ``(parent, name)`` is in :data:`KEY_NEUTRAL_DEFAULTS` and ``value`` equals
    its neutral value (a list equals the tuple it came from). Nothing else changes.
    """
    if isinstance(obj, dict):
        out = {}
        for name, value in obj.items():
            neutral = KEY_NEUTRAL_DEFAULTS.get((parent, name), _MISSING)
            if neutral is not _MISSING and _same(value, neutral):
                continue
            out[name] = key_view(value, name if isinstance(name, str) else "")
        return out
    if isinstance(obj, list | tuple):
        return type(obj)(key_view(v, "") for v in obj)
    return obj


_MISSING = object()


def _same(value: Any, neutral: Any) -> bool:
    if isinstance(neutral, tuple):
        return (
            isinstance(value, list | tuple)
            and len(value) == len(neutral)
            and all(_same(v, n) for v, n in zip(value, neutral, strict=True))
        )
    if isinstance(value, bool) or isinstance(neutral, bool):
        return value is neutral
    if isinstance(neutral, int | float):
        return isinstance(value, int | float) and value == neutral
    return type(value) is type(neutral) and value == neutral


# ------------------------------------------------------------------ field checks
def _name(obj: Any, field: str) -> str:
    return f"{type(obj).__name__}.{field}"


def _set(obj: Any, field: str, value: Any) -> None:
    if getattr(obj, field) is not value:
        object.__setattr__(obj, field, value)


def _int(label: str, value: Any) -> int:
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise TypeError(f"{label} must be an integer, got {value!r}")
    return int(value)


def _real(label: str, value: Any) -> int | float:
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.number):
        raise TypeError(f"{label} must be a real number, got {value!r}")
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        value = float(value)
    if isinstance(value, complex | np.complexfloating):
        raise TypeError(f"{label} must be a real number, got {value!r}")
    try:
        finite = math.isfinite(value)
    except OverflowError:  # an int beyond float range (10**400)
        finite = False
    if not finite:
        text = repr(value) if len(repr(value)) <= 40 else f"a number of {len(str(value))} digits"
        raise ValueError(f"{label} must be finite (within float range), got {text}")
    return value


def _bounds(
    label: str,
    value: float,
    low: float | None,
    high: float | None,
    low_open: bool,
    high_open: bool,
) -> None:
    too_low = low is not None and (value <= low if low_open else value < low)
    too_high = high is not None and (value >= high if high_open else value > high)
    if too_low or too_high:
        if low is not None and high is not None:
            where = f"in {'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"
        elif low is not None:
            where = f"{'>' if low_open else '>='} {low}"
        else:
            where = f"{'<' if high_open else '<='} {high}"
        raise ValueError(f"{label} must be {where}, got {value!r}")


def check_ints(obj: Any, *fields: str, low: int | None = None, high: int | None = None) -> None:
    """Each of ``fields`` of ``obj`` is an integer in ``[low, high]``."""
    for field in fields:
        label = _name(obj, field)
        value = _int(label, getattr(obj, field))
        _bounds(label, value, low, high, False, False)
        _set(obj, field, value)


def check_reals(
    obj: Any,
    *fields: str,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> None:
    """Each of ``fields`` of ``obj`` is a finite real number within the bounds.

    Args:
        obj: The config.
        *fields: Names of its fields to check.
        low: Lower bound, or None.
        high: Upper bound, or None.
        low_open: ``low`` itself is excluded.
        high_open: ``high`` itself is excluded.
    """
    for field in fields:
        label = _name(obj, field)
        value = _real(label, getattr(obj, field))
        _bounds(label, value, low, high, low_open, high_open)
        _set(obj, field, value)


def check_bools(obj: Any, *fields: str) -> None:
    """Each of ``fields`` of ``obj`` is a ``bool`` (a NumPy bool is stored as one)."""
    for field in fields:
        value = getattr(obj, field)
        if not isinstance(value, bool | np.bool_):
            raise TypeError(f"{_name(obj, field)} must be a bool, got {value!r}")
        _set(obj, field, bool(value))


def check_choice(obj: Any, field: str, choices: Iterable[str]) -> None:
    """``field`` of ``obj`` is one of the strings ``choices``."""
    value, options = getattr(obj, field), tuple(choices)
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"{_name(obj, field)} must be one of {options}, got {value!r}")


def check_instance(obj: Any, field: str, cls: type) -> None:
    """``field`` of ``obj`` is an instance of ``cls`` (a nested config)."""
    value = getattr(obj, field)
    if not isinstance(value, cls):
        raise TypeError(f"{_name(obj, field)} must be a {cls.__name__}, got {type(value).__name__}")


def check_tuple(
    obj: Any,
    field: str,
    kind: str,
    *,
    length: int | None = None,
    min_length: int = 0,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    distinct: bool = False,
) -> None:
    """``field`` of ``obj`` is a tuple (or list, stored as a tuple) of numbers.

    Args:
        obj: The config.
        field: Name of its field.
        kind: ``"int"`` or ``"real"``: what each item must be (real items must be finite).
        length: Exact number of items, or None.
        min_length: Fewest items.
        low: Lower bound of every item, or None.
        high: Upper bound of every item, or None.
        low_open: ``low`` itself is excluded.
        distinct: No item may repeat.
    """
    label = _name(obj, field)
    value = getattr(obj, field)
    if not isinstance(value, tuple | list):
        raise TypeError(f"{label} must be a tuple of numbers, got {value!r}")
    convert = _int if kind == "int" else _real
    items = tuple(convert(f"{label}[{i}]", v) for i, v in enumerate(value))
    if length is not None and len(items) != length:
        raise ValueError(f"{label} must hold {length} values, got {len(items)}")
    if len(items) < min_length:
        raise ValueError(f"{label} must hold at least {min_length} value(s), got {len(items)}")
    for i, item in enumerate(items):
        _bounds(f"{label}[{i}]", item, low, high, low_open, False)
    if distinct and len(set(items)) != len(items):
        raise ValueError(f"{label} must not repeat a value, got {value!r}")
    _set(obj, field, items)


def check_range_pair(
    obj: Any,
    field: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
) -> None:
    """``field`` of ``obj`` is a range ``(lo, hi)`` of finite reals, ``lo <= hi``, in bounds."""
    check_tuple(obj, field, "real", length=2, low=low, high=high, low_open=low_open)
    lo, hi = getattr(obj, field)
    if lo > hi:
        raise ValueError(f"{_name(obj, field)} must be a range (low, high), got {(lo, hi)!r}")


def check_names(obj: Any, field: str, choices: Iterable[str]) -> None:
    """``field`` of ``obj`` is a non-empty tuple (or list, stored as a tuple) of distinct names."""
    value, options = getattr(obj, field), tuple(choices)
    items = tuple(value) if isinstance(value, tuple | list) else None
    if (
        not items
        or any(not isinstance(v, str) or v not in options for v in items)
        or len(set(items)) != len(items)
    ):
        raise ValueError(
            f"{_name(obj, field)} must be a non-empty tuple of distinct names from {options}, "
            f"got {value!r}"
        )
    _set(obj, field, items)


def check_counts(obj: Any, field: str, choices: Iterable[str], *, high: int) -> None:
    """``field`` of ``obj`` is a tuple of ``(name, n)`` pairs, n an integer in ``[1, high]``."""
    value, options, label = getattr(obj, field), tuple(choices), _name(obj, field)
    if not isinstance(value, tuple | list) or any(
        not isinstance(p, tuple | list) or len(p) != 2 for p in value
    ):
        raise TypeError(f"{label} must be a tuple of (name, n) pairs, got {value!r}")
    pairs = tuple((name, _int(f"{label}[{name!r}]", n)) for name, n in value)
    for name, n in pairs:
        if name not in options:
            raise ValueError(f"{label}: unknown name {name!r}, choose from {options}")
        _bounds(f"{label}[{name!r}]", n, 1, high, False, False)
    _set(obj, field, pairs)
