"""The conditions map in closed loop and on real frames: each cell's final policies.

Chapter 10's map (``sweeps/conditions-map.toml``) judges each cell offline, by the paper's
precision on D_test. Chapter 7 found the book's networks no better in closed loop than their
behaviour policy while a proportional controller keeps almost every step in the band. This
study asks the same of every cell: each cell's final policies (one per training seed) follow
every surface of ``cfg.closed_loop.surfaces`` from the preset's world seeds, in the cell's own
world (its step, its arm), beside the proportional controller and the one-step oracle of
:func:`sfdqn.experiments.closed_loop.controllers`, run in the same worlds (paired). Per cell:
the share of steps in the band of SFDQN (the mean over its seeds), of the proportional
controller and of the oracle, each the mean over the (surface, world) pairs with a 95 % bootstrap
interval over the pairs, and the paired difference SFDQN − proportional.

:func:`map_real_frames` scores the same policies on chapter 12's real-frame benchmark
(:func:`sfdqn.experiments.real_frames.real_frame_benchmark`: the 48 real presses, the semi-real
set and the D_test states of the cell's own data nearest in ContactRate), so that a cell's
transfer to a real sensor can be read beside its simulated score.

Run both with ``sfdqn map-closed-loop [SPEC] [--workers N]`` after the map
(``sfdqn sweep sweeps/conditions-map.toml``); the results are cached beside the map's table.
"""

from __future__ import annotations

import hashlib
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sfdqn.experiments.map_results import MapClosedLoopResult, MapRealResult

if TYPE_CHECKING:
    from sfdqn.experiments.store import Store
    from sfdqn.presets import ReproduceConfig
    from sfdqn.real_data import RealGelSight

__all__ = [
    "DEFAULT_SPEC",
    "MAP_CLOSED_LOOP_VERSION",
    "MAP_REAL_FRAMES_VERSION",
    "REAL_SETS",
    "MapCell",
    "MapClosedLoopConfig",
    "map_closed_loop",
    "map_closed_loop_file",
    "map_real_frames",
    "map_real_frames_file",
    "stored_map_closed_loop",
    "stored_map_real_frames",
    "summarise_cells",
]

MAP_CLOSED_LOOP_VERSION: int = 1
"""Part of the result's key; bump it when the study's arithmetic or output changes."""

MAP_REAL_FRAMES_VERSION: int = 2
"""Version of :func:`map_real_frames`' result (2: each policy's sensitivity to its joints)."""

_REFERENCES: tuple[str, ...] = ("proportional", "oracle")
_NAMES = {"proportional": "proportional", "one-step oracle": "oracle"}


def map_closed_loop_file(spec: Any) -> str:
    """The result's file in the sweep's store: ``<spec name>-closed-loop.json``."""
    return f"{spec.name}-closed-loop.json"


def map_real_frames_file(spec: Any) -> str:
    """:func:`map_real_frames`' file in the sweep's store: ``<spec name>-real-frames.json``."""
    return f"{spec.name}-real-frames.json"


REAL_SETS: tuple[str, ...] = ("real", "semi-real", "simulated-real")
"""The benchmark's sets :func:`map_real_frames` keeps."""


@dataclass(frozen=True)
class MapCell:
    """One point of the map that ran, with its final policies.

    Attributes:
        point: The point's index in the sweep's table.
        cfg: The spec's config of the point.
        fields: The varying fields' values at the point (a table row's).
        policies: ``(training seed, policy file)`` of each stored final policy.
    """

    point: int
    cfg: ReproduceConfig
    fields: dict[str, object]
    policies: tuple[tuple[int, str], ...]


def _cells(spec: Any, table: Any, store: Store) -> list[MapCell]:
    """Per point that ran: its index, config, varying fields and final policy files."""
    cells = []
    fields = [f for f in spec.varying if f in table.columns]
    for point, group in table.groupby("point", sort=True):
        ok = group[group["error"].fillna("").astype(str) == ""]
        files = [store.path(f"{run}.policy.pt") for run in ok["run"]]
        files = [f for f in files if f.is_file()]
        if not files:
            continue
        row = group.iloc[0]
        cfg = _config_of(spec, {f: row[f] for f in fields})
        if cfg is None:  # a table of an older spec: its point is not in this one
            continue
        cells.append(
            MapCell(
                point=int(point),
                cfg=cfg,
                fields={f: row[f].item() if hasattr(row[f], "item") else row[f] for f in fields},
                policies=tuple((int(s), str(f)) for s, f in zip(ok["seed"], files, strict=False)),
            )
        )
    return cells


