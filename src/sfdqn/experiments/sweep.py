"""Grids of training runs from one TOML file: ``sfdqn sweep SPEC``. Chapters 8 and 9.

A spec names a base preset, the seeds, and the points: a grid (config field -> list of values,
crossed) or an explicit list of points. For example::

    preset = "smoke"           # the base: sfdqn.presets.ReproduceConfig.named(preset)
    seeds = [0, 1]             # training seeds of every point
    # name = "gamma-delta"     # the table's name (default: the file's stem)

    [grid]                     # crossed: 2 x 2 = 4 points
    "dqn.gamma" = [0.0, 0.9]
    "env.arm.delta" = [0.0003, 0.002]

or, instead of ``[grid]``, any number of ``[[points]]`` tables (``"dqn.gamma" = 0.5``). Fields
are dotted paths into :class:`~sfdqn.presets.ReproduceConfig` under ``dataset``, ``env``,
``dqn`` and ``runtime``, and ``data_seed``: what a training run and its dataset depend on. The
command line's spelling works too (``network.model`` for ``dqn.network.model``, dashes for
underscores).

The whole spec is checked before anything runs: an unknown key or field, a value of the wrong
type, a value the config refuses (its own message), an empty grid or duplicate points give one
:class:`SweepSpecError` naming the problem. Each point's dataset (Algorithm 1) and each run of
Algorithm 2 is stored in the results folder (``data/<preset>/sweep/``) under the fingerprint of
its full config and reused while it holds; an interrupted sweep resumes (finished runs are kept,
unfinished ones continue from their checkpoints). A run that raises is retried once, then
reported with its config and traceback, and never stops the others. The result is one tidy
table, one row per point and seed: the fields that vary, the seed, the metrics
(:data:`METRICS`), the run's name and the SHA-256 of its training record (which names its
policy files by SHA-256 in turn), written to ``sweep/<name>.csv`` beside
``<name>.csv.sha256`` (the table's own SHA-256, in ``sha256sum`` format) and read back by
:func:`read_sweep`, which refuses a table that fails either check (:class:`SweepTableError`).
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sfdqn.experiments.stages import TrainingRun, get_dataset, get_split, train_run
from sfdqn.experiments.store import (
    Store,
    data_root,
    dataset_key,
    file_sha256,
    load_record,
)
from sfdqn.experiments.sweep_spec import (
    MAX_POINTS,
    SWEEP_ROOTS,
    SweepSpec,
    SweepSpecError,
    config_path,
    field_paths,
    load_spec,
    point_key,
    set_field,
)

if TYPE_CHECKING:
    import pandas as pd

    from sfdqn.dataset import OfflineDataset
    from sfdqn.executors import Executor, TaskFailure
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "METRICS",
    "SUMMARY_METRICS",
    "SWEEP_ROOTS",
    "SweepResult",
    "SweepSpec",
    "SweepSpecError",
    "SweepTableError",
    "field_paths",
    "load_spec",
    "read_sweep",
    "run_sweep",
    "set_field",
    "summarise_sweep",
    "sweep_table_path",
]

METRICS: tuple[str, ...] = (
    "best_step",
    "best_precision",
    "best_val_precision",
    "final_precision",
    "final_true_precision",
    "final_precision_below",
    "final_precision_in",
    "final_precision_above",
    "peak_precision",
    "test_share_in_band",
    "data_share_in_band",
    "data_unsafe",
)
"""The table's metrics per run. ``best_*``: the evaluation chosen on D_val (``best_precision``
is D_test's paper precision there); ``final_*``: the mean of the last evaluations on D_test
(:func:`sfdqn.metrics.curve_final`, as the book's final precision: paper precision, true
precision, and the precision of the states below, in and above the band); ``peak_precision``:
the highest D_test precision of the curve (descriptive: chosen on the test set, never a
result); ``test_share_in_band``: the in-band share of D_test's states (the weight of
``final_precision_in``); ``data_share_in_band``, ``data_unsafe``: the dataset's in-band share of
units and its unsafe contacts."""


class SweepTableError(ValueError):
    """A sweep's table that cannot be trusted.

    Edited, damaged, of an older format, or made from records that have changed since. The
    message names the file and the command that writes it again (every stored run is reused).
    """


TABLE_COLUMNS_AFTER_METRICS: tuple[str, ...] = ("run", "record_sha256", "error")
"""The table's last columns: the run's name in the sweep's store, the SHA-256 of its training
record (empty where it failed) and its error (empty where it ran)."""


def sweep_table_path(spec: SweepSpec, data_dir: Path | None = None) -> Path:
    """Where the table of ``spec`` lands: ``<data>/<preset>/sweep/<name>.csv``."""
    return _store(spec, data_dir).path(f"{spec.name}.csv")


def _store(spec: SweepSpec, data_dir: Path | None) -> Store:
    return Store((data_root() if data_dir is None else Path(data_dir)) / spec.preset / "sweep")


# ----------------------------------------------------------------------------- tasks
@dataclass(frozen=True)
class _DatasetTask:
    cfg: ReproduceConfig
    store_root: str
    name: str


@dataclass(frozen=True)
class _RunTask:
    cfg: ReproduceConfig
    store_root: str
    dataset: str
    dataset_key: str
    seed: int
    name: str


def _dataset_name(cfg: ReproduceConfig) -> tuple[str, str]:
    from sfdqn.behaviour import CollectConfig

    key = dataset_key(cfg.dataset.num_units, cfg.data_seed, cfg.env, CollectConfig())
    return f"datasets/dataset-{key}", key


def _collect(task: _DatasetTask) -> str:
    """Collect (or reuse) a point's dataset, in this process; returns its name.

    A point whose world is its preset's reuses the preset's own dataset
    (``data/<preset>/dataset.npz``, :func:`_reuse_preset_dataset`) instead of collecting it again.
    """
    store = Store(Path(task.store_root))
    _reuse_preset_dataset(task, store)
    get_dataset(task.cfg, store, name=task.name, progress=False, workers=1)
    return task.name


def _reuse_preset_dataset(task: _DatasetTask, store: Store) -> bool:
    """Copy the preset's dataset to the point's name when it is the same collection.

    The preset's store is the sweep store's parent (``data/<preset>/``). Its ``dataset.npz`` is
    copied (atomically) when the point has no dataset yet and the preset's file loads (its
    checksum holds) with the point's dataset key: the same key is the same collection, byte for
    byte. Returns whether it copied.
    """
    import shutil

    from sfdqn.dataset import OfflineDataset
    from sfdqn.fileio import atomic_write

    target = store.path(f"{task.name}.npz")
    source = Path(task.store_root).parent / "dataset.npz"
    if target.is_file() or not source.is_file():
        return False
    try:
        found = OfflineDataset.load(source).meta.get("fingerprint")
    except ValueError:
        return False
    if found != _dataset_name(task.cfg)[1]:
        return False
    target.parent.mkdir(parents=True, exist_ok=True)
    with source.open("rb") as src:
        atomic_write(target, lambda handle: shutil.copyfileobj(src, handle))
    return True


_DATA: dict[tuple[str, str], tuple[OfflineDataset, OfflineDataset, OfflineDataset]] = {}
"""This process's sweep datasets and splits, read once: (path, key) -> (data, D_train, D_test)."""


