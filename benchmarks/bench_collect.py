"""Time to collect the paper-scale offline dataset with Algorithm 1 (chapter 4).

Times :func:`sfdqn.behaviour.collect` for N units (Sec. IV-C: 12,000) with its default worker
processes, beside a reference measured in the same run: the same collection in one process
(the plain serial loop of Algorithm 1). Both must give the same dataset, byte for byte; the
benchmark checks it. Each unit is one environment step plus the 9-action probe of the state's
ground truth (chapter 6).

Usage::

    python benchmarks/bench_collect.py            # N = 12,000 (about a minute in all)
    python benchmarks/bench_collect.py --units 2000
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np

from sfdqn.behaviour import CollectConfig, collect

TARGET_SECONDS = 30.0
"""The target for the paper-scale dataset on the 2-core reference machine."""


def timed(num_units: int, seed: int, workers: int | None):
    """``(seconds, dataset)`` of one collection, wall time including the worker start-up."""
    t0 = time.perf_counter()
    ds = collect(num_units, seed=seed, progress=False, workers=workers)
    return time.perf_counter() - t0, ds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--units", type=int, default=12_000, help="N, units to collect")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    streams = CollectConfig().streams
    fast, ds = timed(args.units, args.seed, None)
    ref, ds_ref = timed(args.units, args.seed, 1)
    arrays = [f.name for f in dataclasses.fields(ds) if f.name != "meta"]
    same = all(
        np.array_equal(getattr(ds, k), getattr(ds_ref, k), equal_nan=ds_ref_kind == "f")
        for k in arrays
        for ds_ref_kind in [getattr(ds_ref, k).dtype.kind]
    )
    if not same:
        raise SystemExit("the parallel and the serial collection differ: a determinism bug")
    print(f"cores: {os.cpu_count()}   streams: {streams}   units: {args.units}")
    print(f"collect (workers={ds.meta['collect_workers']}): {fast:6.1f} s")
    print(f"reference (one process):   {ref:6.1f} s")
    print(f"ratio reference / collect: {ref / fast:.2f}x")
    print(f"per unit: {1e3 * fast / args.units:.2f} ms")
    print("datasets byte-identical: yes")
    if args.units == 12_000:
        verdict = "met" if fast < TARGET_SECONDS else "missed"
        print(f"target < {TARGET_SECONDS:.0f} s for the paper-scale dataset: {verdict}")


if __name__ == "__main__":
    main()