def _config_of(spec: Any, values: dict[str, object]) -> ReproduceConfig | None:
    """The spec's config whose varying fields hold ``values`` (a table row's), or None."""
    from functools import reduce

    def get(cfg: Any, field: str) -> Any:
        return reduce(getattr, field.split("."), cfg)

    def same(a: Any, b: Any) -> bool:
        if isinstance(a, int | float) and isinstance(b, int | float | np.number):
            return bool(np.isclose(float(a), float(b), rtol=1e-12, atol=0.0))
        return str(a) == str(b)

    for cfg in spec.configs:
        if all(same(get(cfg, f), v) for f, v in values.items()):
            return cfg
    return None


def _key(spec: Any, cells: list[MapCell], version: int = -1) -> str:
    from dataclasses import asdict

    from sfdqn.experiments.store import fingerprint

    digests = []
    for cell in cells:
        for seed, path in cell.policies:
            digests.append((cell.point, seed, hashlib.sha256(Path(path).read_bytes()).hexdigest()))
    base = spec.configs[0]
    return fingerprint(
        {
            "version": MAP_CLOSED_LOOP_VERSION if version < 0 else version,
            "spec": spec.name,
            "envs": [asdict(cell.cfg.env) for cell in cells],
            "loop": asdict(base.closed_loop),
            "worlds": list(base.closed_loop_seeds),
            "policies": digests,
        }
    )


def _interval(values: Any, rng_seed: int, name: str) -> dict[str, float]:
    """The mean of ``values`` with its 95 % bootstrap interval, from the generator ``name``."""
    from sfdqn.metrics import bootstrap_interval
    from sfdqn.seeding import rng as child_rng

    iv = bootstrap_interval(np.asarray(values, dtype=np.float64), child_rng(rng_seed, name))
    return {"estimate": iv.estimate, "low": iv.low, "high": iv.high}


def summarise_cells(rows: list[dict[str, Any]], rng_seed: int = 0) -> list[dict[str, Any]]:
    """Per cell, SFDQN's, the proportional controller's and the oracle's share in band.

    ``rows`` are the closed-loop rows (``cell``, ``controller``, ``surface``, ``seed`` (the
    world), ``policy_seed``, ``share_in_band``). A (surface, world) pair is one sample: SFDQN's
    value is the mean over its policy seeds there. Each share is the mean over the pairs with a
    95 % bootstrap interval over them (:func:`sfdqn.metrics.bootstrap_interval`); ``difference``
    is SFDQN − proportional, paired by pair.
    """
    import pandas as pd

    frame = pd.DataFrame(rows)
    out = []
    for cell, group in frame.groupby("cell", sort=True):
        sfdqn = group[group["policy_seed"].notna()]
        per_pair = sfdqn.groupby(["surface", "seed"])["share_in_band"].mean()
        shares = {"sfdqn": per_pair}
        for ref in _REFERENCES:
            ref_rows = group[group["controller"] == ref]
            shares[ref] = ref_rows.set_index(["surface", "seed"])["share_in_band"]
        pairs = per_pair.index.intersection(shares["proportional"].index)
        entry: dict[str, Any] = {"cell": int(cell), "pairs": len(pairs)}
        for name, values in shares.items():
            entry[name] = _interval(values.loc[pairs], rng_seed, f"map-closed-loop/{cell}/{name}")
        diff = per_pair.loc[pairs] - shares["proportional"].loc[pairs]
        entry["difference"] = _interval(diff, rng_seed, f"map-closed-loop/{cell}/diff")
        out.append(entry)
    return out


def map_closed_loop(
    spec: Any,
    *,
    data_dir: Path | None = None,
    workers: int = 1,
    progress: bool = False,
) -> MapClosedLoopResult:
    """Every cell of a map that ran, in closed loop (see the module docstring).

    Args:
        spec: The map's spec (:func:`sfdqn.experiments.sweep.load_spec`) or its path.
        data_dir: The data folder the map wrote to (``data/`` by default).
        workers: Processes for the closed-loop runs (the result does not depend on them).
        progress: Show a progress bar over the runs.

    Returns:
        The typed result (:class:`~sfdqn.experiments.map_results.MapClosedLoopResult`):
        ``cells`` (per cell: its point, varying fields, policy seeds and the summary of
        :func:`summarise_cells`), ``rows`` (one per closed-loop run, without traces), the
        surfaces and worlds, and ``seconds``. Its JSON (``to_json()``) is cached in the sweep's
        store while the policy files, the worlds and the closed-loop config hold.

    Raises:
        FileNotFoundError: The map has not run (:func:`sfdqn.experiments.sweep.read_sweep`).
        ValueError: No cell of the map has a stored policy.
    """
    spec, store, cells = _map_cells(spec, data_dir)
    if not cells:
        raise ValueError(f"no cell of {spec.name} has a stored policy: run the sweep first")
    found = store.cached_json(
        map_closed_loop_file(spec),
        _key(spec, cells),
        lambda: _closed_loop_json(spec, cells, workers, progress),
    )
    return MapClosedLoopResult.from_json(found)