def _data_of(task: _RunTask) -> tuple[OfflineDataset, OfflineDataset, OfflineDataset]:
    from sfdqn.dataset import OfflineDataset

    path = str(Path(task.store_root) / f"{task.dataset}.npz")
    if (path, task.dataset_key) not in _DATA:
        ds = OfflineDataset.load(path)
        if ds.meta.get("fingerprint") != task.dataset_key:
            raise ValueError(f"{path}: not the dataset of this point (another fingerprint)")
        if len(_DATA) >= 4:
            _DATA.pop(next(iter(_DATA)))
        _DATA[(path, task.dataset_key)] = (ds, *get_split(task.cfg, ds))
    return _DATA[(path, task.dataset_key)]


def _train(task: _RunTask) -> dict[str, Any]:
    """Train (or reuse) one run of a point, in this process; returns its table row's metrics."""
    from sfdqn.metrics import FINAL_EVALUATIONS, curve_final
    from sfdqn.reward import in_band

    ds, train_ds, test_ds = _data_of(task)
    store = Store(Path(task.store_root))
    run = TrainingRun.of(
        task.cfg,
        train_ds,
        test_ds,
        task.cfg.dqn,
        seed=task.seed,
        name=task.name,
        dataset=task.dataset,
    )
    done = load_record(store, run.name, run.key)
    rec = done or train_run(run, store, progress=False)
    record_sha256 = file_sha256(store.path(f"{run.name}.npz"))  # the row stands for this file
    c = rec.curves
    best = int(rec.meta["best_step"])
    row = int(np.searchsorted(c["eval_steps"], best))
    frames = np.unique(test_ds.obs_index)
    test_cr = test_ds.contact_rates[frames].astype(np.float64)
    data_cr = ds.contact_rates[ds.obs_index].astype(np.float64)
    last = np.asarray(c["class_precision"], dtype=np.float64)[-FINAL_EVALUATIONS:]
    below, inside, above = (float(curve_final(last[:, k])) for k in range(3))
    return {
        "best_step": best,
        "best_precision": float(rec.meta["best_precision"]),
        "best_val_precision": float(c["val_precision"][row]) if best > 0 else float("nan"),
        "final_precision": float(curve_final(c["precision"])),
        "final_true_precision": float(curve_final(c["true_precision"])),
        "final_precision_below": below,
        "final_precision_in": inside,
        "final_precision_above": above,
        "peak_precision": float(np.max(c["precision"])),
        "test_share_in_band": float(np.mean(in_band(test_cr, task.cfg.env.reward))),
        "data_share_in_band": float(np.mean(in_band(data_cr, task.cfg.env.reward))),
        "data_unsafe": int(ds.terminated.sum()),
        "record_sha256": record_sha256,
        "trained": done is None,
    }


