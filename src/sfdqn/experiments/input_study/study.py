"""The input study's runs: each input trained per seed, scored in simulation and on real frames.

:func:`input_study` trains the first model of the preset on each input (:func:`_kind_runs`, one
:func:`_seed_run` per seed), scores both weights on the real presses (:func:`_real_scores`) and
summarises each over the seeds with a 95 % bootstrap interval (:func:`_summary`);
:func:`stored_input_study` reads the stored result without training.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from sfdqn.experiments.input_study.backgrounds import check_backgrounds
from sfdqn.experiments.input_study.config import (
    BENCHMARK_SETS,
    DEFAULT_SEEDS,
    INPUTS_VERSION,
    THRESHOLD_SHIFTS,
    check_args,
    study_dqn,
    study_file,
)
from sfdqn.experiments.input_study.result import InputStudyResult
from sfdqn.experiments.input_study.sensor import RealInputs, real_inputs
from sfdqn.inputs import INPUT_KINDS

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.dqn import DQNConfig, TrainHistory
    from sfdqn.experiments.real_frames.sets import FrameSet
    from sfdqn.experiments.store import Store
    from sfdqn.presets import ReproduceConfig
    from sfdqn.real_data import RealGelSight

__all__ = ["input_study", "stored_input_study"]


def _nan_to_none(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


def _interval(values: list[float], name: str) -> dict[str, Any]:
    from sfdqn.metrics import bootstrap_interval
    from sfdqn.seeding import rng

    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"estimate": None, "low": None, "high": None, "n": 0}
    iv = bootstrap_interval(v, rng(0, f"inputs/{name}"))
    return {
        "estimate": iv.estimate,
        "low": _nan_to_none(iv.low),
        "high": _nan_to_none(iv.high),
        "n": iv.n,
    }


@dataclass(frozen=True)
class _Plan:
    """What every run of one study shares: the preset, the data, the real presses, the flags."""

    cfg: ReproduceConfig
    ds: OfflineDataset
    real_frames: RealGelSight
    real: RealInputs
    kinds: tuple[str, ...]
    seeds: tuple[int, ...]
    num_steps: int | None
    image_only: bool
    progress: bool
    shifted: Mapping[int, tuple[FrameSet, FrameSet]] = field(default_factory=dict)
    """Threshold shift -> the real presses as states at that threshold and the D_test states
    matched to them by their ContactRate at it (:func:`_shifted_sets`)."""


def input_study(
    cfg: ReproduceConfig,
    store: Store,
    *,
    kinds: Sequence[str] = INPUT_KINDS,
    seeds: Sequence[int] = DEFAULT_SEEDS,
    num_steps: int | None = None,
    image_only: bool = False,
    progress: bool = False,
) -> InputStudyResult:
    """Train the first model on each network input; score it in simulation and on real frames.

    For each kind of :data:`~sfdqn.inputs.INPUT_KINDS` in ``kinds``: the dataset
    (:func:`~sfdqn.experiments.stages.get_dataset`) with every image replaced by
    :func:`~sfdqn.inputs.network_input` against its episode's background
    (:func:`episode_backgrounds`, :func:`with_network_input`), split as the book splits it
    (:func:`~sfdqn.experiments.stages.get_split`, then
    :func:`~sfdqn.experiments.stages.validation_split`: the split depends on the episodes only, so
    every kind has the same units in D_train, D_val and D_test); then for each seed one run of
    :func:`sfdqn.dqn.train` (:func:`study_dqn`, ``cfg.runtime``), fitted on D_train less D_val,
    best weights chosen on D_val, reported on D_test; and both weights scored on the real
    presses (:func:`real_inputs`) with :func:`sfdqn.experiments.real_frames.score_actions`.

    Args:
        cfg: The preset: world, data, split, Algorithm 2's schedule, runtime.
        store: Where the dataset and ``inputs.json`` live.
        kinds: The inputs to compare, distinct.
        seeds: Training seeds, distinct and non-negative.
        num_steps: M of every run; ``cfg.dqn.num_steps`` when None.
        image_only: Train the image-only variant (``NetworkConfig.joint_units = 0``: the joints
            are ignored) instead of Fig. 5's network; stored in :func:`study_file`'s own file.
        progress: Show progress bars (the re-collection and one bar over the runs).

    Returns:
        The typed result (:class:`~sfdqn.experiments.input_study.result.InputStudyResult`), whose
        JSON (``to_json()``) holds ``runs[kind]`` (per seed: final and best paper, true and
        per-class precision on D_test, best step, the scores on the real presses, the training
        key), ``summary[kind]`` (the mean over seeds of each with its 95 % bootstrap interval:
        ``sim`` and ``real``, each ``final`` and ``best``), the real presses' class counts and
        ContactRate range, the backgrounds' counts, the datasets' checksums, ``cost`` (wall
        seconds: the only entries that vary between identical calls) and the method in words.
        The JSON is cached as ``inputs.json`` while its key holds: :data:`INPUTS_VERSION`, the
        kinds, the seeds, the DQN config, the runtime and the engine it resolves to, the conv
        layers, the dataset's checksum, the world, the split, and a digest of the real frames.
    """
    from sfdqn.experiments.stages import get_dataset
    from sfdqn.experiments.store import Store
    from sfdqn.presets import ReproduceConfig
    from sfdqn.real_data import real_gelsight

    if not isinstance(cfg, ReproduceConfig):
        raise TypeError(f"cfg must be a ReproduceConfig, got {type(cfg).__name__}")
    if not isinstance(store, Store):
        raise TypeError(f"store must be a Store, got {type(store).__name__}")
    kinds, seeds = check_args(kinds, seeds, num_steps)
    dqn = study_dqn(cfg, num_steps, image_only=image_only)
    ds = get_dataset(cfg, store, progress=progress)
    real_frames = real_gelsight()
    real = real_inputs(cfg, real_frames)
    key = _study_key(cfg, dqn, kinds, seeds, ds.checksum(), real.digest)
    plan = _Plan(cfg, ds, real_frames, real, kinds, seeds, num_steps, image_only, progress)
    found = store.cached_json(study_file(image_only, seeds), key, lambda: _compute(plan, dqn))
    return InputStudyResult.from_json(found)


def _compute(plan: _Plan, dqn: DQNConfig) -> dict[str, object]:
    """The study's JSON (:func:`input_study`): the backgrounds checked, the runs, the summary."""
    from tqdm.auto import tqdm

    from sfdqn.experiments.stages import get_split
    from sfdqn.metrics import BAND_CLASSES, band_class

    cfg, ds = plan.cfg, plan.ds
    t0 = time.perf_counter()
    check_backgrounds(cfg, ds)
    check_seconds = time.perf_counter() - t0
    real_rates = plan.real.rates
    raw = get_split(cfg, ds)  # raw images and their backgrounds
    plan = replace(plan, shifted=_shifted_sets(plan, raw))
    runs: dict[str, list[dict[str, Any]]] = {}
    datasets: dict[str, dict[str, str]] = {}
    seconds: dict[str, list[float]] = {}
    total = len(plan.kinds) * len(plan.seeds)
    bar = tqdm(total=total, desc="network inputs", disable=not plan.progress)
    for kind in plan.kinds:
        datasets[kind], runs[kind], seconds[kind] = _kind_runs(plan, kind, raw, bar)
    bar.close()
    counts = np.bincount(band_class(real_rates, cfg.env.reward), minlength=len(BAND_CLASSES))
    shifted = {}
    for shift, (frames, _) in plan.shifted.items():  # the real presses' classes at each level
        found = band_class(frames.contact_rates, cfg.env.reward)
        found = np.bincount(found, minlength=len(BAND_CLASSES))
        shifted[_shift_name(shift)] = dict(zip(BAND_CLASSES, found.tolist(), strict=True))
    return {
        "version": INPUTS_VERSION,
        "model": dqn.network.model,
        "update": dqn.update,
        "num_steps": dqn.num_steps,
        "kinds": list(plan.kinds),
        "seeds": list(plan.seeds),
        "threshold": cfg.env.contact.threshold,
        "runs": runs,
        "summary": {kind: _summary(kind, runs[kind]) for kind in plan.kinds},
        "real_frames": {
            "n": len(real_rates),
            "class_counts": dict(zip(BAND_CLASSES, counts.tolist(), strict=True)),
            "rates": [float(real_rates.min()), float(real_rates.max())],
            "threshold_class_counts": shifted,
            "joints": "D_train mean",
        },
        "backgrounds": {
            "episodes": len(ds.backgrounds),
            "frames": ds.num_frames,
            "checked": "every stored ContactRate is Eq. 1 of its image against its "
            "episode's recorded background",
        },
        "datasets": datasets,
        "cost": {
            "check_seconds": check_seconds,
            "train_seconds": seconds,
            "total_seconds": time.perf_counter() - t0,
        },
        "method": dict(_METHOD),
    }