def _closed_loop_json(
    spec: Any, cells: list[MapCell], workers: int, progress: bool
) -> dict[str, object]:
    """:func:`map_closed_loop`'s JSON: every cell's policies and references run, summarised."""
    from sfdqn.experiments.closed_loop import closed_loop_task
    from sfdqn.experiments.pool import parallel_map

    base = spec.configs[0]
    t0 = time.perf_counter()
    tasks, owners = [], []
    for cell in cells:
        cfg = cell.cfg
        loop = (cfg.env, cfg.closed_loop, cfg.runtime)
        for surface in cfg.closed_loop.surfaces:
            for world in cfg.closed_loop_seeds:
                tasks.append((*loop, surface, world, None))
                owners.append(cell.point)
                for seed, path in cell.policies:
                    tasks.append((*loop, surface, world, ("cell", seed, path)))
                    owners.append(cell.point)
    out = parallel_map(closed_loop_task, tasks, workers, desc="map closed loop", progress=progress)
    rows = []
    for point, task_rows in zip(owners, out, strict=True):
        for row in task_rows:
            name = _NAMES.get(row["controller"], row["controller"])
            if name in _REFERENCES or row["policy_seed"] is not None:
                keep = {k: v for k, v in row.items() if k != "trace"}
                rows.append(keep | {"cell": point, "controller": name})
    summary = {s["cell"]: s for s in summarise_cells(rows)}
    return {
        "version": MAP_CLOSED_LOOP_VERSION,
        "spec": spec.name,
        "surfaces": list(base.closed_loop.surfaces),
        "worlds": list(base.closed_loop_seeds),
        "cells": [
            {
                "point": c.point,
                "fields": c.fields,
                "policy_seeds": [s for s, _ in c.policies],
                **summary[c.point],
            }
            for c in cells
        ],
        "rows": rows,
        "seconds": time.perf_counter() - t0,
    }


def map_real_frames(spec: Any, *, data_dir: Path | None = None) -> MapRealResult:
    """Every cell's final policies on the real-frame benchmark (see the module docstring).

    Returns:
        The typed result (:class:`~sfdqn.experiments.map_results.MapRealResult`): ``cells``
        (per cell: its point, varying fields, per training seed the precision and
        class-balanced precision on each of :data:`REAL_SETS` and the policy's sensitivity to
        its joints on the real presses (:func:`sfdqn.experiments.real_frames.joint_sensitivity`),
        and per set and per joint offset the mean over seeds of each with its 95 % bootstrap
        interval). Its JSON is cached in the sweep's store while the policy files and the
        cells' worlds hold.

    Raises:
        FileNotFoundError: The map has not run.
        ValueError: No cell of the map has a stored policy.
    """
    spec, store, cells = _map_cells(spec, data_dir)
    if not cells:
        raise ValueError(f"no cell of {spec.name} has a stored policy: run the sweep first")
    key = _key(spec, cells, MAP_REAL_FRAMES_VERSION)
    found = store.cached_json(
        map_real_frames_file(spec), key, lambda: _real_json(spec, store, cells)
    )
    return MapRealResult.from_json(found)


def _real_json(spec: Any, store: Store, cells: list[MapCell]) -> dict[str, object]:
    """:func:`map_real_frames`' JSON: every cell on the real-frame benchmark."""
    from sfdqn.real_data import real_gelsight

    real = real_gelsight()
    out = [_real_cell(cell, store, real) for cell in cells]
    return {"version": MAP_REAL_FRAMES_VERSION, "spec": spec.name, "cells": out}


def _real_cell(cell: MapCell, store: Store, real: RealGelSight) -> dict[str, Any]:
    """One cell's policies on the benchmark, per seed, with the mean over seeds of each score."""
    from sfdqn.dataset import OfflineDataset
    from sfdqn.experiments.input_study import real_inputs
    from sfdqn.experiments.real_frames import (
        RealBenchmarkConfig,
        joint_sensitivity,
        mean_joints,
        real_frame_benchmark,
        subsets_of,
    )
    from sfdqn.experiments.stages import get_split
    from sfdqn.experiments.sweep import _dataset_name
    from sfdqn.policy import SFDQNPolicy

    cfg = cell.cfg
    ds = OfflineDataset.load(store.path(f"{_dataset_name(cfg)[0]}.npz"))
    train_ds, test_ds = get_split(cfg, ds)
    bench_cfg = RealBenchmarkConfig(contact=cfg.env.contact)
    presses = real_inputs(cfg, real)
    joints_of, subsets = mean_joints(train_ds), subsets_of(train_ds)
    seeds = []
    for seed, path in cell.policies:
        policy = SFDQNPolicy.load(path, contact_cfg=cfg.env.contact)
        bench = real_frame_benchmark(
            {"policy": policy},
            train_ds,
            test_ds,
            real=real,
            cfg=bench_cfg,
            reward_cfg=cfg.env.reward,
        )
        rows = bench.table[bench.table["policy"] == "policy"].set_index("set")
        joints = joint_sensitivity(
            policy,
            presses.images,
            presses.rates,
            joints_of,
            subsets,
            cfg.env.reward,
            presses.background,
        )
        seeds.append(
            {"seed": seed}
            | {
                name: {m: float(rows.loc[name, m]) for m in ("precision", "balanced_precision")}
                for name in REAL_SETS
            }
            | {"joints": joints}
        )
    return {
        "point": cell.point,
        "fields": cell.fields,
        "seeds": seeds,
        **_real_summary(cell, seeds),
    }


