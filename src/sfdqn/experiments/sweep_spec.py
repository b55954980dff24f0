"""A sweep's spec: the TOML file of ``sfdqn sweep SPEC``, read and checked. Chapters 8 and 9.

:func:`load_spec` reads the file that :mod:`sfdqn.experiments.sweep` runs (its docstring shows
the format): a base preset, the seeds, and a grid or a list of points of dotted config fields.
Everything is checked before anything runs: an unknown key or field, a value of the wrong type,
a value the config refuses, an empty grid or duplicate points give one :class:`SweepSpecError`
naming the file and the problem. :func:`field_paths` and :func:`set_field` read and write a
config by those dotted paths.
"""

from __future__ import annotations

import itertools
import json
import math
import tomllib
import typing
from dataclasses import dataclass, fields, is_dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tqdm.auto import tqdm

from sfdqn.experiments.store import STORE_FORMAT_VERSION, fingerprint

if TYPE_CHECKING:
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "SWEEP_ROOTS",
    "SweepSpec",
    "SweepSpecError",
    "config_path",
    "field_paths",
    "load_spec",
    "point_key",
    "set_field",
]

SWEEP_ROOTS: tuple[str, ...] = ("dataset", "env", "dqn", "runtime", "data_seed")
"""The parts of :class:`~sfdqn.presets.ReproduceConfig` a sweep may vary: what a training run
and its dataset are made from (the closed-loop and book settings are not a run's)."""

_SPEC_KEYS = ("preset", "seeds", "name", "grid", "points")

MAX_NAME_LENGTH: int = 100
"""The longest sweep name (its table is ``sweep/<name>.csv``): checked before any run."""

MAX_POINTS: int = 10_000
"""The most points a spec may hold unless the caller raises it (``sfdqn sweep --max-points``):
a grid's size is the product of its lists' lengths, and checking a point costs milliseconds,
so a grid of five fields of ten values (100,000 points) would be checked for minutes before
it failed or ran."""

_PROGRESS_POINTS = 1_000  # from this many points on, checking them shows a progress bar


def _shown(value: Any, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters (a 400-digit number stays readable)."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


class SweepSpecError(ValueError):
    """A sweep spec that cannot run; the message names the file and the problem."""


# --------------------------------------------------------------------------- fields
def field_paths(cfg: Any, prefix: str = "") -> dict[str, Any]:
    """Every leaf field of a config dataclass as ``{"a.b.c": value}``, depth first."""
    out: dict[str, Any] = {}
    for f in fields(cfg):
        value = getattr(cfg, f.name)
        path = f"{prefix}{f.name}"
        if is_dataclass(value) and not isinstance(value, type):
            out.update(field_paths(value, f"{path}."))
        else:
            out[path] = value
    return out


def _hint(obj: Any, name: str) -> Any:
    try:
        return typing.get_type_hints(type(obj))[name]
    except Exception:  # an annotation that does not resolve: check by the current value
        return type(getattr(obj, name))


def _coerce(value: Any, hint: Any, path: str) -> Any:
    """``value`` (parsed from TOML) as the type ``hint`` asks, or TypeError naming ``path``."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Literal:
        if value not in args:
            raise TypeError(f"{path} must be one of {list(args)}, got {value!r}")
        return value
    if origin in (typing.Union, __import__("types").UnionType):
        errors = []
        for option in args:
            if option is type(None):
                if value is None:
                    return None
                continue
            try:
                return _coerce(value, option, path)
            except TypeError as exc:
                errors.append(str(exc))
        raise TypeError(errors[0] if errors else f"{path}: no type fits {value!r}")
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise TypeError(f"{path} must be a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{path}[{i}]") for i, v in enumerate(value))
        if args and len(args) != len(value):
            raise TypeError(f"{path} must be a list of {len(args)} values, got {value!r}")
        return (
            tuple(
                _coerce(v, a, f"{path}[{i}]")
                for i, (v, a) in enumerate(zip(value, args, strict=True))
            )
            if args
            else tuple(value)
        )
    if hint is bool:
        if not isinstance(value, bool):
            raise TypeError(f"{path} must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise TypeError(f"{path} must be an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise TypeError(f"{path} must be a number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise TypeError(f"{path} must be a string, got {value!r}")
        return value
    if isinstance(hint, type) and is_dataclass(hint):
        raise TypeError(f"{path} is a config of its own: set its fields ({path}.<field>)")
    if isinstance(hint, type) and not isinstance(value, hint):
        raise TypeError(f"{path} must be a {hint.__name__}, got {value!r}")
    return value


def set_field(cfg: Any, path: str, value: Any, *, _done: str = "") -> Any:
    """A copy of the config ``cfg`` with the dotted field ``path`` set to ``value``.

    The value is type-checked against the field's annotation (a TOML list becomes a tuple, an
    integer a float where a float is asked); the config's own checks (``__post_init__``) then
    judge it, with their message.

    Raises:
        SweepSpecError: ``path`` names no field (the message lists the fields there).
        TypeError: The value has the wrong type.
        ValueError: The config refuses the value.
    """
    head, _, rest = path.partition(".")
    names = [f.name for f in fields(cfg)]
    if head not in names:
        raise SweepSpecError(
            f"{_done + path!r}: {type(cfg).__name__} has no field {head!r} "
            f"(its fields: {', '.join(names)})"
        )
    current = getattr(cfg, head)
    if rest:
        if not is_dataclass(current):
            raise SweepSpecError(f"{_done + path!r}: {type(cfg).__name__}.{head} has no fields")
        return replace(cfg, **{head: set_field(current, rest, value, _done=f"{_done}{head}.")})
    return replace(cfg, **{head: _coerce(value, _hint(cfg, head), _done + path)})


# ----------------------------------------------------------------------------- specs
@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep: its base, seeds and points.

    Attributes:
        path: The spec file.
        name: The table's name (``sweep/<name>.csv``).
        preset: The base preset.
        seeds: The training seeds of every point.
        points: Each point's settings, ``{field: value}`` (TOML values), in order.
        configs: Each point's full config (the base with the point's settings).
    """

    path: Path
    name: str
    preset: str
    seeds: tuple[int, ...]
    points: tuple[dict[str, Any], ...]
    configs: tuple[ReproduceConfig, ...]

    @property
    def varying(self) -> list[str]:
        """The fields that take more than one value across the points, in spec order."""
        keys = list(dict.fromkeys(k for p in self.points for k in p))
        return [k for k in keys if len({json.dumps(p.get(k)) for p in self.points}) > 1]

    @property
    def num_runs(self) -> int:
        """Points times seeds."""
        return len(self.points) * len(self.seeds)