def _kind_runs(
    plan: _Plan, kind: str, raw: tuple[OfflineDataset, OfflineDataset], bar: Any
) -> tuple[dict[str, str], list[dict[str, Any]], list[float]]:
    """One input's runs, one per seed: its datasets' checksums, the runs, their wall seconds."""
    from sfdqn.experiments.stages import get_split, validation_split
    from sfdqn.inputs import dataset_input

    cfg = plan.cfg
    dqn_kind = study_dqn(cfg, plan.num_steps, image_only=plan.image_only, kind=kind)
    ds_kind = dataset_input(plan.ds, kind, cfg.env.contact.threshold)
    train_ds, test_ds = get_split(cfg, ds_kind)
    fit_ds, val_ds = validation_split(cfg, train_ds)
    checksums = {"train": fit_ds.checksum(), "val": val_ds.checksum(), "test": test_ds.checksum()}
    runs, seconds = [], []
    for seed in plan.seeds:
        bar.set_postfix_str(f"{kind} s{seed}")
        run, train_seconds = _seed_run(plan, dqn_kind, seed, (fit_ds, val_ds, test_ds), raw)
        runs.append(run)
        seconds.append(train_seconds)
        bar.update()
    return checksums, runs, seconds


def _seed_run(
    plan: _Plan,
    dqn_kind: DQNConfig,
    seed: int,
    data: tuple[OfflineDataset, OfflineDataset, OfflineDataset],
    raw: tuple[OfflineDataset, OfflineDataset],
) -> tuple[dict[str, Any], float]:
    """One seed of one input: its run and the wall seconds its training took.

    The run: the final and best weights' precision on D_test and their scores on the real
    presses (:func:`_real_scores`), and the training key.
    """
    from sfdqn.dqn import train
    from sfdqn.experiments.stages import training_key
    from sfdqn.metrics import curve_final

    fit_ds, val_ds, test_ds = data
    t1 = time.perf_counter()
    history = train(
        fit_ds,
        test_ds,
        dqn_kind,
        seed=seed,
        runtime=plan.cfg.runtime,
        dataset_val=val_ds,
        progress=False,
    )
    train_seconds = time.perf_counter() - t1
    steps = np.asarray(history.eval_steps)
    row = int(np.searchsorted(steps, history.best_step))
    run = {
        "seed": seed,
        "final": {  # the book's "final": the mean of the last evaluations
            "precision": float(curve_final(history.precision)),
            "true_precision": _nan_to_none(float(curve_final(history.true_precision))),
            "class_precision": [
                _nan_to_none(float(curve_final(history.class_precision[:, k])))
                for k in range(np.asarray(history.class_precision).shape[1])
            ],
            "last_precision": float(history.precision[-1]),
        },
        "best": {
            "step": int(history.best_step),
            "precision": float(history.best_precision),
            "true_precision": _nan_to_none(float(history.true_precision[row])),
            "val_precision": float(history.val_precision[row]),
            "class_precision": [_nan_to_none(float(p)) for p in history.class_precision[row]],
        },
        "real": _real_scores(plan, dqn_kind, history, raw),
        "boundaries": _boundaries(plan, dqn_kind, history, raw[1]),
        "training_key": training_key(
            dqn_kind, plan.cfg.runtime, seed, fit_ds, test_ds, val_ds, plan.cfg.env.contact
        ),
    }
    return run, train_seconds


