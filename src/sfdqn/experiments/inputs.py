r"""Which image should the network read: raw, subtracted or thresholded? Sec. III-A, III-D.

Sec. III-D feeds SFDQN "the preprocessed image"; Sec. III-A's pipeline has three candidates
(:data:`sfdqn.inputs.INPUT_KINDS`): the raw 64x48 grayscale image ``I``, the subtraction image
``|I - B|`` against the stored no-contact image ``B``, and the threshold filter's mask
``255 * (|I - B| > threshold)`` (:func:`sfdqn.inputs.network_input`); two more are choices for a
real sensor, the mask centred on its contact and the mask's area drawn as a disc. This module
trains the first model of the preset (the 2-conv ``shallow`` of Fig. 5, Algorithm 2 with
``cfg.dqn``) on each and asks two questions:

* **simulation** -- the paper precision (Sec. V-B) and the true precision on D_test, of the final
  weights and of the best ones (chosen on D_val), with a 95 % bootstrap interval over seeds
  (:func:`sfdqn.metrics.bootstrap_interval`);
* **real frames** -- the same policies on the 48 real GelSight ball presses shipped by ``taxim``
  (:func:`sfdqn.data.real_gelsight`), scored as :mod:`sfdqn.experiments.real_frames` scores them:
  each press judged by the paper's rule from its own ContactRate (Eq. 1, against the real
  no-contact frame), precision and class-balanced precision; the presses go to the trained
  :class:`~sfdqn.policy.SFDQNPolicy` with the real no-contact image as its background, so they
  pass through the policy's own :func:`~sfdqn.inputs.network_input`, and carry the D_train mean
  joints (:func:`sfdqn.experiments.real_frames.mean_joints`).

The backgrounds. The simulator draws each episode's camera at reset and stores its no-contact
image as the background of Eq. 1 (``SurfaceFollowEnv.background_image``); the collection
records it per episode in the dataset (``OfflineDataset.backgrounds``), and each kind is the
network whose config names it (``NetworkConfig.image_input``) trained on
:func:`sfdqn.inputs.dataset_input` of the dataset. :func:`check_backgrounds` checks that every
stored ContactRate is Eq. 1 of its image against its episode's recorded background; the
independent :func:`episode_backgrounds` recovers the backgrounds by collecting Algorithm 1
again (:func:`sfdqn.experiments.ceiling.recollect`), and the tests check that both agree.

``raw`` is the book's input: with the preset's M its runs are the learning-curve runs of
:mod:`sfdqn.experiments.learning_curves` (same data, config, runtime and seeds, so the same
training key, ``runs[kind][i]["training_key"]``), a check of the study.

Run it with ``sfdqn input-study --preset companion [--steps M] [--seeds 0 1 2]``
(:class:`InputStudyConfig`: every flag).
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from sfdqn.inputs import INPUT_KINDS, InputKind

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.dqn import DQNConfig
    from sfdqn.experiments.store import Store
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "BENCHMARK_SETS",
    "DEFAULT_SEEDS",
    "INPUTS_VERSION",
    "SENSORS",
    "STUDY_FILE",
    "InputStudyConfig",
    "check_backgrounds",
    "contact_centroids",
    "episode_backgrounds",
    "format_table",
    "frame_episodes",
    "input_study",
    "real_inputs",
    "sensor_variant",
    "stored_input_study",
    "stored_raw_runs",
    "study_dqn",
    "study_file",
    "with_network_input",
]

STUDY_FILE = "inputs.json"
"""The study's file in the store (beside the sweeps, outside ``results.json``'s key)."""

INPUTS_VERSION: int = 3
"""Part of the key of ``inputs.json``; bump it when the study's arithmetic or output changes.
2: each kind trains a network whose config names it (``NetworkConfig.image_input``), on the
dataset's recorded backgrounds; the real presses go through the policy's own pipeline.
3: "final" precision is the book's (:func:`sfdqn.metrics.curve_final`, the mean of the last
evaluations), as the learning curves and the map read it; the last evaluation is kept as
``last_precision``."""


# ---------------------------------------------------------------------- backgrounds
def frame_episodes(ds: OfflineDataset) -> NDArray[np.int64]:
    """The episode id of each frame of ``ds``, (F,): :meth:`OfflineDataset.frame_episodes`."""
    return ds.frame_episodes()


def episode_backgrounds(
    cfg: ReproduceConfig, ds: OfflineDataset, *, progress: bool = False
) -> NDArray[np.uint8]:
    """The background of Eq. 1 of each episode of ``ds``, (E, 48, 64) uint8, by episode id.

    Collects Algorithm 1 again (:func:`sfdqn.experiments.ceiling.recollect`: the dataset's seed
    and size, ``cfg.env``, the probes off) with an ``on_frame`` hook that keeps the
    environment's stored no-contact image (``env.get_state().world.camera.background``) of every
    frame. Then checks that

    * the new collection equals ``ds`` in every array but the probes, byte for byte;
    * each episode's frames share one background and no two episodes share one (each reset
      draws a new camera);
    * every stored ContactRate is Eq. 1 (:func:`sfdqn.contact.contact_rate`) of its stored image
      against its episode's background, exactly (as float32, as stored);
    * where ``ds`` recorded backgrounds (``ds.backgrounds``), they are these.

    Raises:
        ValueError: ``ds`` was not collected with the default collection settings, or its
            episode ids are not 0..E-1.
        RuntimeError: One of the checks above fails.
    """
    from sfdqn.contact import contact_rate
    from sfdqn.experiments.ceiling import recollect

    num_episodes = int(ds.episode.max()) + 1
    if not np.array_equal(np.unique(ds.episode), np.arange(num_episodes)):
        raise ValueError("the dataset's episode ids are not 0..E-1")
    seen: list[Any] = []  # the distinct Background objects, in the order the frames met them
    which = np.full(ds.num_frames, -1, dtype=np.int64)

    def keep(frame: int, env: Any) -> None:
        background = env.get_state().world.camera.background
        if not seen or seen[-1] is not background:
            seen.append(background)
        if 0 <= frame < len(which):
            which[frame] = len(seen) - 1

    recollect(cfg, ds, keep, progress=progress)  # checks the arrays against ds's
    if np.any(which < 0):
        raise RuntimeError("some frames were not re-collected")
    episode_of = frame_episodes(ds)
    pick = np.full(num_episodes, -1, dtype=np.int64)
    pick[episode_of] = which
    if not np.array_equal(pick[episode_of], which):
        raise RuntimeError("the frames of one episode were recorded under different backgrounds")
    if len(np.unique(pick)) != num_episodes:
        raise RuntimeError("two episodes were recorded under the same background")
    backgrounds = np.stack([seen[int(k)].image for k in pick]).astype(np.uint8)
    for e in range(num_episodes):
        frames = np.flatnonzero(episode_of == e)
        rates = np.asarray(
            contact_rate(ds.images[frames], backgrounds[e], cfg.env.contact), dtype=np.float64
        )
        if not np.array_equal(rates.astype(np.float32), ds.contact_rates[frames]):
            raise RuntimeError(
                f"episode {e}: ContactRate (Eq. 1) of the stored images against the recovered "
                "background differs from the stored ContactRate"
            )
    if ds.backgrounds is not None and not np.array_equal(ds.backgrounds, backgrounds):
        raise RuntimeError("the backgrounds the dataset recorded differ from the re-collected ones")
    backgrounds.setflags(write=False)
    return backgrounds


def check_backgrounds(cfg: ReproduceConfig, ds: OfflineDataset) -> None:
    """Every stored ContactRate of ``ds`` is Eq. 1 of its image against its episode's background.

    Exactly, as float32 (as stored), at ``cfg.env.contact``'s threshold.

    Raises:
        ValueError: ``ds`` has no backgrounds.
        RuntimeError: A ContactRate differs; the message names the first episode.
    """
    from sfdqn.contact import contact_rate

    if ds.backgrounds is None:
        raise ValueError("the dataset has no backgrounds: collect it with sfdqn.behaviour.collect")
    episode_of = ds.frame_episodes()
    for e in np.unique(episode_of):
        frames = np.flatnonzero(episode_of == e)
        rates = np.asarray(
            contact_rate(ds.images[frames], ds.backgrounds[e], cfg.env.contact),
            dtype=np.float64,
        )
        if not np.array_equal(rates.astype(np.float32), ds.contact_rates[frames]):
            raise RuntimeError(
                f"episode {int(e)}: ContactRate (Eq. 1) of the stored images against the "
                "recorded background differs from the stored ContactRate"
            )


def with_network_input(
    ds: OfflineDataset, backgrounds: NDArray[np.uint8], kind: str, threshold: int
) -> OfflineDataset:
    """``ds`` with each image replaced by :func:`~sfdqn.inputs.network_input` of its episode.

    Args:
        ds: A dataset or a subset of one (a subset keeps the episode ids of its units).
        backgrounds: (E, 48, 64) uint8, the background of each episode id
            (:func:`episode_backgrounds`).
        kind: One of :data:`~sfdqn.inputs.INPUT_KINDS`.
        threshold: The threshold filter's grey levels (``ContactConfig.threshold``).

    Returns:
        A new dataset: the same arrays, but ``images``; these ``backgrounds``; the meta names
        ``kind`` (:func:`sfdqn.inputs.dataset_input`).
    """
    from sfdqn.dataset import OfflineDataset
    from sfdqn.inputs import dataset_input

    if not isinstance(backgrounds, np.ndarray) or backgrounds.ndim != 3:
        raise ValueError("backgrounds must be an (E, 48, 64) array, one image per episode")
    episode_of = frame_episodes(ds)
    if int(episode_of.max()) >= len(backgrounds):
        raise ValueError(
            f"the dataset has episode {int(episode_of.max())}, backgrounds only "
            f"{len(backgrounds)} episodes"
        )
    with_backgrounds = OfflineDataset(**ds.arrays(), meta=dict(ds.meta), backgrounds=backgrounds)
    return dataset_input(with_backgrounds, kind, threshold)


def real_inputs(cfg: ReproduceConfig, real: Any = None) -> dict[str, Any]:
    """The 48 real ball presses through Sec. III-A's pipeline, with their ContactRate (Eq. 1).

    Returns ``images`` (48, 48, 64), the preprocessed ``background`` (48, 64), ``rates`` (48,)
    against it at ``cfg.env.contact``'s threshold, and ``digest``, a SHA-256 of the raw frames.
    """
    from sfdqn.contact import Background, preprocess

    if real is None:
        from sfdqn.data import real_gelsight

        real = real_gelsight()
    contact = cfg.env.contact
    background = Background.from_frame(real.background, contact)
    images = preprocess(real.frames, contact)
    digest = hashlib.sha256(real.background.tobytes())
    digest.update(real.frames.tobytes())
    return {
        "images": images,
        "background": np.asarray(background.image),
        "rates": np.asarray(background.contact_rate(images), dtype=np.float64),
        "digest": digest.hexdigest()[:32],
    }


# ---------------------------------------------------------------------------- study
def study_dqn(
    cfg: ReproduceConfig,
    num_steps: int | None = None,
    *,
    image_only: bool = False,
    kind: str | None = None,
) -> DQNConfig:
    """``cfg.dqn`` for the first model of ``cfg.models``, with M = ``num_steps`` when given.

    With ``image_only``, the network without its joint input (``joint_units = 0``); with
    ``kind``, the network that reads that image (``NetworkConfig.image_input``).
    """
    network = replace(cfg.dqn.network, model=cfg.models[0])
    if kind is not None:
        network = replace(network, image_input=kind)
    if image_only:
        network = replace(network, joint_units=0)
    dqn = replace(cfg.dqn, network=network)
    return dqn if num_steps is None else replace(dqn, num_steps=int(num_steps))


DEFAULT_SEEDS: tuple[int, ...] = (0, 1, 2)
"""The study's training seeds unless told otherwise (chapter 8's table)."""


def study_file(image_only: bool = False, seeds: Sequence[int] = DEFAULT_SEEDS) -> str:
    """The study's file in the store: :data:`STUDY_FILE` or its image-only variant's.

    Seeds other than :data:`DEFAULT_SEEDS` get a file of their own (``inputs-seeds-0-9.json``
    for seeds 0 to 9), so a longer study does not replace chapter 8's table.
    """
    name = STUDY_FILE.replace(".json", "-image-only.json") if image_only else STUDY_FILE
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise ValueError("seeds is empty: a study needs at least one training seed")
    if seeds == DEFAULT_SEEDS:
        return name
    if seeds == tuple(range(seeds[0], seeds[0] + len(seeds))):
        tag = f"{seeds[0]}-{seeds[-1]}"
    else:
        tag = "-".join(str(s) for s in seeds)
    return name.replace(".json", f"-seeds-{tag}.json")


def _check_args(kinds: Any, seeds: Any, num_steps: Any) -> tuple[tuple[str, ...], tuple[int, ...]]:
    if isinstance(kinds, str) or not isinstance(kinds, Sequence) or len(kinds) == 0:
        raise TypeError(f"kinds must be a non-empty sequence of {INPUT_KINDS}, got {kinds!r}")
    unknown = [k for k in kinds if k not in INPUT_KINDS]
    if unknown:
        raise ValueError(f"unknown network input(s) {unknown}: choose from {INPUT_KINDS}")
    if len(set(kinds)) != len(kinds):
        raise ValueError(f"kinds must be distinct, got {list(kinds)}")
    if isinstance(seeds, str) or not isinstance(seeds, Sequence) or len(seeds) == 0:
        raise TypeError(f"seeds must be a non-empty sequence of integers, got {seeds!r}")
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 0:
            raise ValueError(f"seeds must be non-negative integers, got {s!r}")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct, got {list(seeds)}")
    if num_steps is not None and (
        isinstance(num_steps, bool) or not isinstance(num_steps, int | np.integer) or num_steps < 1
    ):
        raise ValueError(f"num_steps must be a positive integer or None, got {num_steps!r}")
    return tuple(str(k) for k in kinds), tuple(int(s) for s in seeds)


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


def input_study(
    cfg: ReproduceConfig,
    store: Store,
    *,
    kinds: Sequence[str] = INPUT_KINDS,
    seeds: Sequence[int] = DEFAULT_SEEDS,
    num_steps: int | None = None,
    image_only: bool = False,
    progress: bool = False,
) -> dict[str, Any]:
    """Train the first model on each network input; score it in simulation and on real frames.

    For each kind of :data:`~sfdqn.inputs.INPUT_KINDS` in ``kinds``: the dataset
    (:func:`~sfdqn.experiments.store.get_dataset`) with every image replaced by
    :func:`~sfdqn.inputs.network_input` against its episode's background
    (:func:`episode_backgrounds`, :func:`with_network_input`), split as the book splits it
    (:func:`~sfdqn.experiments.store.get_split`, then
    :func:`~sfdqn.experiments.store.validation_split`: the split depends on the episodes only, so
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
        JSON-able dict: ``runs[kind]`` (per seed: final and best paper, true and per-class
        precision on D_test, best step, the scores on the real presses, the training key),
        ``summary[kind]`` (the mean over seeds of each with its 95 % bootstrap interval: ``sim``
        and ``real``, each ``final`` and ``best``), the real presses' class counts and
        ContactRate range, the backgrounds' counts, the datasets' checksums, ``cost`` (wall
        seconds: the only entries that vary between identical calls) and the method in words.
        Cached as ``inputs.json`` while its key holds: :data:`INPUTS_VERSION`, the kinds, the
        seeds, the DQN config, the runtime and the engine it resolves to, the conv layers, the
        dataset's checksum, the world, the split, and a digest of the real frames.
    """
    from tqdm.auto import tqdm

    from sfdqn.data import real_gelsight
    from sfdqn.dqn import train
    from sfdqn.experiments.real_frames import RealBenchmarkConfig, real_frame_benchmark
    from sfdqn.experiments.stages import get_dataset, get_split, training_key, validation_split
    from sfdqn.experiments.store import Store
    from sfdqn.metrics import BAND_CLASSES, band_class, curve_final
    from sfdqn.policy import SFDQNPolicy
    from sfdqn.presets import ReproduceConfig

    if not isinstance(cfg, ReproduceConfig):
        raise TypeError(f"cfg must be a ReproduceConfig, got {type(cfg).__name__}")
    if not isinstance(store, Store):
        raise TypeError(f"store must be a Store, got {type(store).__name__}")
    kinds, seeds = _check_args(kinds, seeds, num_steps)
    dqn = study_dqn(cfg, num_steps, image_only=image_only)
    ds = get_dataset(cfg, store, progress=progress)
    real_frames = real_gelsight()
    real = real_inputs(cfg, real_frames)
    key = _study_key(cfg, dqn, kinds, seeds, ds.checksum(), real["digest"])

    def compute() -> dict[str, Any]:
        from sfdqn.inputs import dataset_input

        t0 = time.perf_counter()
        check_backgrounds(cfg, ds)
        check_seconds = time.perf_counter() - t0
        threshold = cfg.env.contact.threshold
        reward_cfg = cfg.env.reward
        real_rates = real["rates"]
        raw_train, raw_test = get_split(cfg, ds)  # raw images and their backgrounds
        bench_cfg = RealBenchmarkConfig(contact=cfg.env.contact)
        runs: dict[str, list[dict[str, Any]]] = {}
        datasets: dict[str, dict[str, str]] = {}
        seconds: dict[str, list[float]] = {}
        bar = tqdm(total=len(kinds) * len(seeds), desc="network inputs", disable=not progress)
        for kind in kinds:
            dqn_kind = study_dqn(cfg, num_steps, image_only=image_only, kind=kind)
            ds_kind = dataset_input(ds, kind, threshold)
            train_ds, test_ds = get_split(cfg, ds_kind)
            fit_ds, val_ds = validation_split(cfg, train_ds)
            datasets[kind] = {
                "train": fit_ds.checksum(),
                "val": val_ds.checksum(),
                "test": test_ds.checksum(),
            }
            runs[kind], seconds[kind] = [], []
            for seed in seeds:
                bar.set_postfix_str(f"{kind} s{seed}")
                t1 = time.perf_counter()
                history = train(
                    fit_ds,
                    test_ds,
                    dqn_kind,
                    seed=seed,
                    runtime=cfg.runtime,
                    dataset_val=val_ds,
                    progress=False,
                )
                seconds[kind].append(time.perf_counter() - t1)
                steps = np.asarray(history.eval_steps)
                row = int(np.searchsorted(steps, history.best_step))
                real_scores = {}
                for weights, state in (
                    ("final", history.last_state_dict),
                    ("best", history.best_state_dict),
                ):
                    policy = SFDQNPolicy.from_state_dict(
                        state, dqn_kind.network, contact_cfg=cfg.env.contact
                    )
                    real_scores[weights] = _benchmark_scores(
                        real_frame_benchmark(
                            {"policy": policy},
                            raw_train,
                            raw_test,
                            real=real_frames,
                            cfg=bench_cfg,
                            reward_cfg=reward_cfg,
                        )
                    )
                runs[kind].append(
                    {
                        "seed": seed,
                        "final": {  # the book's "final": the mean of the last evaluations
                            "precision": float(curve_final(history.precision)),
                            "true_precision": _nan_to_none(
                                float(curve_final(history.true_precision))
                            ),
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
                            "class_precision": [
                                _nan_to_none(float(p)) for p in history.class_precision[row]
                            ],
                        },
                        "real": real_scores,
                        "training_key": training_key(
                            dqn_kind, cfg.runtime, seed, fit_ds, test_ds, val_ds
                        ),
                    }
                )
                bar.update()
        bar.close()
        summary = {}
        for kind in kinds:
            mine = runs[kind]
            summary[kind] = {
                "sim": {
                    w: {
                        m: _interval([r[w][m] for r in mine], f"{kind}/sim/{w}/{m}")
                        for m in ("precision", "true_precision")
                    }
                    for w in ("final", "best")
                },
                "real": {
                    w: {
                        m: _interval([r["real"][w][m] for r in mine], f"{kind}/real/{w}/{m}")
                        for m in ("precision", "balanced_precision")
                    }
                    for w in ("final", "best")
                },
                "sets": {
                    name: {
                        w: {
                            m: _interval(
                                [r["real"][w]["sets"][name][m] for r in mine],
                                f"{kind}/{name}/{w}/{m}",
                            )
                            for m in ("precision", "balanced_precision")
                        }
                        for w in ("final", "best")
                    }
                    for name in BENCHMARK_SETS
                },
            }
        counts = np.bincount(band_class(real_rates, reward_cfg), minlength=len(BAND_CLASSES))
        return {
            "version": INPUTS_VERSION,
            "model": dqn.network.model,
            "update": dqn.update,
            "num_steps": dqn.num_steps,
            "kinds": list(kinds),
            "seeds": list(seeds),
            "threshold": threshold,
            "runs": runs,
            "summary": summary,
            "real_frames": {
                "n": len(real_rates),
                "class_counts": dict(zip(BAND_CLASSES, counts.tolist(), strict=True)),
                "rates": [float(real_rates.min()), float(real_rates.max())],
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

    return store.cached_json(study_file(image_only, seeds), key, compute)


BENCHMARK_SETS: tuple[str, ...] = ("real", "semi-real", "simulated", "simulated-real")
"""The sets of :func:`sfdqn.experiments.real_frames.real_frame_benchmark` the study keeps."""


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
) -> dict[str, Any] | None:
    """:func:`input_study`'s stored result for these arguments, or None: never trains.

    For a chapter that shows the study when it has run (``sfdqn input-study``) and says so
    when it has not. None also when the store holds no dataset of ``cfg`` yet, or a result
    made from other data, code or arguments.
    """
    from sfdqn.dataset import OfflineDataset

    kinds, seeds = _check_args(kinds, seeds, num_steps)
    name = study_file(image_only, seeds)
    if not store.path(name).is_file() or not store.path("dataset.npz").is_file():
        return None
    try:
        checksum = OfflineDataset.load(store.path("dataset.npz")).checksum()
    except (OSError, ValueError):
        return None
    real = real_inputs(cfg)["digest"]
    dqn = study_dqn(cfg, num_steps, image_only=image_only)
    return store.stored_json(name, _study_key(cfg, dqn, kinds, seeds, checksum, real))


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
    "intervals": (
        "mean over seeds with a 95 % percentile bootstrap interval over seeds "
        "(sfdqn.metrics.bootstrap_interval, a generator named by kind, set, weights and metric)."
    ),
}


# ------------------------------------------------------------------- where the contacts lie
def contact_centroids(
    cfg: ReproduceConfig, ds: OfflineDataset, real: Any = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Where the contacts lie: the centroid (row, column) of each mask, real and simulated.

    Real: the 48 real presses' masks against the real no-contact image (:func:`real_inputs`);
    simulated: every frame of ``ds`` whose ContactRate lies within half the band's width of the
    band (the states the real presses resemble), against its episode's background. Rows of the
    48 x 64 image; frames without a changed pixel are left out.

    Returns:
        ``(real, simulated)``, arrays of shape (n, 2) and (m, 2).
    """
    from sfdqn.inputs import network_input

    threshold, band = cfg.env.contact.threshold, cfg.env.reward
    found = real_inputs(cfg, real)
    margin = (band.cr_max - band.cr_min) / 2.0
    near = (ds.contact_rates >= band.cr_min - margin) & (ds.contact_rates <= band.cr_max + margin)
    frames = np.flatnonzero(near)
    sim = network_input(ds.images[frames], ds.frame_backgrounds()[frames], "mask", threshold)
    real_masks = network_input(found["images"], found["background"], "mask", threshold)

    def centroids(masks: NDArray[np.uint8]) -> NDArray[np.float64]:
        out = []
        for m in masks:
            rows, cols = np.nonzero(m)
            if len(rows):
                out.append((rows.mean(), cols.mean()))
        return np.asarray(out, dtype=np.float64).reshape(-1, 2)

    return centroids(real_masks), centroids(sim)


# ------------------------------------------------------------------------- the sensor
SENSORS: tuple[str, ...] = ("default", "randomized")
"""The simulated sensors the study can collect with: the preset's, or
:meth:`sfdqn.sim.gelsight.GelSightConfig.randomized` (each episode's camera drawn from a
shifted, re-lit real background with scaled noise)."""


def sensor_variant(cfg: ReproduceConfig, store: Store, sensor: str) -> tuple[Any, Any]:
    """``cfg`` and ``store`` for a simulated sensor of :data:`SENSORS`.

    ``default`` returns them as they are; ``randomized`` sets ``cfg.env.gelsight`` to
    :meth:`~sfdqn.sim.gelsight.GelSightConfig.randomized` (keeping the preset's noise bank) and
    puts its dataset and results in the store's ``sensor-randomized`` folder, beside the
    preset's own.
    """
    from sfdqn.experiments.store import Store
    from sfdqn.sim.gelsight import GelSightConfig

    if sensor not in SENSORS:
        raise ValueError(f"unknown sensor {sensor!r}: choose one of {SENSORS}")
    if sensor == "default":
        return cfg, store
    bank = cfg.env.gelsight.noise_bank_size
    env = replace(cfg.env, gelsight=GelSightConfig.randomized(noise_bank_size=bank))
    return replace(cfg, env=env), Store(store.root / f"sensor-{sensor}")


# ------------------------------------------------------------------------------ CLI
def _fmt(iv: dict[str, Any], with_interval: bool = True) -> str:
    if iv["estimate"] is None:
        return "-"
    text = f"{iv['estimate']:.3f}"
    if with_interval and iv["low"] is not None:
        text += f" [{iv['low']:.3f}, {iv['high']:.3f}]"
    return text


def format_table(result: dict[str, Any]) -> str:
    """The study's plain-text table: one row per input kind (means over seeds, 95 % intervals)."""
    header = (
        "kind",
        "sim final precision",
        "sim best precision",
        "real precision (final)",
        "real balanced (final)",
        "real precision (best)",
        "real balanced (best)",
    )
    rows = [header]
    for kind in result["kinds"]:
        s = result["summary"][kind]
        rows.append(
            (
                kind,
                _fmt(s["sim"]["final"]["precision"]),
                _fmt(s["sim"]["best"]["precision"]),
                _fmt(s["real"]["final"]["precision"]),
                _fmt(s["real"]["final"]["balanced_precision"]),
                _fmt(s["real"]["best"]["precision"]),
                _fmt(s["real"]["best"]["balanced_precision"]),
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def stored_raw_runs(store: Store, result: dict[str, Any]) -> list[tuple[int, float, float]]:
    """``(seed, final precision here, final precision stored)`` of the raw runs the store holds.

    A raw run of :func:`input_study` at the preset's M has the training key of the book's
    learning-curve run of the same seed (``train/<model>-<update>-s<seed>``); where that run is
    stored, its final paper precision should be this study's, to the bit.
    """
    from sfdqn.experiments.store import load_record
    from sfdqn.metrics import curve_final

    out = []
    for run in result["runs"].get("raw", []):
        name = f"train/{result['model']}-{result['update']}-s{run['seed']}"
        rec = load_record(store, name, run["training_key"])
        if rec is not None:
            out.append(
                (
                    run["seed"],
                    run["final"]["precision"],
                    float(curve_final(rec.curves["precision"])),
                )
            )
    return out


@dataclass(frozen=True)
class InputStudyConfig:
    """The arguments of :func:`input_study` that ``sfdqn input-study`` takes as flags.

    The command runs :func:`input_study` with them on the preset's config and store (the store's
    ``sensor-randomized`` folder for ``sensor = "randomized"``, :func:`sensor_variant`).

    Attributes:
        steps: M of every run (default: the preset's dqn.num_steps).
        seeds: Training seeds, distinct and non-negative; seeds other than 0 1 2 write a file
            of their own (inputs-seeds-0-9.json for 0 to 9).
        kinds: The network inputs to compare, distinct (Sec. III-A): the raw image I,
            the difference |I - B|, the threshold mask, the mask centred on its contact, or its
            area drawn as a disc.
        image_only: Train the image-only network (joint_units = 0: the joints are ignored)
            instead of Fig. 5's; its own file (inputs-image-only.json).
        sensor: The simulated sensor to collect with: default, the preset's; randomized, each
            episode's camera drawn from a shifted, re-lit real background, its dataset and
            results in the results folder's sensor-randomized/.
    """

    steps: int | None = None
    seeds: tuple[int, ...] = DEFAULT_SEEDS
    kinds: tuple[InputKind, ...] = INPUT_KINDS  # type: ignore[assignment]
    image_only: bool = False
    sensor: Literal["default", "randomized"] = "default"

    def __post_init__(self) -> None:
        steps = self.steps
        if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int)):
            raise TypeError(f"steps must be an int or None, got {steps!r}")
        if steps is not None and steps < 1:
            raise ValueError(f"steps must be a positive integer (M), got {steps}")
        kinds, seeds = _check_args(self.kinds, self.seeds, steps)
        if self.sensor not in SENSORS:
            raise ValueError(f"unknown sensor {self.sensor!r}: choose one of {SENSORS}")
        if not isinstance(self.image_only, bool):
            raise TypeError(f"image_only must be a bool, got {self.image_only!r}")
        object.__setattr__(self, "kinds", kinds)
        object.__setattr__(self, "seeds", seeds)