def load_spec(
    path: str | Path, *, max_points: int = MAX_POINTS, progress: bool = True
) -> SweepSpec:
    """Read and check a sweep spec (see the module docstring).

    Every value of a grid is checked first, field by field against the base (time linear in
    the number of values, not of points), so a bad value fails at once; a value refused alone
    is judged again with the other fields of its first point (a pair of fields that checks only
    together, ``dqn.num_steps`` with ``dqn.eval_every``, passes). Then every point is checked
    whole, with a progress bar from :data:`_PROGRESS_POINTS` points on (``progress``).

    Args:
        path: The TOML file.
        max_points: The most points the spec may hold (:data:`MAX_POINTS`).
        progress: Show the progress bar of a long check.

    Raises:
        SweepSpecError: The file is missing or not TOML, nested too deeply, a key or field is
            unknown, a value has the wrong type, overflows or is refused by its config, the
            grid is empty or larger than ``max_points``, or two points are the same; the
            message names the file and the problem (and the field).
    """
    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 1:
        raise ValueError(f"max_points must be a positive integer, got {max_points!r}")
    from sfdqn.presets import PRESETS, ReproduceConfig

    path = Path(path)

    def fail(message: str) -> SweepSpecError:
        return SweepSpecError(f"{path}: {message}")

    try:
        spec = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise fail("no such sweep spec") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise fail(f"not a TOML file: {exc}") from None
    except RecursionError:
        raise fail("nested too deeply to read (tables or arrays inside one another)") from None
    unknown = sorted(set(spec) - set(_SPEC_KEYS))
    if unknown:
        raise fail(f"unknown key(s) {unknown}: a spec has {list(_SPEC_KEYS)}")
    preset = spec.get("preset")
    if preset not in PRESETS:
        raise fail(f"preset must be one of {list(PRESETS)}, got {preset!r}")
    seeds = spec.get("seeds")
    if (
        not isinstance(seeds, list)
        or not seeds
        or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in seeds)
        or len(set(seeds)) != len(seeds)
    ):
        raise fail(f"seeds must be a non-empty list of distinct integers >= 0, got {seeds!r}")
    name = spec.get("name", path.stem)
    if (
        not isinstance(name, str)
        or not name
        or len(name) > MAX_NAME_LENGTH
        or not all(c.isalnum() or c in "-_." for c in name)
        or name[0] == "."
    ):
        shown = name if not isinstance(name, str) or len(name) <= 60 else f"{name[:60]}..."
        raise fail(
            f"name must be a file name of at most {MAX_NAME_LENGTH} letters, digits, '-', '_' "
            f"or '.' (no folder, not hidden), got {shown!r}"
        )
    base = ReproduceConfig.named(preset)
    if ("grid" in spec) == ("points" in spec):
        raise fail("give either a [grid] (field -> list of values) or [[points]], not both")
    if "grid" in spec:
        grid = spec["grid"]
        if not isinstance(grid, dict) or not grid:
            raise fail("[grid] is empty: name at least one field and its values")
        for field, values in grid.items():
            if not isinstance(values, list) or not values:
                raise fail(
                    f"grid field {field!r} needs a non-empty list of values, got {_shown(values)}"
                )
        size = math.prod(len(v) for v in grid.values())
        if size > max_points:
            raise fail(
                f"the grid has {size:,} points ({' x '.join(str(len(v)) for v in grid.values())}"
                f"), more than {max_points:,}: split it, or raise the limit (--max-points)"
            )
        _check_values(grid, base, fail)
        points = [
            dict(zip(grid, combo, strict=True)) for combo in itertools.product(*grid.values())
        ]
    else:
        points = spec["points"]
        if (
            not isinstance(points, list)
            or not points
            or not all(isinstance(p, dict) for p in points)
        ):
            raise fail("[[points]] must be a non-empty list of tables (field = value)")
        if len(points) > max_points:
            raise fail(
                f"{len(points):,} points, more than {max_points:,}: split the spec, or raise "
                "the limit (--max-points)"
            )
    configs = []
    shown = tqdm(
        enumerate(points),
        total=len(points),
        desc=f"checking {path.name}",
        disable=not progress or len(points) < _PROGRESS_POINTS,
        leave=False,
    )
    for i, point in shown:
        cfg = base
        for written, value in point.items():
            field = config_path(written)
            root = field.split(".")[0]
            if root not in SWEEP_ROOTS:
                raise fail(
                    f"point {i}: {field!r} is not a field a sweep may vary: use one under "
                    f"{', '.join(SWEEP_ROOTS)}"
                )
            try:
                cfg = set_field(cfg, field, value)
            except SweepSpecError as exc:
                raise fail(f"point {i}: {exc}") from None
            except (TypeError, ValueError, OverflowError) as exc:
                raise fail(f"point {i}: {written} = {_shown(value)}: {exc}") from None
        configs.append(cfg)
    keys = [point_key(cfg) for cfg in configs]
    if len(set(keys)) != len(keys):
        first = next(i for i, k in enumerate(keys) if keys.index(k) != i)
        raise fail(
            f"point {first} repeats point {keys.index(keys[first])}: every point must differ"
        )
    return SweepSpec(path, name, preset, tuple(seeds), tuple(points), tuple(configs))


