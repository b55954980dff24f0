"""``sfdqn sweep``, ``input-study``, ``online-study``, ``lookahead``, ``map-closed-loop``.

The studies that run beside ``reproduce``.

Each takes the parsed flags (:mod:`sfdqn.commands.flags`), prints one table or one line per
cell and returns the exit status (``sweep``: 1 when some runs failed).
"""

import sys
from pathlib import Path
from typing import Any

from sfdqn.commands.options import checked_store, positive


def sweep_command(args: Any) -> int:
    """``sfdqn sweep SPEC``: the grid of runs the TOML file describes, one table."""
    from sfdqn.executors import make_executor
    from sfdqn.experiments.sweep import run_sweep

    positive(args.workers, "--workers")
    positive(args.max_points, "--max-points")
    if not args.spec.is_file():
        raise FileNotFoundError(f"{args.spec}: no sweep file there")
    executor = make_executor(args.executor, workers=args.workers, scheduler=args.scheduler)
    try:
        result = run_sweep(
            args.spec,
            data_dir=args.data_dir,
            executor=executor,
            progress=not args.quiet,
            max_points=args.max_points,
        )
    finally:
        executor.close()
    print(f"{result.table_path}: {len(result.table)} rows")
    for failure in result.failures:
        print(f"sfdqn sweep: failed: {failure.label}: {failure.error}", file=sys.stderr)
    return 1 if result.failures else 0


def online_study_command(args: Any) -> int:
    """``sfdqn online-study``: Stable-Baselines3's learners online, in closed loop."""
    import time

    from sfdqn.experiments.online import STORE_NAME, online_findings, online_study
    from sfdqn.intervals import format_interval
    from sfdqn.presets import ReproduceConfig

    positive(args.workers, "--workers")
    cfg = ReproduceConfig.named(args.preset)
    store = checked_store(args, args.preset)
    t0 = time.perf_counter()
    result = online_study(cfg, store, args.study, workers=args.workers, progress=not args.quiet)
    print(f"{'learner':8s} {'steps':>8s}  share of steps in the band (seeds)")
    for algorithm in result.config.algorithms:
        for steps, iv in zip(*result.curve(algorithm), strict=True):
            print(f"{algorithm:8s} {steps:8,d}  {format_interval(iv)}")
    print(online_findings(result))
    print(f"({time.perf_counter() - t0:.1f} s; results in {store.path(STORE_NAME)})")
    return 0


def input_study_command(args: Any) -> int:
    """``sfdqn input-study``: the network's inputs in simulation and on real frames."""
    import time

    from sfdqn.experiments.input_study import (
        format_table,
        input_study,
        sensor_variant,
        stored_raw_runs,
        study_file,
    )
    from sfdqn.presets import ReproduceConfig

    study = args.study
    preset = ReproduceConfig.named(args.preset)
    cfg, store = sensor_variant(preset, checked_store(args, args.preset), study.sensor)
    t0 = time.perf_counter()
    result = input_study(
        cfg,
        store,
        kinds=study.kinds,
        seeds=study.seeds,
        num_steps=study.steps,
        image_only=study.image_only,
        progress=not args.quiet,
    )
    held, frames = result.stored, result.stored["real_frames"]
    print(
        f"network inputs: model {held['model']} ({held['update']}), M = "
        f"{result.num_steps}, seeds {list(result.seeds)}, threshold {held['threshold']}; "
        f"{frames['n']} real presses {frames['class_counts']}"
    )
    print(format_table(result))
    stored = stored_raw_runs(store, result)
    if stored:
        pairs = ", ".join(f"s{seed}: {mine:.4f} / {theirs:.4f}" for seed, mine, theirs in stored)
        print(f"raw final precision, this study / the stored learning-curve run: {pairs}")
    where = store.path(study_file(study.image_only, result.seeds))
    print(f"({time.perf_counter() - t0:.1f} s; results in {where})")
    return 0


def lookahead_command(args: Any) -> int:
    """``sfdqn lookahead``: chapter 9's lookahead estimate on many of D_test's states."""
    import time

    from sfdqn.experiments.ceiling import (
        LOOKAHEAD_FILE,
        LookaheadConfig,
        lookahead_interval,
        lookahead_study,
        open_tie_words,
    )
    from sfdqn.intervals import format_interval
    from sfdqn.presets import ReproduceConfig

    positive(args.workers, "--workers")
    cfg = ReproduceConfig.named(args.preset)
    store = checked_store(args, args.preset)
    t0 = time.perf_counter()
    result = lookahead_study(cfg, store, args.study, workers=args.workers, progress=not args.quiet)
    counts = result.subset_class_counts
    print(
        f"lookahead estimate of Eq. 2's greedy policy on {result.num_states} of D_test's "
        f"{result.num_test_states} distinct states ({counts['below']} below, {counts['in']} "
        f"in, {counts['above']} above the band): "
        f"{format_interval(lookahead_interval(result))} paper precision, ties broken at random"
        f"{open_tie_words(result)}"
    )
    if result.ties is not None:
        ties = result.ties
        print(
            f"{ties.states} states held a near-tie after {ties.first_rollouts} rollouts and got "
            f"{ties.rollouts}; {result.monte_carlo.decisions_within_2se_of_eps} near-tie "
            f"decisions remain (of {ties.decisions_before})"
        )
    book = LookaheadConfig.for_preset(args.preset)
    if args.study != book:
        print(
            f"(not the sample the book reads, {book.states_per_class} with {book.rollouts} "
            f"rollouts and {book.tie_rollouts} for near-ties: chapter 9 shows its box until "
            "that one runs, and it replaces this file)"
        )
    print(f"({time.perf_counter() - t0:.1f} s; result in {store.path(LOOKAHEAD_FILE)})")
    return 0


def map_closed_loop_command(args: Any) -> int:
    """``sfdqn map-closed-loop SPEC``: the map's cells in closed loop and on real frames."""
    from sfdqn.experiments.map_closed_loop import map_closed_loop, map_real_frames
    from sfdqn.experiments.stored import StoredInterval
    from sfdqn.intervals import Interval, format_interval

    study = args.study
    if args.data_dir is not None and Path(args.data_dir).is_file():
        raise ValueError(f"{args.data_dir} is a file, not a folder: pass a folder as --data-dir")
    result = map_closed_loop(
        study.spec, data_dir=args.data_dir, workers=study.workers, progress=not args.quiet
    )
    real = map_real_frames(study.spec, data_dir=args.data_dir)

    def shown(iv: StoredInterval) -> str:
        return format_interval(Interval.from_json(iv.to_json()), "number", 3)

    for cell in result.cells:
        where = ", ".join(f"{k} = {v}" for k, v in cell.fields.items())
        print(
            f"{where}: SFDQN {shown(cell.sfdqn)}, proportional {shown(cell.proportional)}, "
            f"difference {shown(cell.difference)}"
        )
    for on_real in real.cells:
        where = ", ".join(f"{k} = {v}" for k, v in on_real.fields.items())
        print(
            f"{where}: real class-balanced {shown(on_real.balanced('real'))}, "
            f"simulated-real {shown(on_real.balanced('simulated-real'))}"
        )
    print(f"(closed loop {result.seconds:.1f} s)")
    return 0
