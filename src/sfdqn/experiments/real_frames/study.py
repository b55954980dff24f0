"""The book's real-frame stage (chapter 12): every learning-curve policy on the benchmark."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from sfdqn.actions import NUM_ACTIONS
from sfdqn.metrics import band_class
from sfdqn.policy import SFDQNPolicy

if TYPE_CHECKING:
    import pandas as pd

    from sfdqn.dataset import OfflineDataset
    from sfdqn.experiments.store import Store, TrainRecord
    from sfdqn.presets import ReproduceConfig
from sfdqn.experiments.real_frames.benchmark import (
    JOINT_OFFSETS,
    RealBenchmarkConfig,
    _offset_joints,
    joint_agreement,
    real_frame_benchmark,
)
from sfdqn.experiments.real_frames.result import RealFrameResult
from sfdqn.experiments.real_frames.scores import CONTACT_RATE_RULE, MEAN_JOINTS

# -------------------------------------------------------------- the book's stage
REAL_FRAMES_VERSION: int = 3
"""Version of :func:`real_frame_study`'s result; part of its key."""

STUDY_SETS: tuple[str, ...] = ("real", "semi-real", "simulated", "simulated-real")
"""The sets :func:`real_frame_study` summarises (``simulated-mean-joints`` stays in the table of
:func:`real_frame_benchmark`)."""

_SUMMARY_COLUMNS: tuple[str, ...] = (
    "precision",
    "balanced_precision",
    "precision_below",
    "precision_in",
    "precision_above",
)


def real_frame_study(
    cfg: ReproduceConfig,
    store: Store,
    curves: Mapping[str, Sequence[TrainRecord]],
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    *,
    key: str,
) -> RealFrameResult:
    """Every learning-curve policy, final and best weights, on real and matched simulated states.

    The book's summary of :func:`real_frame_benchmark` (chapter 12): per model and weights, the
    mean over training seeds of each score on each of :data:`STUDY_SETS`, with its 95 %
    bootstrap interval over seeds (:func:`sfdqn.metrics.bootstrap_interval`); the references of
    each set; its class counts; the chosen actions on the real presses, summed over seeds; and
    the joints' weight: the share of real presses whose action stays the same when joint 3 or
    joint 4 is moved by each of :data:`JOINT_OFFSETS` from the D_train mean (mean over the four
    moves and the seeds), beside the training spread of those joints.

    Returns the typed result (:class:`~sfdqn.experiments.real_frames.RealFrameResult`); its
    JSON (``to_json()``) is cached as ``real_frames.json`` while ``key`` (the runs'
    fingerprints), D_train, D_test and :data:`REAL_FRAMES_VERSION` hold.
    """
    from sfdqn.experiments.store import fingerprint

    stamp = fingerprint(
        {
            "version": REAL_FRAMES_VERSION,
            "runs": key,
            "train": train_ds.checksum(),
            "test": test_ds.checksum(),
            "contact": cfg.env.contact,
        }
    )
    found = store.cached_json(
        "real_frames.json", stamp, lambda: _real_frame_json(cfg, curves, train_ds, test_ds)
    )
    return RealFrameResult.from_json(found)