def _real_summary(cell: MapCell, seeds: list[dict[str, Any]]) -> dict[str, Any]:
    """Per set and per joint offset, the mean over the seeds with its 95 % bootstrap interval."""
    summary: dict[str, Any] = {}
    for name in REAL_SETS:
        summary[name] = {}
        for m in ("precision", "balanced_precision"):
            summary[name][m] = _interval(
                [s[name][m] for s in seeds], 0, f"map-real/{cell.point}/{name}/{m}"
            )
    summary["joints"] = [
        {
            "offset": row["offset"],
            **{
                m: _interval(
                    [s["joints"][k][m] for s in seeds],
                    0,
                    f"map-real/{cell.point}/joints/{row['offset']}/{m}",
                )
                for m in ("agreement", "balanced_precision")
            },
        }
        for k, row in enumerate(seeds[0]["joints"])
    ]
    return summary


def stored_map_real_frames(spec: Any, *, data_dir: Path | None = None) -> MapRealResult | None:
    """:func:`map_real_frames`' stored result for the map as it stands (typed), or None.

    Never runs; None as for :func:`stored_map_closed_loop`.
    """
    found = _stored(spec, data_dir, map_real_frames_file, MAP_REAL_FRAMES_VERSION)
    return None if found is None else MapRealResult.from_json(found)


def stored_map_closed_loop(
    spec: Any, *, data_dir: Path | None = None
) -> MapClosedLoopResult | None:
    """:func:`map_closed_loop`'s stored result for the map as it stands (typed), or None.

    Never runs. None when the map has not run, no cell has a policy, or the result was made
    from other policies or settings.
    """
    found = _stored(spec, data_dir, map_closed_loop_file)
    return None if found is None else MapClosedLoopResult.from_json(found)


def _map_cells(spec: Any, data_dir: Path | None) -> tuple[Any, Store, list[MapCell]]:
    """The spec (loaded when a path), the sweep's store and the cells of its table.

    Raises:
        FileNotFoundError: The map has not run.
    """
    from sfdqn.experiments.sweep import _store, load_spec, read_sweep

    spec = spec if not isinstance(spec, str | Path) else load_spec(spec)
    table = read_sweep(spec, data_dir)
    store = _store(spec, data_dir)
    return spec, store, _cells(spec, table, store)


def _stored(
    spec: Any, data_dir: Path | None, file_of: Any, version: int = -1
) -> dict[str, object] | None:
    from sfdqn.experiments.sweep import SweepTableError

    try:
        spec, store, cells = _map_cells(spec, data_dir)
    except FileNotFoundError:
        return None
    except SweepTableError as exc:  # the map's table fails its check: nothing stored stands
        print(f"sfdqn: {' '.join(str(exc).split())}", file=sys.stderr, flush=True)
        return None
    if not cells or not store.path(file_of(spec)).is_file():
        return None
    return store.stored_json(file_of(spec), _key(spec, cells, version))


DEFAULT_SPEC: Path = Path("sweeps/conditions-map.toml")
"""The map's spec, relative to the checkout (chapter 10's conditions map)."""


@dataclass(frozen=True)
class MapClosedLoopConfig:
    """What ``sfdqn map-closed-loop`` runs: :func:`map_closed_loop`, then :func:`map_real_frames`.

    Attributes:
        spec: The map's sweep spec (a TOML file), after the map has run (sfdqn sweep SPEC).
        workers: Processes for the closed-loop runs (the result does not depend on them).
    """

    spec: Path = DEFAULT_SPEC
    workers: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.spec, str | Path):
            raise TypeError(f"spec must be a path, got {self.spec!r}")
        if isinstance(self.workers, bool) or not isinstance(self.workers, int):
            raise TypeError(f"workers must be an int, got {self.workers!r}")
        if self.workers < 1:
            raise ValueError(f"workers must be a positive integer, got {self.workers}")
        object.__setattr__(self, "spec", Path(self.spec))
