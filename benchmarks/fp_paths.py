"""Does a verdict of the claims table move with the CPU's floating-point path?

Every training run is byte-identical on one machine, but not across CPUs: the compiled engine
(Numba) and ATen pick instructions for the CPU they run on (AVX2 and FMA here), and a fused
multiply-add rounds once where a multiply then an add rounds twice. Over 200,000 updates such
differences grow into other weights. This script measures how far that moves the book's
claims: it retrains every learning-curve run of a preset (each seed of each model) on the
store's own dataset under another floating-point path (``NUMBA_CPU_NAME=generic``: Numba
compiled for a generic x86-64 CPU, without AVX2 or FMA; ``ATEN_CPU_CAPABILITY=default``: ATen's
kernels without vector extensions), in a folder of its own, runs each new policy in the closed
loop (``sfdqn evaluate``, the preset's surfaces and world seeds), and prints each seed's final
precision on both paths and every row of the claims table whose measurement moves, with both
verdicts::

    .venv/bin/sfdqn reproduce --preset companion                       # the store it compares to
    .venv/bin/python benchmarks/fp_paths.py --preset companion --workers 2   # ~15 min, 2 cores

The other path's runs go to ``<data-dir>/fp-generic/<preset>/`` and are reused by a second call.
The table's verdicts on both paths are stored beside the preset's results (``fp_paths.json``,
:mod:`sfdqn.claims.fp_path`, under a key of the claims table they were made from); the
introduction's claims table reads them into its "other FP path" column.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from sfdqn.claims import claims_table
from sfdqn.claims.fp_path import FP_PATHS_FILE, OTHER_PATH, FpPathResult, fp_paths_key
from sfdqn.experiments.learning_result import CurveSummary
from sfdqn.experiments.results import Results
from sfdqn.experiments.store import Store, TrainRecord, data_root, read_record
from sfdqn.metrics import curve_final
from sfdqn.presets import ReproduceConfig

SFDQN = Path(sys.executable).with_name("sfdqn")


def _records(root: Path, model: str, seeds: tuple[int, ...]) -> list[TrainRecord]:
    out = []
    for s in seeds:
        path = root / "train" / f"{model}-per_unit-s{s}.npz"
        curves, meta = read_record(path)
        out.append(TrainRecord(path.stem, curves, meta, path, path))
    return out


def _run(args: list[str], log: Path) -> None:
    env = os.environ | OTHER_PATH
    with log.open("w") as handle:
        done = subprocess.run(args, env=env, stdout=handle, stderr=subprocess.STDOUT, check=False)
    if done.returncode != 0:
        raise SystemExit(f"fp_paths: {' '.join(args)} failed (exit {done.returncode}); see {log}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="companion", choices=("companion", "paper", "smoke"))
    parser.add_argument("--data-dir", type=Path, default=None, help="results root (data/)")
    parser.add_argument("--workers", type=int, default=2, help="runs at a time")
    args = parser.parse_args()
    if args.workers < 1:
        parser.error("--workers must be at least 1")
    cfg = ReproduceConfig.named(args.preset)
    root = (data_root() if args.data_dir is None else args.data_dir) / cfg.preset
    results_path = root / "results.json"
    if not results_path.is_file():
        parser.error(f"no {results_path}: run sfdqn reproduce --preset {args.preset} first")
    base = json.loads(results_path.read_text())
    other_root = root.parent / "fp-generic"
    other = other_root / cfg.preset
    (other / "logs").mkdir(parents=True, exist_ok=True)
    if not (other / "dataset.npz").is_file():
        shutil.copy(root / "dataset.npz", other / "dataset.npz")  # the same data, byte for byte

    runs = [(m, s) for m in cfg.models for s in cfg.seeds_of(m)]
    train = [
        ([str(SFDQN), "train", "--preset", cfg.preset, "--model", m, "--seed", str(s),
          "--data-dir", str(other_root), "--quiet"], other / "logs" / f"train-{m}-s{s}.log")
        for m, s in runs
    ]  # fmt: skip
    print(f"{len(train)} runs under {OTHER_PATH} -> {other}", file=sys.stderr, flush=True)
    with ThreadPoolExecutor(args.workers) as pool:
        list(pool.map(lambda job: _run(*job), train))

    shares = {}
    for m, s in runs:  # every new policy in the closed loop, the preset's surfaces and seeds
        out = other / "logs" / f"evaluate-{m}-s{s}.json"
        if not out.is_file():
            policy = other / "train" / f"{m}-per_unit-s{s}.policy.pt"
            _run([str(SFDQN), "evaluate", str(policy), "--preset", cfg.preset,
                  "--data-dir", str(other_root)], out)  # fmt: skip
        for row in json.loads(out.read_text()):
            shares[(m, s, row["surface"], row["seed"])] = row

    moved = copy.deepcopy(base)
    for model in cfg.models:
        seeds = cfg.seeds_of(model)
        ours, theirs = _records(root, model, seeds), _records(other, model, seeds)
        moved["learning_curves"][model] = CurveSummary.from_records(theirs).to_json()
        for label, recs in (("AVX2/FMA (the store)", ours), ("generic (retrained)", theirs)):
            finals = np.array([float(curve_final(r.curves["precision"])) for r in recs])
            print(f"{model:8s} {label:22s} final precision per seed {np.round(finals, 3)}")
    for row in moved.get("closed_loop", []):
        model = row["controller"].removeprefix("SFDQN (").removesuffix(")")
        key = (model, row.get("policy_seed"), row["surface"], row["seed"])
        if row["controller"].startswith("SFDQN") and key in shares:
            for field in ("share_in_band", "contact_losses", "unsafe_contacts"):
                row[field] = shares[key][field]
    table = claims_table(Results.from_json(base))
    moved_table = claims_table(Results.from_json(moved))
    result = FpPathResult.from_tables(table, moved_table, len(runs))
    store = Store.for_preset(cfg.preset, root.parent)
    store.path(FP_PATHS_FILE).unlink(missing_ok=True)  # this run's result, not an earlier one
    store.cached_json(FP_PATHS_FILE, fp_paths_key(table), result.to_json)
    before = {r["claim"]: r for r in table}
    after = {r["claim"]: r for r in moved_table}
    print()
    changed = 0
    for claim, row in before.items():
        if row["companion"] != after[claim]["companion"]:
            changed += row["verdict"] != after[claim]["verdict"]
            new = after[claim]
            print(f"{claim}\n  store  : {row['companion']}\n           -> {row['verdict']}")
            print(f"  generic: {new['companion']}\n           -> {new['verdict']}")
    print(f"\n{changed} of {len(before)} verdicts change with the floating-point path.")
    print(f"written: {store.path(FP_PATHS_FILE)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