def _real_frame_json(
    cfg: ReproduceConfig,
    curves: Mapping[str, Sequence[TrainRecord]],
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
) -> dict[str, object]:
    """:func:`real_frame_study`'s JSON: every policy on the benchmark, summarised over seeds."""
    from sfdqn.metrics import bootstrap_interval
    from sfdqn.seeding import rng as child_rng

    policies, names = {}, []
    for model, recs in curves.items():
        for rec in recs:
            for weights, path in (("final", rec.policy_path), ("best", rec.best_policy_path)):
                name = f"{model}/{weights}/s{int(rec.meta['seed'])}"
                policies[name] = SFDQNPolicy.load(path)
                names.append((name, model, weights))
    bench = real_frame_benchmark(
        policies, train_ds, test_ds, cfg=RealBenchmarkConfig(contact=cfg.env.contact)
    )
    table = bench.table
    refs = table[table["role"] == "reference"]
    summary = []
    for model in curves:
        for weights in ("final", "best"):
            mine = [n for n, m, w in names if m == model and w == weights]
            for set_name in STUDY_SETS:
                rows = table[(table["set"] == set_name) & table["policy"].isin(mine)]
                entry: dict[str, Any] = {
                    "model": model,
                    "weights": weights,
                    "set": set_name,
                    "seeds": len(rows),
                }
                for col in _SUMMARY_COLUMNS:
                    values = rows[col].to_numpy(dtype=np.float64)
                    values = values[np.isfinite(values)]
                    if values.size == 0:
                        entry[col] = {"estimate": None, "low": None, "high": None}
                        continue
                    iv = bootstrap_interval(
                        values, child_rng(0, f"real-frames/{model}/{weights}/{set_name}/{col}")
                    )
                    entry[col] = {"estimate": iv.estimate, "low": iv.low, "high": iv.high}
                summary.append(entry)
    references = {}
    for set_name in STUDY_SETS:
        mine = refs[refs["set"] == set_name].set_index("policy")
        references[set_name] = {
            ref: {col: mine.loc[ref, col] for col in ("precision", "balanced_precision")}
            for ref in ("random", "best-constant", CONTACT_RATE_RULE)
        }
        references[set_name]["best_constant_action"] = _best_constant_action(mine)
    first = bench.sets["real"]
    counts = {
        s: np.bincount(band_class(bench.sets[s].contact_rates), minlength=3).tolist()
        for s in STUDY_SETS
    }
    real_actions = {
        f"{model}/{weights}": np.sum(
            [
                np.bincount(bench.actions[(n, "real")], minlength=NUM_ACTIONS)
                for n, m, w in names
                if m == model and w == weights
            ],
            axis=0,
        ).tolist()
        for model in curves
        for weights in ("final", "best")
    }
    gaps = {s: [bench.sets[s].rate_gap, bench.sets[s].mean_rate_gap] for s in STUDY_SETS}
    offsets = {}
    for model in curves:
        for weights in ("final", "best"):
            mine = [policies[n] for n, m, w in names if m == model and w == weights]
            offsets[f"{model}/{weights}"] = {
                f"{o:g}": float(
                    np.mean(
                        [
                            joint_agreement(
                                p, first.images, bench.joints, _offset_joints(bench.joints, o)
                            ).mean()
                            for p in mine
                        ]
                    )
                )
                for o in JOINT_OFFSETS
            }
    frames = np.unique(train_ds.obs_index)
    spread = train_ds.joints[frames][:, 2:4].std(axis=0)
    near = presses_near_edges(first.contact_rates, first.images[0].size, cfg)
    return {
        "summary": summary,
        "references": references,
        "class_counts": counts,
        "real_actions": real_actions,
        "rate_gaps": gaps,
        "real_rates": [float(first.contact_rates.min()), float(first.contact_rates.max())],
        "alphas": list(RealBenchmarkConfig().alphas),
        "joints": MEAN_JOINTS,
        "joint_offsets": offsets,
        "joint_spread": spread.tolist(),
        "near_edges": near,
    }


def presses_near_edges(
    contact_rates: np.ndarray, num_pixels: int, cfg: ReproduceConfig, within: int = 1
) -> int:
    """How many states lie within ``within`` changed pixels of a band edge (Eq. 1, Eq. 2).

    ContactRate is ``scale x changed pixels / num_pixels`` (Eq. 1), so a state whose changed
    pixel count is within one pixel of ``cr_min`` or ``cr_max`` expressed in pixels changes its
    band class, and so its good actions, when one pixel of the threshold filter flips.
    """
    if isinstance(within, bool) or not isinstance(within, int) or within < 0:
        raise ValueError(f"within must be a non-negative integer (pixels), got {within!r}")
    per_pixel = cfg.env.contact.scale / float(num_pixels)  # ContactRate of one changed pixel
    rates = np.asarray(contact_rates, dtype=np.float64)
    edges = np.array([cfg.env.reward.cr_min, cfg.env.reward.cr_max])
    distance = np.abs(rates[:, None] - edges[None, :]).min(axis=1) / per_pixel
    return int(np.sum(distance <= within + 1e-9))


def _best_constant_action(refs: pd.DataFrame) -> int:
    constants = refs.loc[[f"constant-{a}" for a in range(NUM_ACTIONS)], "precision"]
    return int(np.argmax(constants.to_numpy()))