# ----------------------------------------------------------------------------- sweep
@dataclass(frozen=True)
class SweepResult:
    """What :func:`run_sweep` leaves.

    Attributes:
        spec: The checked spec.
        table: One row per point and seed: ``point``, the varying fields (the point's value, or
            the base preset's where it sets none), ``seed``, the :data:`METRICS`, ``run`` (its name
            in the store), ``record_sha256`` (its training record's SHA-256) and ``error``
            (empty when it ran).
        table_path: Where the table was written.
        failures: The runs (and datasets) that failed after their retry.
        trained: Runs trained by this call (the others were reused).
    """

    spec: SweepSpec
    table: pd.DataFrame
    table_path: Path
    failures: list[TaskFailure]
    trained: int


def run_sweep(
    spec: str | Path | SweepSpec,
    *,
    data_dir: Path | None = None,
    executor: Executor | None = None,
    progress: bool = True,
    max_points: int = MAX_POINTS,
) -> SweepResult:
    """Run (or reuse) every run of a sweep and write its table (see the module docstring).

    Args:
        spec: The TOML file, or a spec :func:`load_spec` checked.
        data_dir: The results folder's root (default: :func:`~sfdqn.experiments.store.data_root`).
        executor: Where the datasets and runs go (:mod:`sfdqn.executors`; default: local
            processes, one per core). The table does not depend on it.
        progress: Progress bars over the datasets and the runs (and a long spec's check).
        max_points: The most points a spec file may hold
            (:data:`sfdqn.experiments.sweep_spec.MAX_POINTS`).

    Raises:
        SweepSpecError: The spec does not check (before anything runs).
        KeyboardInterrupt: Ctrl-C: every worker stopped, no partial file left; a second call
            resumes.
    """
    from sfdqn.executors import make_executor

    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec, max_points=max_points, progress=progress)
    store = _store(spec, data_dir)
    store.root.mkdir(parents=True, exist_ok=True)
    own = executor is None
    executor = make_executor() if executor is None else executor  # local, one per core
    try:
        with store.lock(command="sweep"):
            try:
                return _run(spec, store, executor, progress)
            except KeyboardInterrupt:
                store.remove_partial_files()
                raise
    finally:
        if own:
            executor.close()