def _boundaries(
    plan: _Plan, dqn_kind: DQNConfig, history: TrainHistory, raw_test: OfflineDataset
) -> dict[str, dict[str, float | None]]:
    """The final and the best weights' learned boundaries on D_test's distinct states.

    Each policy's greedy action on every distinct D_test state, read through its own pipeline
    (the raw frame against its episode's background), and the ContactRates where the action's
    class switches from increase to unchanged to decrease
    (:func:`sfdqn.experiments.boundaries.switch_points`), to be read against the band.
    """
    from sfdqn.experiments.boundaries import switch_points
    from sfdqn.experiments.real_frames.sets import subsets_of
    from sfdqn.policy import SFDQNPolicy

    frames = np.unique(raw_test.obs_index)
    images, joints = raw_test.images[frames], raw_test.joints[frames]
    backgrounds = raw_test.frame_backgrounds()[frames]
    rates = raw_test.contact_rates[frames].astype(np.float64)
    subsets = subsets_of(raw_test)
    out = {}
    for weights, state in (("final", history.last_state_dict), ("best", history.best_state_dict)):
        policy = SFDQNPolicy.from_state_dict(
            state, dqn_kind.network, contact_cfg=plan.cfg.env.contact
        )
        found = switch_points(rates, policy.greedy_actions(images, joints, backgrounds), subsets)
        out[weights] = {
            "lower": found.lower,
            "upper": found.upper,
            "agreement": found.agreement,
        }
    return out


