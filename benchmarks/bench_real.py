"""The stored policies on real GelSight frames: Sec. V-B precision off the simulator.

Loads every stored policy under ``<data-dir>/<preset>/train/`` (the final ``*.policy.pt`` and
the best ``*.best.policy.pt`` of each run), the preset's dataset and its D_train / D_test split,
and runs :func:`sfdqn.experiments.real_frames.real_frame_benchmark`: the paper's precision
(Sec. V-B), per ContactRate class and class-balanced, on

* ``real``: the 48 real ball presses shipped by ``taxim``;
* ``semi-real``: the presses scaled toward / away from the real background, B + alpha (I - B);
* ``simulated``: the D_test states of nearest ContactRate to each semi-real frame
  (``simulated-real``: to each real press; ``simulated-mean-joints``: ``simulated`` with the
  D_train mean joints),

beside the random and constant-action references. The real presses have no joint readings:
real and semi-real states carry the mean joints of D_train's frames (the ``joints`` column).

Prints the references, one line per (policy, set), a summary over seeds, and how often the
action on the real frames changes when the mean joints are replaced by those of random D_train
frames. ``--out`` writes the whole table as CSV (atomically), ``--q-out`` the Q values of each
policy on the real presses (``.npz``).

    .venv/bin/python benchmarks/bench_real.py                        # data/companion
    .venv/bin/python benchmarks/bench_real.py --out /tmp/real.csv --summary-only
"""

from __future__ import annotations

import argparse
import io
import re
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from sfdqn.behaviour import CollectConfig
from sfdqn.dataset import OfflineDataset
from sfdqn.experiments.real_frames import DEFAULT_ALPHAS, SETS, RealBenchmarkConfig
from sfdqn.experiments.real_frames import real_frame_benchmark as benchmark
from sfdqn.experiments.stages import get_split
from sfdqn.experiments.store import Store, dataset_key
from sfdqn.fileio import atomic_write
from sfdqn.policy import SFDQNPolicy
from sfdqn.reproduce import PRESETS, ReproduceConfig

RUN_NAME = re.compile(r"^(?P<model>[a-z_]+)-(?P<update>[a-z_]+)-s(?P<seed>\d+)$")
"""``<model>-<update>-s<seed>``, the names the training stage gives its runs."""


def load_policies(train_dir: Path) -> tuple[dict[str, SFDQNPolicy], pd.DataFrame]:
    """Every ``*.policy.pt`` under ``train_dir``, by name (``run`` or ``run.best``).

    Also a table of what each name says: run, model, update, seed, weights (final / best).
    """
    policies: dict[str, SFDQNPolicy] = {}
    info = []
    paths = sorted(train_dir.glob("*.policy.pt"))
    for path in paths:
        stem = path.name.removesuffix(".policy.pt")
        run, weights = (
            (stem[: -len(".best")], "best") if stem.endswith(".best") else (stem, "final")
        )
        policies[stem] = SFDQNPolicy.load(path)
        m = RUN_NAME.match(run)
        info.append(
            {
                "policy": stem,
                "run": run,
                "model": m["model"] if m else run,
                "update": m["update"] if m else "",
                "seed": int(m["seed"]) if m else -1,
                "weights": weights,
            }
        )
    order = sorted(range(len(info)), key=lambda i: (info[i]["run"], info[i]["weights"] != "final"))
    names = [info[i]["policy"] for i in order]
    return {n: policies[n] for n in names}, pd.DataFrame([info[i] for i in order])


def load_dataset(cfg: ReproduceConfig, store: Store) -> OfflineDataset:
    """The preset's stored dataset; exits (no collection) if it is missing or stale."""
    path = store.path("dataset.npz")
    key = dataset_key(cfg.dataset.num_units, cfg.data_seed, cfg.env, CollectConfig())
    if not path.is_file():
        sys.exit(f"bench_real: no dataset at {path}: run `sfdqn reproduce` for this preset first")
    ds = OfflineDataset.load(path)
    if ds.meta.get("fingerprint") != key:
        sys.exit(f"bench_real: {path} was made with other settings than preset {cfg.preset!r}")
    return ds


def histogram(row: pd.Series) -> str:
    """The chosen actions as ``action:count`` pairs, most frequent first."""
    counts = [(a, row[f"a{a}"]) for a in range(9) if row[f"a{a}"] > 0]
    return " ".join(f"{a}:{c:.4g}" for a, c in sorted(counts, key=lambda x: (-x[1], x[0])))


SCORES = ["precision", "balanced_precision", "precision_below", "precision_in", "precision_above"]


def compact(table: pd.DataFrame) -> pd.DataFrame:
    """Scores rounded to 3 digits, classes and actions in a few columns."""
    out = table[["policy", "set", "joints", *SCORES]].copy()
    out.columns = ["policy", "set", "joints", "prec", "balanced", "p_below", "p_in", "p_above"]
    out["n b/i/a"] = [f"{r.n_below}/{r.n_in}/{r.n_above}" for r in table.itertuples(index=False)]
    out["actions"] = [histogram(r) for _, r in table.iterrows()]
    return out.round(3)