def _run(spec: SweepSpec, store: Store, executor: Executor, progress: bool) -> SweepResult:
    import pandas as pd

    from sfdqn.executors import TaskFailure

    datasets: dict[str, _DatasetTask] = {}
    runs: list[tuple[int, int, _RunTask]] = []
    for i, cfg in enumerate(spec.configs):
        name, key = _dataset_name(cfg)
        datasets.setdefault(name, _DatasetTask(cfg, str(store.root), name))
        point = point_key(cfg)
        for seed in spec.seeds:
            run = _RunTask(cfg, str(store.root), name, key, seed, f"runs/{point}-s{seed}")
            runs.append((i, seed, run))
    if progress:
        print(
            f"sweep {spec.name}: {len(spec.points)} points x {len(spec.seeds)} seeds = "
            f"{len(runs)} runs on {len(datasets)} datasets ({executor.name}, "
            f"{executor.workers} workers) -> {store.root}",
            file=sys.stderr,
            flush=True,
        )
    made = executor.map(
        _collect,
        list(datasets.values()),
        labels=list(datasets),
        retries=1,
        desc="sweep datasets",
        progress=progress,
    )
    failed_data = {f.label: f for f in made if isinstance(f, TaskFailure)}
    todo = [(i, s, r) for i, s, r in runs if r.dataset not in failed_data]
    done = executor.map(
        _train,
        [r for *_, r in todo],
        labels=[r.name for *_, r in todo],
        retries=1,
        desc="sweep runs",
        progress=progress,
    )
    out = dict(zip([r.name for *_, r in todo], done, strict=True))
    failures = list(failed_data.values()) + [f for f in done if isinstance(f, TaskFailure)]
    rows = []
    for i, seed, run in runs:
        result = out.get(run.name, failed_data.get(run.dataset))
        row: dict[str, Any] = {"point": i}
        row |= {k: _cell(_value(spec.configs[i], k)) for k in spec.varying}
        row["seed"] = seed
        if isinstance(result, TaskFailure):
            row |= {m: float("nan") for m in METRICS}
            row |= {"run": run.name, "record_sha256": "", "error": result.error}
        else:
            row |= {m: result[m] for m in METRICS}
            row |= {"run": run.name, "record_sha256": result["record_sha256"], "error": ""}
        rows.append(row)
    for failure in failures:
        _report(spec, failure, runs)
    from sfdqn.fileio import atomic_write

    text = pd.DataFrame(rows).to_csv(index=False)
    path = store.path(f"{spec.name}.csv")
    atomic_write(path, lambda h: h.write(text), text=True)
    sums = _checksum_line(path.name, text)  # written after the table: a table without its
    atomic_write(_checksum_path(path), lambda h: h.write(sums), text=True)  # sum is refused
    table = _parse_table(text)  # as read_sweep will read it
    trained = sum(1 for r in done if isinstance(r, dict) and r["trained"])
    return SweepResult(spec, table, path, failures, trained)


def _value(cfg: Any, field: str) -> Any:
    """The value of ``field`` (as the spec writes it) in the config ``cfg``."""
    for name in config_path(field).split("."):
        cfg = getattr(cfg, name)
    return cfg


def _cell(value: Any) -> Any:
    """A point's value as a table cell (lists as their JSON text)."""
    return json.dumps(value) if isinstance(value, list | tuple | dict) else value


def _report(spec: SweepSpec, failure: TaskFailure, runs: list[tuple[int, int, _RunTask]]) -> None:
    """One failed run or dataset on stderr: its name, its point's settings, the traceback."""
    points = sorted({i for i, _, r in runs if failure.label in (r.name, r.dataset)})
    settings = "; ".join(json.dumps(spec.points[i], sort_keys=True) for i in points)
    print(
        f"sfdqn sweep: {failure.label} failed after {failure.attempts} attempts: "
        f"{failure.error}\n  config: {settings}\n{failure.traceback}",
        file=sys.stderr,
        flush=True,
    )


def _checksum_path(table: Path) -> Path:
    return table.with_name(table.name + ".sha256")


def _checksum_line(name: str, text: str) -> str:
    import hashlib

    return f"{hashlib.sha256(text.encode('utf-8')).hexdigest()}  {name}\n"  # as sha256sum