def _real_scores(
    plan: _Plan,
    dqn_kind: DQNConfig,
    history: TrainHistory,
    raw: tuple[OfflineDataset, OfflineDataset],
) -> dict[str, dict[str, Any]]:
    """The final and the best weights scored on the real presses and the benchmark's sets.

    Beside each weights' scores, its greedy action on every real press (``actions``) and its
    scores on the real presses with the threshold filter moved by each of
    :data:`~sfdqn.experiments.input_study.config.THRESHOLD_SHIFTS` (:func:`_shifted_scores`).
    """
    from sfdqn.experiments.real_frames import RealBenchmarkConfig, real_frame_benchmark
    from sfdqn.policy import SFDQNPolicy

    contact = plan.cfg.env.contact
    scores = {}
    for weights, state in (("final", history.last_state_dict), ("best", history.best_state_dict)):
        policy = SFDQNPolicy.from_state_dict(state, dqn_kind.network, contact_cfg=contact)
        bench = real_frame_benchmark(
            {"policy": policy},
            raw[0],
            raw[1],
            real=plan.real_frames,
            cfg=RealBenchmarkConfig(contact=contact),
            reward_cfg=plan.cfg.env.reward,
        )
        scores[weights] = _benchmark_scores(bench) | {
            "actions": bench.actions[("policy", "real")].tolist(),
            "thresholds": {
                _shift_name(d): _shifted_scores(plan, dqn_kind, state, raw, d)
                for d in THRESHOLD_SHIFTS
            },
        }
    return scores


def _shift_name(shift: int) -> str:
    """The JSON key of a threshold shift: ``"-1"``, ``"+1"``."""
    return f"{shift:+d}"


def _shifted_sets(
    plan: _Plan, raw: tuple[OfflineDataset, OfflineDataset]
) -> dict[int, tuple[FrameSet, FrameSet]]:
    """The goal's two sets at each threshold of :data:`THRESHOLD_SHIFTS`, made once.

    Each shift's filter moves the whole pipeline: each press's ContactRate (Eq. 1), so its band
    class (the joints are D_train's mean, as the benchmark gives them), and each D_test state's
    ContactRate, so which states match the presses (the benchmark's ``simulated-real`` set read
    at that threshold: :func:`~sfdqn.experiments.real_frames.sets.matched_set`).
    """
    from sfdqn.experiments.real_frames import matched_set, mean_joints, real_set

    contact, joints = plan.cfg.env.contact, mean_joints(raw[0])
    out = {}
    for d in THRESHOLD_SHIFTS:
        moved = replace(contact, threshold=contact.threshold + d)
        real_fs = real_set(plan.real_frames, joints, moved)
        sim_fs = matched_set(raw[1], real_fs.contact_rates, "simulated-real", contact=moved)
        out[d] = (real_fs, sim_fs)
    return out