def write_csv(path: Path, table: pd.DataFrame) -> None:
    buf = io.StringIO()
    table.to_csv(buf, index=False)
    atomic_write(path, lambda h: h.write(buf.getvalue()), text=True)


def write_q(path: Path, q_values: dict[str, np.ndarray], rates: np.ndarray) -> None:
    arrays = {f"q/{name}": q for name, q in q_values.items()}
    arrays["contact_rates"] = rates
    atomic_write(path, lambda h: np.savez(h, **arrays))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="companion", choices=PRESETS)
    parser.add_argument(
        "--data-dir", type=Path, default=None, help="folder holding <preset>/ (default: data/)"
    )
    parser.add_argument("--out", type=Path, default=None, help="write the full table as CSV")
    parser.add_argument("--q-out", type=Path, default=None, help="write real-frame Q values (.npz)")
    parser.add_argument(
        "--alphas", type=float, nargs="+", default=list(DEFAULT_ALPHAS), help="semi-real contrasts"
    )
    parser.add_argument(
        "--joint-samples", type=int, default=20, help="D_train joints tried on the real frames"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the joint samples")
    parser.add_argument("--summary-only", action="store_true", help="skip the per-policy lines")
    args = parser.parse_args()

    t0 = time.perf_counter()
    cfg = ReproduceConfig.named(args.preset)
    store = Store.for_preset(args.preset, root=args.data_dir)
    policies, info = load_policies(store.path("train"))
    if not policies:
        sys.exit(f"bench_real: no *.policy.pt under {store.path('train')}")
    ds = load_dataset(cfg, store)
    train_ds, test_ds = get_split(cfg, ds)
    result = benchmark(
        policies,
        train_ds,
        test_ds,
        cfg=RealBenchmarkConfig(
            alphas=tuple(args.alphas), contact=cfg.env.contact, joint_samples=args.joint_samples
        ),
        reward_cfg=cfg.env.reward,
        rng=np.random.default_rng(args.seed),
    )
    table = result.table.merge(info, on="policy", how="left")
    seconds = time.perf_counter() - t0

    pd.set_option("display.width", 200)
    pd.set_option("display.max_rows", 1000)
    pd.set_option("display.max_columns", 30)
    sets = result.sets
    print(f"preset {args.preset}: {store.root}; {len(policies)} policies; {seconds:.1f} s")
    print(
        f"D_train {train_ds.num_units} units / D_test {test_ds.num_units} units; band "
        f"[{cfg.env.reward.cr_min:g}, {cfg.env.reward.cr_max:g}]; threshold "
        f"{cfg.env.contact.threshold}; semi-real alphas {tuple(args.alphas)}"
    )
    print(
        "joints of the real and semi-real states (no readings with the presses): the D_train "
        f"mean, {np.array2string(result.joints, precision=4, suppress_small=True)}"
    )
    for name in SETS:
        fs = sets[name]
        gap = f"; ContactRate gap of the match max {fs.rate_gap:.1f}, mean {fs.mean_rate_gap:.2f}"
        print(
            f"  {name:22s} {len(fs.images):4d} states, ContactRate {fs.contact_rates.min():.1f}-"
            f"{fs.contact_rates.max():.1f}, joints {fs.joints_from}"
            + (gap if name.startswith("simulated") else "")
        )

    refs = table[table.policy.isin(["random", "best-constant", "best-constant-balanced"])]
    print("\nReferences (random: exact expectation; best constants chosen knowing the states):")
    print(compact(refs).drop(columns=["joints"]).to_string(index=False))

    pol = table[table.role == "policy"]
    if not args.summary_only:
        print("\nPolicies, one line per (policy, set):")
        print(compact(pol).drop(columns=["joints"]).to_string(index=False))

    print("\nSummary over seeds (mean; precision is Sec. V-B's, balanced = mean over classes):")
    summary = (
        pol.groupby(["model", "update", "weights", "set"], sort=False)[SCORES]
        .mean()
        .round(3)
        .reset_index()
    )
    summary.insert(
        3, "runs", pol.groupby(["model", "update", "weights", "set"], sort=False).size().values
    )
    summary.columns = [
        c.replace("precision_", "p_").replace("_precision", "") for c in summary.columns
    ]
    print(summary.to_string(index=False))

    if result.joint_table is not None:
        jt = result.joint_table.merge(info, on="policy")
        print(
            f"\nJoint sensitivity on the real presses: share of frames whose action with the "
            f"joints of one of {args.joint_samples} random D_train frames equals the action "
            "with the mean joints (mean over samples, and the worst sample)"
        )
        print(
            jt.groupby(["model", "update", "weights"], sort=False)[
                ["mean_agreement", "min_agreement"]
            ]
            .mean()
            .round(3)
            .reset_index()
            .to_string(index=False)
        )

    if args.out is not None:
        write_csv(args.out, table)
        print(f"\nwrote {args.out} ({len(table)} rows)")
    if args.q_out is not None:
        write_q(args.q_out, result.q_values, sets["real"].contact_rates)
        print(
            f"wrote {args.q_out} (Q values of {len(result.q_values)} policies on the real presses)"
        )


if __name__ == "__main__":
    main()