def read_sweep(spec: str | Path | SweepSpec, data_dir: Path | None = None) -> pd.DataFrame:
    """The table a sweep wrote, for the notebooks (one row per point and seed), checked.

    The table must match its ``.sha256`` file (no cell edited), and each run that ran must
    still have the training record the table was made from (its SHA-256).

    Raises:
        FileNotFoundError: The sweep has not run yet; the message gives the command.
        SweepTableError: The table fails a check; the message names it and the command that
            writes it again from the stored runs.
    """
    spec = spec if isinstance(spec, SweepSpec) else load_spec(spec)
    path = sweep_table_path(spec, data_dir)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no table yet; run: sfdqn sweep {spec.path}")
    again = f"run: sfdqn sweep {spec.path} (it reuses every stored run)"
    text = path.read_text(encoding="utf-8")
    sums = _checksum_path(path)
    if not sums.is_file():
        raise SweepTableError(f"{path}: no {sums.name} beside it (an older table): {again}")
    if sums.read_text(encoding="utf-8") != _checksum_line(path.name, text):
        raise SweepTableError(
            f"{path}: the table does not match {sums.name} (edited or damaged): {again}"
        )
    try:
        table = _parse_table(text)
    except (ValueError, KeyError) as exc:
        raise SweepTableError(f"{path}: not a sweep table ({exc}): {again}") from exc
    store = _store(spec, data_dir)
    for run, named, error in zip(table["run"], table["record_sha256"], table["error"], strict=True):
        if error:
            continue
        record = store.path(f"{run}.npz")
        if not record.is_file() or file_sha256(record) != named:
            raise SweepTableError(
                f"{path}: the training record {record.name} of run {run} is missing or not the "
                f"one the table was made from (SHA-256 differs): {again}"
            )
    return table


def _parse_table(text: str) -> pd.DataFrame:
    """The table from its CSV text: an empty ``error`` (the run ran) is ``""``, not NaN."""
    import io

    import pandas as pd

    text_columns = dict.fromkeys(TABLE_COLUMNS_AFTER_METRICS, str)  # a hash never reads as a number
    table = pd.read_csv(io.StringIO(text), dtype=text_columns, keep_default_na=True)
    missing = [c for c in (*METRICS, *TABLE_COLUMNS_AFTER_METRICS) if c not in table.columns]
    if missing:
        raise KeyError(f"the table lacks the column(s) {', '.join(missing)}")
    for column in ("record_sha256", "error"):  # empty (a failed run, a run that ran) is ""
        table[column] = ["" if pd.isna(v) else str(v) for v in table[column]]
    return table


SUMMARY_METRICS: tuple[str, ...] = (
    "final_precision",
    "final_true_precision",
    "best_precision",
    "final_precision_in",
    "test_share_in_band",
)
"""The metrics :func:`summarise_sweep` gives an interval over seeds by default."""


def summarise_sweep(
    table: pd.DataFrame, metrics: tuple[str, ...] = SUMMARY_METRICS, seed: int = 0
) -> pd.DataFrame:
    """One row per point: its fields, its seeds, and each metric's mean with its interval.

    The mean over the seeds and its 95 % bootstrap interval (``<metric>``, ``<metric> low``,
    ``<metric> high``). Runs that failed (a non-empty ``error``) are left out and counted in
    ``failed``. The bootstrap of each point and metric draws from its own named stream of
    ``seed`` (:func:`sfdqn.seeding.rng`), so the summary is the same on every call.

    Raises:
        ValueError: ``table`` is not a sweep table, or names a metric it lacks.
    """
    import pandas as pd

    from sfdqn.metrics import bootstrap_interval
    from sfdqn.seeding import rng

    needed = {"point", "seed", "error", *metrics}
    missing = sorted(needed - set(table.columns))
    if missing:
        raise ValueError(f"not a sweep table with these metrics: it lacks {missing}")
    fields = [c for c in table.columns[: list(table.columns).index("seed")] if c != "point"]
    rows = []
    for point, group in table.groupby("point", sort=True):
        ok = group[group["error"] == ""]
        row: dict[str, Any] = {"point": int(point)}
        row |= {f: group[f].iloc[0] for f in fields}
        row |= {"seeds": len(ok), "failed": len(group) - len(ok)}
        for metric in metrics:
            values = ok[metric].to_numpy(dtype=np.float64)
            values = values[np.isfinite(values)]
            if len(values) == 0:
                row |= {metric: np.nan, f"{metric} low": np.nan, f"{metric} high": np.nan}
                continue
            iv = bootstrap_interval(values, rng(seed, f"sweep/{point}/{metric}"))
            row |= {metric: iv.estimate, f"{metric} low": iv.low, f"{metric} high": iv.high}
        rows.append(row)
    return pd.DataFrame(rows)