def _shifted_scores(
    plan: _Plan,
    dqn_kind: DQNConfig,
    state: Any,
    raw: tuple[OfflineDataset, OfflineDataset],
    shift: int,
) -> dict[str, float]:
    """One weights' scores with the threshold filter moved by ``shift``: both halves of the goal.

    On the real presses, the precision and the class-balanced precision; on the D_test states
    matched to them by ContactRate at the moved threshold, the class-balanced precision
    (``simulated_real``), so that the goal's gap can be read at that threshold too.
    """
    from sfdqn.experiments.real_frames.sets import subsets_of
    from sfdqn.policy import SFDQNPolicy

    moved = replace(plan.cfg.env.contact, threshold=plan.cfg.env.contact.threshold + shift)
    policy = SFDQNPolicy.from_state_dict(state, dqn_kind.network, contact_cfg=moved)
    real_fs, sim_fs = plan.shifted[shift]
    subsets, reward = subsets_of(raw[1]), plan.cfg.env.reward
    found = shifted_real_scores(policy, real_fs, subsets, reward)
    sim = shifted_real_scores(policy, sim_fs, subsets, reward)
    return {
        "precision": found.precision,
        "balanced_precision": found.balanced_precision,
        "simulated_real": sim.balanced_precision,
    }


def shifted_real_scores(policy: Any, frames: FrameSet, subsets: Any, reward: Any) -> Any:
    """A policy's Sec. V-B scores on the real presses through its own pipeline's threshold.

    ``frames`` are the presses as states made at the policy's contact config
    (``real_set(real, joints, policy.contact_cfg)``): each press's ContactRate (Eq. 1), so its
    band class and good actions (``subsets``, A_ic, A_dc, A_uc of D_test), at that threshold,
    and the policy makes its input (the mask, the disc) at the same one. With the study's own
    threshold it is the benchmark's ``real`` row; :func:`_shifted_scores` moves it.
    """
    from sfdqn.experiments.real_frames import score_actions

    acts = policy.greedy_actions(frames.images, frames.joints, frames.backgrounds)
    return score_actions(acts, frames.contact_rates, subsets, reward)


def _summary(kind: str, mine: list[dict[str, Any]]) -> dict[str, Any]:
    """One input's summary over its seeds: each score's mean with its 95 % bootstrap interval."""

    def real(pick: Any, label: str) -> dict[str, Any]:
        """Per weights, the precision and class-balanced precision of ``pick(run, weights)``."""
        return {
            w: {
                m: _interval([pick(r, w)[m] for r in mine], f"{label}/{w}/{m}")
                for m in ("precision", "balanced_precision")
            }
            for w in _WEIGHTS
        }

    return {
        "sim": {
            w: {
                m: _interval([r[w][m] for r in mine], f"{kind}/sim/{w}/{m}")
                for m in ("precision", "true_precision")
            }
            for w in _WEIGHTS
        },
        "real": real(lambda r, w: r["real"][w], f"{kind}/real"),
        "sets": {
            name: real(lambda r, w, name=name: r["real"][w]["sets"][name], f"{kind}/{name}")
            for name in BENCHMARK_SETS
        },
        "thresholds": {
            shift: real(
                lambda r, w, shift=shift: r["real"][w]["thresholds"][shift],
                f"{kind}/threshold{shift}",
            )
            for shift in map(_shift_name, THRESHOLD_SHIFTS)
        },
    }


_WEIGHTS = ("final", "best")
"""The weights every run is scored with: its last, and the best on D_val."""


def _benchmark_scores(bench: Any) -> dict[str, Any]:
    """One policy's scores from its benchmark: the real presses' in full, each set's summary."""
    from sfdqn.actions import NUM_ACTIONS
    from sfdqn.metrics import BAND_CLASSES

    table = bench.table[bench.table["policy"] == "policy"].set_index("set")
    real = table.loc["real"]
    return {
        "precision": float(real["precision"]),
        "balanced_precision": float(real["balanced_precision"]),
        "class_precision": [_nan_to_none(float(real[f"precision_{c}"])) for c in BAND_CLASSES],
        "action_counts": [int(real[f"a{a}"]) for a in range(NUM_ACTIONS)],
        "sets": {
            name: {
                "precision": float(table.loc[name, "precision"]),
                "balanced_precision": float(table.loc[name, "balanced_precision"]),
            }
            for name in BENCHMARK_SETS
        },
    }


