"""Every number and figure of the book, from one entry point. Chapters 4-9 and ``sfdqn reproduce``.

:func:`reproduce` runs the studies of :mod:`sfdqn.experiments` in the order the book reads them
and writes their results to ``data/<preset>/results.json``. Every stage is stored with a
fingerprint of what made it (:mod:`sfdqn.experiments.store`), so a second run reuses what is
complete and current, and a killed run resumes where it stopped. The notebooks call the same
functions, so the book and the CLI agree.

What it runs, :class:`~sfdqn.presets.ReproduceConfig` and its :data:`~sfdqn.presets.PRESETS`,
lives in :mod:`sfdqn.presets` and is re-exported here; no module of the package imports this
one but the command line (:mod:`sfdqn.cli`).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from typing import Any

from sfdqn.executors import Executor, shared_local_workers
from sfdqn.experiments import ablations as ab
from sfdqn.experiments import background as bg
from sfdqn.experiments import learning_curves as lc
from sfdqn.experiments import stages
from sfdqn.experiments import store as st
from sfdqn.experiments.band_probe import band_probe_study
from sfdqn.experiments.ceiling import ceiling_study
from sfdqn.experiments.closed_loop import closed_loop_study
from sfdqn.experiments.pool import run_pool
from sfdqn.experiments.real_frames import real_frame_study
from sfdqn.experiments.results import Results
from sfdqn.experiments.speed_limit import speed_limit_study
from sfdqn.experiments.stages import TrainingRun
from sfdqn.experiments.tabular import tabular_study
from sfdqn.presets import PRESETS, ReproduceConfig

__all__ = ["PRESETS", "ReproduceConfig", "current_results", "reproduce"]


def reproduce(
    cfg: ReproduceConfig,
    store: st.Store | None = None,
    *,
    progress: bool = True,
    executor: Executor | None = None,
) -> Results:
    """Run (or reuse) every stage and write ``results.json``, the store locked meanwhile.

    Returns ``results.json`` as it is if nothing it was made from changed
    (:func:`current_results`), read without waiting for a run that holds the store; otherwise a
    second run on the same store waits for the first (a lock file), then reuses every current
    stage. Training runs go to ``executor`` (default: ``cfg.workers`` local processes); the
    results do not depend on it. On Ctrl-C the workers stop, partial files go, and a rerun
    resumes. Returns ``results.json`` read back typed (:class:`~sfdqn.experiments.results.Results`:
    each section its study's result).
    """
    store = st.Store.for_preset(cfg.preset) if store is None else store
    # current results are read without the lock: every file is written whole (atomically) and
    # results.json last, so readers side by side (the book's chapters) neither wait nor say so
    found = current_results(cfg, store, report=False)
    if found is not None:
        return found
    with store.lock(announce=progress):  # the book's chapters ask for no progress
        found = current_results(cfg, store)
        if found is not None:
            return found
        try:  # one set of warm local workers serves every stage
            with shared_local_workers(max(1, min(cfg.workers, os.cpu_count() or 1))):
                return _stages(cfg, store, progress, executor)
        except KeyboardInterrupt:
            store.remove_partial_files()
            raise


def current_results(
    cfg: ReproduceConfig, store: st.Store, *, report: bool = True
) -> Results | None:
    """``results.json``, typed, if made from ``cfg``, this source and these files, else None.

    ``results.json`` carries a SHA-256 of its content (``results_checksum``): one edited by hand,
    even with its key kept, is not current; and every section must read as its study's typed
    result (:meth:`sfdqn.experiments.results.Results.from_json`), so one whose checksum was
    made to match content no study writes is not current either. One that does not parse
    (truncated), was edited or fails a section's reader is said on one line of stderr
    (:func:`sfdqn.experiments.store.recompute_notice`, unless ``report`` is False) before it
    is made again.
    """
    path = store.path("results.json")
    found = store.read_json("results.json")
    if isinstance(found, dict) and found.get("results_key") == st.results_key(cfg, store):
        content = {k: v for k, v in found.items() if k != "results_checksum"}
        if found.get("results_checksum") != st.content_checksum(content):
            if report:
                st.recompute_notice(ValueError(f"{path}: its content does not match its checksum"))
            return None
        try:
            return Results.from_json(found)
        except ValueError as exc:
            if report:
                st.recompute_notice(ValueError(f"{path}: {exc}"))
            return None
    if report and found is None and path.is_file():
        st.recompute_notice(ValueError(f"{path}: unreadable JSON"))
    return None


def _stages(cfg: ReproduceConfig, store: st.Store, progress: bool, executor: Any) -> Results:
    started, p = time.perf_counter(), progress
    timings: dict[str, float] = {}

    def timed(name: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        timings[name] = time.perf_counter() - t0
        return out

    # chapter 4: the dataset of Algorithm 1 and its split; chapter 8's datasets
    ds = timed("dataset", stages.get_dataset, cfg, store, progress=progress)
    train_ds, test_ds = stages.get_split(cfg, ds)
    first, other = lc.other_update(cfg)  # the other update reading: first model, ablation seeds
    ablations = timed("ablation datasets", ab.ablation_runs, cfg, store, progress=progress)

    # every training run of every chapter in one pool, longest first: the cores stay busy
    specs = lc.curve_specs(cfg) + lc.curve_specs(first, other)
    specs += [spec for runs in ab.alternative_specs(cfg).values() for spec in runs]
    specs += [*ab.network_specs(cfg), *ab.scaling_specs(cfg)]
    specs = list({name: (d, s, name) for d, s, name in specs}.values())  # each run once
    runs = [TrainingRun.of(cfg, train_ds, test_ds, d, seed=s, name=n) for d, s, n in specs]
    runs += [
        TrainingRun.of(cfg, tr, te, d, seed=s, name=n, dataset=name)
        for _, name, _, tr, te, ab_runs in ablations.values()
        for d, s, n in ab_runs
    ]
    timed("training runs", run_pool, cfg, store, runs, progress=progress, executor=executor)

    # chapter 6: the learning curves in both update modes, the supervised probe
    data = (store, train_ds, test_ds)
    probe = timed("band probe", band_probe_study, cfg.band_probe, *data)
    curves = timed("learning curves", lc.learning_curves, cfg, *data, progress=progress)
    modes = timed("update modes", lc.learning_curves, first, *data, update=other, progress=progress)

    # chapter 7: every seed's policy in the closed loop; the speed limit with the first seed
    key = st.fingerprint({m: [r.meta["fingerprint"] for r in recs] for m, recs in curves.items()})
    closed = timed("closed loop", closed_loop_study, cfg, store, curves, key=key, progress=progress)
    firsts = {model: recs[0] for model, recs in curves.items()}
    speed = timed("speed limit", speed_limit_study, cfg, store, firsts, key=key, progress=progress)

    # chapter 8: the ablations and the discussion's stale background
    ablation = timed(
        "ablations", ab.threshold_delta_ablation, cfg, store, runs=ablations, progress=p
    )
    alternatives = timed("offline alternatives", ab.offline_alternatives, cfg, *data, progress=p)
    networks = timed("network ablation", ab.network_ablation, cfg, *data, progress=progress)
    standardised = curves[cfg.models[0]][: cfg.ablation_seeds]  # beside the raw-input runs
    scaling = timed(
        "input scaling", ab.input_scaling_ablation, cfg, *data, standardised, progress=p
    )
    background = timed(
        "background", bg.background_study, cfg, store, firsts[cfg.models[0]], test_ds, key=key
    )
    tabular = timed("tabular", tabular_study, cfg, train_ds, test_ds)
    ceiling = timed("ceiling", ceiling_study, cfg, store, test_ds, cfg.ceiling, ds=ds, progress=p)
    real = timed("real frames", real_frame_study, cfg, store, curves, train_ds, test_ds, key=key)
    val = stages.validation_split(cfg, train_ds)[1]  # D_val, on which every run chose its best
    results = {
        "preset": cfg.preset,
        "references": lc.reference_precisions(test_ds),
        "test_class_shares": lc.class_shares(test_ds),
        "dataset": {**stages.dataset_summary(ds, train_ds, test_ds), "val_units": val.num_units},
        "learning_curves": {m: lc.curve_summary(r) for m, r in curves.items()},
        "update_modes": {f"{m} {other}": lc.curve_summary(r) for m, r in modes.items()},
        "band_probe": probe,
        "closed_loop": closed,
        "speed_limit": speed,
        "ablations": ablation,
        "network_ablation": networks,
        "input_scaling": scaling,
        "offline_alternatives": {k: lc.curve_summary(v) for k, v in alternatives.items()},
        "background": background,
        "tabular": tabular,
        "ceiling": ceiling.to_json(),
        "real_frames": real.to_json(),
        "timings": timings,
        "total_seconds": time.perf_counter() - started,
        "results_key": st.results_key(cfg, store),
    }
    results = json.loads(json.dumps(results, default=st.json_default))
    typed = Results.from_json(results)  # every section reads as its study's, before it is stored
    results["results_checksum"] = st.content_checksum(results)  # checked by current_results
    store.write_json("results.json", results)
    return typed
