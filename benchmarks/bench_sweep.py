"""The cost of the executor: one 8-run smoke sweep, local and on a Dask ``LocalCluster``.

Runs ``sweeps/smoke-2x2.toml`` (2 x 2 points, 2 seeds: 2 datasets and 8 training runs) from an
empty results folder on each executor, and prints the wall times and their ratios against the
reference measured in the same run, ``local`` with the same number of workers:

* ``local``, 1 worker (every task in this process);
* ``local``, 2 workers (spawned processes);
* ``dask``, a 2-worker ``LocalCluster`` (its start-up timed apart: a cluster is started once
  for a whole sweep, or is already running).

It also times Dask's overhead per task (``--tasks`` empty tasks on the same cluster and on 2
local processes, both warm) and the compute speed inside a worker (8 tasks of 1 s of small
NumPy steps: the steps each executor's workers get done). The tables of every executor must
be byte-identical; the benchmark checks it.

Usage::

    python benchmarks/bench_sweep.py              # about a minute on 2 cores
    python benchmarks/bench_sweep.py --repeat 3   # the best of 3 per executor
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from sfdqn.executors import DaskExecutor, LocalExecutor
from sfdqn.experiments.sweep import load_spec, run_sweep

SPEC = Path(__file__).parents[1] / "sweeps" / "smoke-2x2.toml"


def nothing(x: int) -> int:
    """An empty task: what remains of its time is the executor's."""
    return x


def busy(seconds: float) -> int:
    """About ``seconds`` of one core in small NumPy steps from Python; returns the steps done.

    Like a training loop's mix of Python and small array operations: the worker's throughput.
    """
    import numpy as np

    x, t0, steps = np.ones(256), time.perf_counter(), 0
    while time.perf_counter() - t0 < seconds:
        x = np.tanh(x * 1.0001)
        steps += 1
    return steps


def throughput(executor, tasks: int = 8, seconds: float = 1.0) -> float:  # type: ignore[no-untyped-def]
    """Steps of :func:`busy` per task: compute speed inside the executor's workers."""
    executor.map(busy, [0.01] * 2, progress=False)
    return sum(executor.map(busy, [seconds] * tasks, progress=False)) / tasks


def sweep_seconds(executor, repeat: int) -> tuple[float, bytes]:  # type: ignore[no-untyped-def]
    """The best wall time of ``repeat`` sweeps from empty folders, and the table's bytes."""
    spec, best, table = load_spec(SPEC), float("inf"), b""
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as root:
            t0 = time.perf_counter()
            result = run_sweep(spec, data_dir=Path(root), executor=executor, progress=False)
            best = min(best, time.perf_counter() - t0)
            table = result.table_path.read_bytes()
    return best, table


def per_task_seconds(executor, tasks: int) -> float:  # type: ignore[no-untyped-def]
    """Wall seconds per empty task, over ``tasks`` of them."""
    executor.map(nothing, list(range(4)), progress=False)  # warm: workers started, imports done
    t0 = time.perf_counter()
    executor.map(nothing, list(range(tasks)), progress=False)
    return (time.perf_counter() - t0) / tasks


def main() -> None:
    """Time the sweep on each executor and print the ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1, help="sweeps per executor (best kept)")
    parser.add_argument("--tasks", type=int, default=200, help="empty tasks for the overhead")
    args = parser.parse_args()

    local1, table1 = sweep_seconds(LocalExecutor(1), args.repeat)
    with LocalExecutor(2) as local:
        local2, table2 = sweep_seconds(local, args.repeat)
        local_task = per_task_seconds(local, args.tasks)
        local_speed = throughput(local)
    t0 = time.perf_counter()
    with DaskExecutor("local", workers=2) as dask:
        startup = time.perf_counter() - t0
        dask2, table3 = sweep_seconds(dask, args.repeat)
        dask_task = per_task_seconds(dask, args.tasks)
        dask_speed = throughput(dask)
    assert table1 == table2 == table3, "the executors' tables differ"

    print(f"8-run smoke sweep ({SPEC.name}), best of {args.repeat}, tables identical")
    print(f"{'executor':28s} {'seconds':>8s} {'ratio':>7s}")
    print(f"{'local, 1 worker':28s} {local1:8.2f} {local1 / local2:7.2f}  (vs local, 2 workers)")
    print(f"{'local, 2 workers (reference)':28s} {local2:8.2f} {1.0:7.2f}")
    print(f"{'dask LocalCluster, 2 workers':28s} {dask2:8.2f} {dask2 / local2:7.2f}")
    print(f"LocalCluster start-up: {startup:.2f} s (once per sweep, not in the times above)")
    print(
        f"per empty task ({args.tasks}): dask {dask_task * 1e3:.2f} ms, "
        f"local processes {local_task * 1e3:.2f} ms"
    )
    print(
        f"compute in a worker (8 tasks of 1 s): dask / local = {dask_speed / local_speed:.3f} "
        "(steps done; 1 = no cost of the executor on the work itself)"
    )


if __name__ == "__main__":
    main()