def _study_key(
    cfg: ReproduceConfig,
    dqn: DQNConfig,
    kinds: Sequence[str],
    seeds: Sequence[int],
    dataset_checksum: str,
    real_digest: str,
) -> str:
    """What ``inputs.json`` must have been made from to be read (see :func:`input_study`)."""
    from sfdqn.engines import engine_version, resolve_engine
    from sfdqn.experiments.store import fingerprint
    from sfdqn.networks import conv_specs

    engine = resolve_engine(dqn.update, cfg.runtime, "cpu", dqn.network.model)
    return fingerprint(
        {
            "version": INPUTS_VERSION,
            "kinds": list(kinds),
            "seeds": list(seeds),
            "dqn": dqn.to_dict(),
            "runtime": cfg.runtime.to_dict(),
            "engine": engine_version(engine, dqn.double_q),
            "convs": [asdict(spec) for spec in conv_specs(dqn.network.model)],
            "dataset": dataset_checksum,
            "env": asdict(cfg.env),
            "split": asdict(cfg.dataset),
            "data_seed": cfg.data_seed,
            "real": real_digest,
        }
    )


def stored_input_study(
    cfg: ReproduceConfig,
    store: Store,
    *,
    kinds: Sequence[str] = INPUT_KINDS,
    seeds: Sequence[int] = DEFAULT_SEEDS,
    num_steps: int | None = None,
    image_only: bool = False,
) -> InputStudyResult | None:
    """:func:`input_study`'s stored result for these arguments, typed, or None: never trains.

    For a chapter that shows the study when it has run (``sfdqn input-study``) and says so
    when it has not. None also when the store holds no dataset of ``cfg`` yet, or a result
    made from other data, code or arguments.
    """
    from sfdqn.dataset import OfflineDataset

    kinds, seeds = check_args(kinds, seeds, num_steps)
    name = study_file(image_only, seeds)
    if not store.path(name).is_file() or not store.path("dataset.npz").is_file():
        return None
    try:
        checksum = OfflineDataset.load(store.path("dataset.npz")).checksum()
    except (OSError, ValueError):
        return None
    real = real_inputs(cfg).digest
    dqn = study_dqn(cfg, num_steps, image_only=image_only)
    found = store.stored_json(name, _study_key(cfg, dqn, kinds, seeds, checksum, real))
    return None if found is None else InputStudyResult.from_json(found)


_METHOD = {
    "inputs": (
        "raw: the 64x48 grayscale image I; difference: |I - B| with B the episode's stored "
        "no-contact image (the background of Eq. 1); mask: 255 where |I - B| > threshold, else "
        "0 (the threshold filter of Sec. III-A, binarised); centred_mask: the mask moved so its "
        "centroid lies on the image centre; disc: as many pixels as the mask, the nearest to "
        "the centre (its area, ContactRate, as an image). The network's own input scaling "
        "(centring and gain from D_train) applies to each."
    ),
    "backgrounds": (
        "each episode's stored no-contact image, recorded by the collection (the dataset's "
        "backgrounds), checked by Eq. 1 against every stored ContactRate."
    ),
    "training": (
        "the first model of the preset, cfg.dqn with network.image_input set to the kind (M "
        "overridable), cfg.runtime, per seed; fitted "
        "on D_train less D_val, best weights chosen on D_val's paper precision, reported on "
        "D_test's distinct states (paper and true precision, Sec. V-B)."
    ),
    "real": (
        "the 48 real taxim ball presses, preprocessed (Sec. III-A), given to the trained "
        "SFDQNPolicy with the real no-contact image as its background (the policy makes its "
        "input from them), with the D_train mean joints; each judged by the "
        "paper's rule from its own ContactRate: precision and class-balanced precision (the "
        "mean of the non-empty classes' precisions); beside them, as "
        "sfdqn.experiments.real_frames.real_frame_benchmark scores them, the semi-real set "
        "B + alpha (I - B) and the D_test states of the nearest ContactRate to the semi-real "
        "(simulated) and to the real states (simulated-real), each state with its own "
        "background."
    ),
    "thresholds": (
        "each weights' scores on the real presses again with the threshold filter of Sec. "
        "III-A one grey level lower and one higher (THRESHOLD_SHIFTS): each press's ContactRate, "
        "band class and good actions at that level, and the policy's input made at it."
    ),
    "intervals": (
        "mean over seeds with a 95 % percentile bootstrap interval over seeds "
        "(sfdqn.metrics.bootstrap_interval, a generator named by kind, set, weights and metric)."
    ),
}


# ------------------------------------------------------------------- where the contacts lie