def _check_values(grid: dict[str, list[Any]], base: ReproduceConfig, fail: Any) -> None:
    """Each grid value alone against the base; one refused is judged in its first point."""
    first = {f: values[0] for f, values in grid.items()}
    for written, values in grid.items():
        field = config_path(written)
        if field.split(".")[0] not in SWEEP_ROOTS:
            return  # the point loop names it
        for value in values:
            try:
                set_field(base, field, value)
                continue
            except SweepSpecError as exc:
                raise fail(f"grid: {exc}") from None
            except (TypeError, ValueError, OverflowError):
                pass
            cfg, point = base, {**first, written: value}
            for other, v in point.items():  # the first point that holds the value, whole
                try:
                    cfg = set_field(cfg, config_path(other), v)
                except (TypeError, ValueError, OverflowError) as exc:
                    raise fail(f"grid: {other} = {_shown(v)}: {exc}") from None


def config_path(field: str) -> str:
    """A field as the command line writes it, as a config path: ``network.hidden-units``.

    Dashes become underscores and ``network`` is ``dqn.network``: ``dqn.network.hidden_units``.
    """
    field = field.replace("-", "_")
    return f"dqn.{field}" if field.startswith("network.") else field


def point_key(cfg: ReproduceConfig) -> str:
    """The fingerprint of everything a point's runs are made from."""
    parts = {root: _as_json(getattr(cfg, root)) for root in SWEEP_ROOTS}
    return fingerprint(parts | {"store_format": STORE_FORMAT_VERSION})


def _as_json(value: Any) -> Any:
    from dataclasses import asdict

    return asdict(value) if is_dataclass(value) else value
