"""Every number and figure of the book, from one entry point. Chapters 4-8 and ``sfdqn reproduce``.

Each stage (the dataset, each training run, the closed-loop tests, the ablations) writes its
result under ``data/<preset>/`` with a fingerprint of the configuration that made it. A stage
whose file exists, loads cleanly and carries the same fingerprint is reused; anything else is
recomputed. Training runs also checkpoint as they go, so a killed ``sfdqn reproduce`` resumes
where it stopped and ends where an uninterrupted run ends. The notebooks call the same functions,
so the book and the CLI agree.

Files are written atomically (a temporary file, then a rename) and read without executing code
(``numpy.load(allow_pickle=False)``, ``torch.load(weights_only=True)``, JSON).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from sfdqn.dataset import DatasetConfig, OfflineDataset
from sfdqn.dqn import DQNConfig, TrainHistory
from sfdqn.env import EnvConfig
from sfdqn.evaluate import ClosedLoopConfig
from sfdqn.fileio import atomic_write

__all__ = [
    "PRESETS",
    "ReproduceConfig",
    "Store",
    "TrainRecord",
    "background_shift_study",
    "band_class_probe",
    "closed_loop_study",
    "data_root",
    "fingerprint",
    "get_dataset",
    "get_split",
    "get_training",
    "learning_curves",
    "network_ablation",
    "offline_alternatives",
    "policy_precision",
    "reference_precisions",
    "reproduce",
    "slope_response",
    "speed_limit_study",
    "threshold_delta_ablation",
    "train_many",
]

PRESETS: tuple[str, ...] = ("paper", "smoke")


def data_root() -> Path:
    """Where results go: ``$SFDQN_DATA_DIR``, else this checkout's ``data/``, else ``./data``."""
    env = os.environ.get("SFDQN_DATA_DIR")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    checkout = here.parents[2]
    if (checkout / "pyproject.toml").is_file() and (checkout / "src" / "sfdqn").is_dir():
        return checkout / "data"
    return Path.cwd() / "data"


def fingerprint(obj: Any) -> str:
    """A short SHA-256 of a JSON-able description of a stage's inputs."""
    text = json.dumps(obj, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class ReproduceConfig:
    """What ``sfdqn reproduce`` runs. ``paper()`` is the book; ``smoke()`` is for tests.

    Attributes:
        preset: ``paper`` or ``smoke``; names the results folder.
        dataset: N and the split (Sec. IV-C: N = 12,000).
        env: The simulated world of the dataset and the closed-loop tests.
        dqn: Algorithm 2's schedule (Sec. IV-C: M = 20,000, T = 10, C = 500, E = 100).
        models: The Q-networks of Fig. 4 to train.
        seeds: Training seeds per model. Issue of honesty, not of the paper: the paper shows
            one run per model; 3 seeds show the spread.
        data_seed: Seed of the dataset collection and the split.
        closed_loop: Steps and surfaces of the closed-loop tests (Sec. V-C).
        closed_loop_seeds: World seeds of the closed-loop tests; every controller gets the same.
        base_speeds: Base speeds of the speed-limit sweep, mm per step.
        finger_periods: Periods of the moving finger of the speed-limit sweep, steps.
        ablation_steps: M of the ablation runs. Assumption: shorter than the paper's protocol
            (the learning curves of chapter 6 peak early), to keep the whole run in minutes.
        literal_steps: M of the literal-network ablation (tens of ms a step). Assumption: 2,000.
        ablation_units: N of the datasets of the threshold and delta ablations. Assumption:
            4,000, a third of the paper's N, to keep the whole run in minutes.
        workers: Training runs at a time, each in its own single-threaded process. Results do
            not depend on it. Default: 2, the cores of the reference machine.
    """

    preset: str = "paper"
    dataset: DatasetConfig = field(default_factory=DatasetConfig.paper)
    env: EnvConfig = field(default_factory=EnvConfig)
    dqn: DQNConfig = field(default_factory=DQNConfig.paper)
    models: tuple[str, ...] = ("shallow", "deep")
    seeds: tuple[int, ...] = (0, 1, 2)
    data_seed: int = 0
    closed_loop: ClosedLoopConfig = field(default_factory=ClosedLoopConfig)
    closed_loop_seeds: tuple[int, ...] = (100, 101, 102)
    base_speeds: tuple[float, ...] = (0.1, 0.2, 0.4, 0.8, 1.6)
    finger_periods: tuple[float, ...] = (80.0, 40.0, 20.0, 10.0, 5.0)
    ablation_steps: int = 5_000
    literal_steps: int = 2_000
    ablation_units: int = 4_000
    workers: int = 2

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}: choose one of {PRESETS}")
        if not self.seeds or not self.models:
            raise ValueError("ReproduceConfig needs at least one seed and one model")

    @classmethod
    def paper(cls) -> ReproduceConfig:
        """The book's run: the paper's N, M, T, C, E; 3 seeds per model."""
        return cls()

    @classmethod
    def smoke(cls) -> ReproduceConfig:
        """A run of seconds for tests and ``SFDQN_PRESET=smoke`` notebooks (no paper values)."""
        return cls(
            preset="smoke",
            dataset=DatasetConfig.smoke(),
            env=EnvConfig.smoke(),
            dqn=DQNConfig.smoke(),
            seeds=(0, 1),
            closed_loop=ClosedLoopConfig(steps=20, surfaces=("plank", "sine")),
            closed_loop_seeds=(100,),
            base_speeds=(0.2, 1.6),
            finger_periods=(40.0, 10.0),
            ablation_steps=40,
            literal_steps=20,
            ablation_units=200,
        )

    @classmethod
    def named(cls, preset: str) -> ReproduceConfig:
        """The preset called ``preset``."""
        if preset == "paper":
            return cls.paper()
        if preset == "smoke":
            return cls.smoke()
        raise ValueError(f"unknown preset {preset!r}: choose one of {PRESETS}")


# ---------------------------------------------------------------------------------- store
@dataclass(frozen=True)
class Store:
    """The results folder of one preset, ``data/<preset>/``."""

    root: Path

    @classmethod
    def for_preset(cls, preset: str, root: Path | None = None) -> Store:
        """``<root or data_root()>/<preset>/``."""
        return cls((data_root() if root is None else Path(root)) / preset)

    def path(self, name: str) -> Path:
        """A file of this store."""
        return self.root / name

    def write_json(self, name: str, obj: Any) -> Path:
        """Write ``obj`` as JSON, atomically."""
        path = self.path(name)
        text = json.dumps(obj, indent=1, sort_keys=True, default=_json_default)
        atomic_write(path, lambda h: h.write(text), text=True)
        return path

    def read_json(self, name: str) -> Any | None:
        """The JSON in ``name``, or None when it is missing or unreadable."""
        path = self.path(name)
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            return None

    def cached_json(self, name: str, key: str, compute: Callable[[], Any]) -> Any:
        """``compute()``'s JSON result, reused while its fingerprint ``key`` is unchanged."""
        found = self.read_json(name)
        if isinstance(found, dict) and found.get("fingerprint") == key and "result" in found:
            return found["result"]
        result = compute()
        self.write_json(name, {"fingerprint": key, "result": result})
        return json.loads(json.dumps(result, default=_json_default))


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.integer | np.floating | np.bool_):
        return obj.item()
    if isinstance(obj, tuple | set | frozenset):
        return list(obj)
    raise TypeError(f"not JSON-serialisable: {type(obj).__name__}")


# --------------------------------------------------------------------------------- stages
def _dataset_key(num_units: int, seed: int, env: EnvConfig, collect_cfg: Any) -> str:
    """What a stored dataset must have been collected with to be reused."""
    return fingerprint(
        {
            "num_units": num_units,
            "seed": seed,
            "env": asdict(env),
            "collect": asdict(collect_cfg),  # episode ends, streams: they change the data
            "v": 2,
        }
    )


def get_dataset(
    cfg: ReproduceConfig,
    store: Store,
    *,
    env: EnvConfig | None = None,
    name: str = "dataset",
    progress: bool = True,
) -> OfflineDataset:
    """The offline dataset of Algorithm 1: loaded if valid and current, else collected and saved."""
    from sfdqn.behaviour import CollectConfig, collect

    env = cfg.env if env is None else env
    collect_cfg = CollectConfig()
    key = _dataset_key(cfg.dataset.num_units, cfg.data_seed, env, collect_cfg)
    path = store.path(f"{name}.npz")
    if path.is_file():
        try:
            ds = OfflineDataset.load(path)
            if ds.meta.get("fingerprint") == key:
                return ds
        except ValueError:
            pass  # damaged or older: collect again
    ds = collect(
        cfg.dataset.num_units, seed=cfg.data_seed, env_cfg=env, cfg=collect_cfg, progress=progress
    )
    ds = replace(ds, meta={**ds.meta, "fingerprint": key})
    path.parent.mkdir(parents=True, exist_ok=True)
    ds.save(path)
    return ds


def get_split(cfg: ReproduceConfig, ds: OfflineDataset) -> tuple[OfflineDataset, OfflineDataset]:
    """D_train and D_test (Algorithm 2, line 3), by episodes, from the data seed."""
    from sfdqn.seeding import rng

    return ds.split(
        cfg.dataset.test_fraction,
        rng(cfg.data_seed, "split"),
        block_units=cfg.dataset.split_block_units,
    )


_CURVES = ("loss", "eval_steps", "precision", "true_precision", "class_precision", "action_counts")


@dataclass(frozen=True)
class TrainRecord:
    """What a finished training run leaves: its curves and its weights.

    Attributes:
        name: Name of the run in the store.
        curves: ``loss`` (M,), ``eval_steps`` (K,), ``precision`` (K,), ``true_precision``
            (K,), ``class_precision`` (K, 3), ``action_counts`` (K, 9).
        meta: Best step and precision, config, seed, threads, wall time.
        policy_path: The final weights as a policy file (:class:`sfdqn.policy.SFDQNPolicy`).
        best_policy_path: The weights of the best evaluation.
    """

    name: str
    curves: dict[str, np.ndarray]
    meta: dict[str, Any]
    policy_path: Path
    best_policy_path: Path

    def __getattr__(self, name: str) -> np.ndarray:
        # the curves read like TrainHistory's attributes (``rec.precision``, ``rec.loss``, ...)
        curves = self.__dict__.get("curves", {})
        if name in curves:
            return curves[name]
        raise AttributeError(name)

    def policy(self):
        """The final weights as an :class:`sfdqn.policy.SFDQNPolicy`."""
        from sfdqn.policy import SFDQNPolicy

        return SFDQNPolicy.load(self.policy_path)


def _save_record(store: Store, name: str, history: TrainHistory, key: str) -> TrainRecord:
    from sfdqn.networks import NetworkConfig
    from sfdqn.policy import SFDQNPolicy

    network = NetworkConfig(**history.meta["config"]["network"])
    policy_path = store.path(f"{name}.policy.pt")
    best_path = store.path(f"{name}.best.policy.pt")
    SFDQNPolicy.from_state_dict(history.last_state_dict, network).save(policy_path)
    SFDQNPolicy.from_state_dict(history.best_state_dict, network).save(best_path)
    meta = {
        **history.meta,
        "fingerprint": key,
        "best_step": history.best_step,
        "best_precision": history.best_precision,
        "steps_done": history.steps_done,
    }
    arrays = {k: np.asarray(getattr(history, k)) for k in _CURVES}
    arrays["__meta__"] = np.frombuffer(json.dumps(meta, default=_json_default).encode(), np.uint8)
    atomic_write(store.path(f"{name}.npz"), lambda h: np.savez(h, **arrays))
    return TrainRecord(name, {k: arrays[k] for k in _CURVES}, meta, policy_path, best_path)


def _load_record(store: Store, name: str, key: str) -> TrainRecord | None:
    path = store.path(f"{name}.npz")
    policy_path = store.path(f"{name}.policy.pt")
    best_path = store.path(f"{name}.best.policy.pt")
    if not (path.is_file() and policy_path.is_file() and best_path.is_file()):
        return None
    try:
        with np.load(path, allow_pickle=False) as npz:
            meta = json.loads(npz["__meta__"].tobytes().decode())
            curves = {k: npz[k] for k in _CURVES}
    except (OSError, ValueError, KeyError):
        return None
    if meta.get("fingerprint") != key:
        return None
    return TrainRecord(name, curves, meta, policy_path, best_path)


def _training_key(
    dqn: DQNConfig, seed: int, train_ds: OfflineDataset, test_ds: OfflineDataset
) -> str:
    import torch

    from sfdqn.dqn import _resolve_engine
    from sfdqn.networks import conv_specs

    return fingerprint(
        {
            "dqn": dqn.to_dict(),
            "engine": _resolve_engine(dqn, torch.device("cpu")),  # what "auto" runs
            "convs": [asdict(spec) for spec in conv_specs(dqn.network.model)],
            "seed": seed,
            "train": train_ds.checksum(),
            "test": test_ds.checksum(),
        }
    )


def get_training(
    cfg: ReproduceConfig,
    store: Store,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    dqn: DQNConfig,
    *,
    seed: int,
    name: str,
    progress: bool = True,
) -> TrainRecord:
    """One run of Algorithm 2, reused if complete and current.

    Otherwise it is trained (resuming from its checkpoint if one is there) and saved.
    """
    from sfdqn.dqn import train

    key = _training_key(dqn, seed, train_ds, test_ds)
    found = _load_record(store, name, key)
    if found is not None:
        return found
    ckpt = store.path(f"{name}.ckpt.pt")
    ckpt.parent.mkdir(parents=True, exist_ok=True)
    try:
        history = train(
            train_ds, test_ds, dqn, seed=seed, progress=progress, checkpoint_path=ckpt, resume=True
        )
    except ValueError as exc:
        if "checkpoint of another run" not in str(exc):
            raise
        ckpt.unlink()
        history = train(train_ds, test_ds, dqn, seed=seed, progress=progress, checkpoint_path=ckpt)
    record = _save_record(store, name, history, key)
    ckpt.unlink(missing_ok=True)
    return record


# ------------------------------------------------------------------------ chapters 5 and 6
Spec = tuple[DQNConfig, int, str]
"""One training run: its configuration, seed and name in the store."""

Job = tuple[OfflineDataset, OfflineDataset, DQNConfig, int, str]
"""A training run with its data: ``(D_train, D_test, dqn, seed, name)``."""


def _train_job(job: tuple) -> str:
    cfg, store, train_ds, test_ds, dqn, seed, name = job
    get_training(cfg, store, train_ds, test_ds, dqn, seed=seed, name=name, progress=False)
    return name


_STEP_MS = {  # ms per timeStep and per evaluation, measured by benchmarks/bench_train.py
    ("shallow", "per_unit"): 0.7,
    ("shallow", "minibatch"): 1.3,
    ("deep", "per_unit"): 3.2,
    ("deep", "minibatch"): 4.6,
}
_EVAL_MS = {"shallow": 26.0, "deep": 81.0}


def _relative_cost(dqn: DQNConfig) -> float:
    """Rough CPU cost of a run, only to start the longest runs first (scheduling, not results)."""
    model = dqn.network.model
    family = "deep" if model.startswith("deep") else "shallow"
    per_step = _STEP_MS[family, dqn.update] * dqn.units_per_step / 10
    if model.endswith("_literal"):  # millions of dense weights: tens of ms a step
        per_step *= 6.0
    return dqn.num_steps * per_step + dqn.num_steps // dqn.eval_every * _EVAL_MS[family]


def run_pool(
    cfg: ReproduceConfig, store: Store, jobs: list[Job], *, progress: bool = True
) -> list[str]:
    """Train the runs of ``jobs`` that are not complete and current, in parallel processes.

    ``cfg.workers`` single-threaded processes take the missing runs longest first, so that the
    cores stay busy to the end; each run is bit-identical to a run in the main process, so the
    results do not depend on the number of workers or the order. Returns the names trained.
    """
    from tqdm.auto import tqdm

    missing = [
        (tr, te, d, s, n)
        for tr, te, d, s, n in jobs
        if _load_record(store, n, _training_key(d, s, tr, te)) is None
    ]
    missing.sort(key=lambda job: -_relative_cost(job[2]))
    workers = min(cfg.workers, len(missing), os.cpu_count() or 1)
    if workers > 1:
        import multiprocessing as mp

        tasks = [(cfg, store, tr, te, d, s, n) for tr, te, d, s, n in missing]
        pool = mp.get_context("spawn").Pool(workers)
        try:
            done = pool.imap_unordered(_train_job, tasks, chunksize=1)
            for _ in tqdm(done, total=len(tasks), desc="training runs", disable=not progress):
                pass
        finally:
            pool.close()
            pool.join()
    else:
        for tr, te, d, s, n in missing:
            get_training(cfg, store, tr, te, d, seed=s, name=n, progress=progress)
    return [n for *_, n in missing]


def train_many(
    cfg: ReproduceConfig,
    store: Store,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    specs: list[Spec],
    *,
    progress: bool = True,
) -> list[TrainRecord]:
    """Several training runs ``(dqn, seed, name)`` on one split, the missing ones in parallel.

    See :func:`run_pool`; returns the records in the order of ``specs``.
    """
    run_pool(cfg, store, [(train_ds, test_ds, d, s, n) for d, s, n in specs], progress=progress)
    return [
        get_training(cfg, store, train_ds, test_ds, d, seed=s, name=n, progress=progress)
        for d, s, n in specs
    ]


def curve_specs(cfg: ReproduceConfig, update: str | None = None) -> list[Spec]:
    """The runs of :func:`learning_curves`: every model and seed, in ``update`` mode."""
    update = cfg.dqn.update if update is None else update
    specs = []
    for model in cfg.models:
        dqn = replace(cfg.dqn, update=update, network=replace(cfg.dqn.network, model=model))
        specs += [(dqn, seed, f"train/{model}-{update}-s{seed}") for seed in cfg.seeds]
    return specs


def learning_curves(
    cfg: ReproduceConfig,
    store: Store,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    *,
    update: str | None = None,
    progress: bool = True,
) -> dict[str, list[TrainRecord]]:
    """The paper's protocol (Algorithm 2) for every model and seed: Fig. 6 with spread."""
    specs = curve_specs(cfg, update)
    records = train_many(cfg, store, train_ds, test_ds, specs, progress=progress)
    n = len(cfg.seeds)
    return {model: records[i * n : (i + 1) * n] for i, model in enumerate(cfg.models)}


def policy_precision(
    policy: Any,
    test_ds: OfflineDataset,
    *,
    images: np.ndarray | None = None,
    reward_cfg: Any = None,
) -> dict[str, float]:
    """Paper and true precision (Sec. V-B) of a policy's greedy actions on the test states.

    Args:
        policy: An :class:`sfdqn.policy.SFDQNPolicy`.
        test_ds: D_test.
        images: Replacement images of the test states (e.g. with a moved background), in the
            order of ``np.unique(test_ds.obs_index)``; the dataset's own by default.
        reward_cfg: The band.
    """
    from sfdqn.actions import ActionSubsets
    from sfdqn.config import RewardConfig
    from sfdqn.dataset import true_good_actions
    from sfdqn.metrics import paper_good_actions, precision

    reward_cfg = RewardConfig() if reward_cfg is None else reward_cfg
    frames = np.unique(test_ds.obs_index)
    rates = test_ds.contact_rates[frames].astype(np.float64)
    subsets = ActionSubsets(**test_ds.meta["action_subsets"])
    imgs = test_ds.images[frames] if images is None else images
    actions = policy.greedy_actions(imgs, test_ds.joints[frames])
    probes = test_ds.probe_contact_rates[frames]
    return {
        "precision": precision(actions, paper_good_actions(rates, subsets, reward_cfg)),
        "true_precision": precision(actions, true_good_actions(probes, rates, reward_cfg)),
    }


# --------------------------------------------------------------------------------- chapter 7
def _controllers(cfg: ReproduceConfig, policies: dict[str, Any], seed: int) -> list[Any]:
    from sfdqn.behaviour import analytic_penetration_change, default_subsets
    from sfdqn.evaluate import (
        BehaviourController,
        OracleController,
        ProportionalController,
        RandomController,
        SFDQNController,
    )
    from sfdqn.seeding import rng

    arm = cfg.env.arm
    gel_length = cfg.env.gelsight.mm_per_pixel * cfg.env.contact.frame_width / 1000.0
    effects = analytic_penetration_change(arm.q3_nominal, arm.q4_nominal, gel_length, arm)
    subsets = default_subsets(cfg.env)
    out: list[Any] = [
        RandomController(rng(seed, "random-controller")),
        BehaviourController(subsets, rng(seed, "behaviour-controller")),
        ProportionalController(int(np.argmax(effects)), int(np.argmin(effects)), arm.delta),
        OracleController(effects),
    ]
    out += [SFDQNController(p, name=f"SFDQN ({name})") for name, p in policies.items()]
    return out


def closed_loop_study(
    cfg: ReproduceConfig, store: Store, policies: dict[str, Any], *, key: str, progress: bool = True
) -> list[dict[str, Any]]:
    """Every controller on every test surface and world seed: one row per run (chapter 7)."""
    from tqdm.auto import tqdm

    from sfdqn.evaluate import run_closed_loop

    def compute() -> list[dict[str, Any]]:
        rows = []
        jobs = [(s, w) for s in cfg.closed_loop.surfaces for w in cfg.closed_loop_seeds]
        for surface, world in tqdm(jobs, desc="closed loop", disable=not progress):
            for ctrl in _controllers(cfg, policies, world):
                run = run_closed_loop(
                    ctrl, surface=surface, seed=world, env_cfg=cfg.env, cfg=cfg.closed_loop
                )
                rows.append(
                    {"controller": ctrl.name, "surface": surface, "seed": world}
                    | run.metrics.as_dict()
                    | {"trace": run.contact_rates.round(2).tolist()}
                )
        return rows

    return store.cached_json(
        "closed_loop.json", fingerprint({"cfg": _cfg_dict(cfg), "policies": key}), compute
    )


def speed_limit_study(
    cfg: ReproduceConfig, store: Store, policies: dict[str, Any], *, key: str, progress: bool = True
) -> dict[str, Any]:
    """Share in band against base speed (sine surface), finger frequency and action step."""
    from tqdm.auto import tqdm

    from sfdqn.evaluate import run_closed_loop

    keep = ("proportional", "one-step oracle")

    def share(ctrl: Any, surface: str, env: EnvConfig, world: int, speed: float | None) -> float:
        run = run_closed_loop(
            ctrl, surface=surface, seed=world, env_cfg=env, base_speed=speed, cfg=cfg.closed_loop
        )
        return run.metrics.share_in_band

    def compute() -> dict[str, Any]:
        out: dict[str, Any] = {
            "base_speeds": list(cfg.base_speeds),
            "finger_periods": list(cfg.finger_periods),
        }
        speed: dict[str, list[float]] = {}
        finger: dict[str, list[float]] = {}
        for world in tqdm(cfg.closed_loop_seeds, desc="speed limit", disable=not progress):
            ctrls = [
                c
                for c in _controllers(cfg, policies, world)
                if c.name in keep or c.name.startswith("SFDQN")
            ]
            for ctrl in ctrls:
                speed.setdefault(ctrl.name, []).append(
                    [share(ctrl, "sine", cfg.env, world, v) for v in cfg.base_speeds]
                )
                row = []
                for period in cfg.finger_periods:
                    env = replace(
                        cfg.env, surface=replace(cfg.env.surface, finger_period=(period, period))
                    )
                    row.append(share(ctrl, "finger", env, world, None))
                finger.setdefault(ctrl.name, []).append(row)
        out["vs_base_speed"] = {k: np.mean(v, axis=0).tolist() for k, v in speed.items()}
        out["vs_finger_period"] = {k: np.mean(v, axis=0).tolist() for k, v in finger.items()}
        # the action step: the controllers that need no training, at 1/4, 1x and 4x delta
        factors = (0.25, 1.0, 4.0)
        step: dict[str, list[list[float]]] = {}
        for factor in factors:
            env = replace(cfg.env, arm=replace(cfg.env.arm, delta=cfg.env.arm.delta * factor))
            sub = replace(cfg, env=env)
            for world in cfg.closed_loop_seeds:
                for ctrl in _controllers(sub, {}, world):
                    if ctrl.name in keep:
                        step.setdefault(ctrl.name, [])
                        step[ctrl.name].append(
                            [share(ctrl, "sine", env, world, v) for v in cfg.base_speeds]
                        )
        n = len(cfg.closed_loop_seeds)
        out["delta_factors"] = list(factors)
        out["vs_delta"] = {
            name: [np.mean(rows[i * n : (i + 1) * n], axis=0).tolist() for i in range(len(factors))]
            for name, rows in step.items()
        }
        return out

    return store.cached_json(
        "speed_limit.json", fingerprint({"cfg": _cfg_dict(cfg), "policies": key}), compute
    )


# --------------------------------------------------------------------------------- chapter 8
def ablation_runs(
    cfg: ReproduceConfig, store: Store, *, progress: bool = True
) -> dict[str, tuple[EnvConfig, OfflineDataset, OfflineDataset, OfflineDataset, Spec]]:
    """The variants of :func:`threshold_delta_ablation`: world, dataset, split and run spec.

    Each variant collects its own dataset of ``ablation_units`` units (reused when stored).
    """
    from sfdqn.sim.youbot import ArmConfig

    variants = {
        "default": cfg.env,
        "threshold 5": replace(cfg.env, contact=replace(cfg.env.contact, threshold=5)),
        "threshold 15": replace(cfg.env, contact=replace(cfg.env.contact, threshold=15)),
        "delta 0.2 rad (paper)": replace(
            cfg.env, arm=replace(cfg.env.arm, delta=ArmConfig.paper().delta)
        ),
    }
    dqn = replace(cfg.dqn, num_steps=cfg.ablation_steps)
    small = replace(cfg, dataset=replace(cfg.dataset, num_units=cfg.ablation_units))
    out = {}
    for label, env in variants.items():
        tag = fingerprint(asdict(env))[:8]
        ds = get_dataset(small, store, env=env, name=f"ablation/dataset-{tag}", progress=progress)
        tr, te = get_split(small, ds)
        out[label] = (env, ds, tr, te, (dqn, cfg.seeds[0], f"ablation/train-{tag}"))
    return out


def threshold_delta_ablation(
    cfg: ReproduceConfig,
    store: Store,
    *,
    runs: dict[str, tuple[EnvConfig, OfflineDataset, OfflineDataset, OfflineDataset, Spec]]
    | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """The dataset and a short training run under other thresholds and the paper's delta.

    ``runs`` is :func:`ablation_runs`'s result when the caller has it already (else it is
    built here).
    """
    from sfdqn.reward import in_band

    runs = ablation_runs(cfg, store, progress=progress) if runs is None else runs
    rows = {}
    for label, (env, ds, tr, te, (dqn, seed, name)) in runs.items():
        rec = get_training(cfg, store, tr, te, dqn, seed=seed, name=name, progress=progress)
        cr = ds.contact_rates
        rows[label] = {
            "share_in_band": float(np.mean(in_band(cr.astype(np.float64), env.reward))),
            "share_no_contact": float(np.mean(cr <= cfg.closed_loop.contact_floor)),
            "unsafe": int(ds.terminated.sum()),
            "episodes": int(ds.num_episodes),
            "max_contact_rate": float(cr.max()),
            "best_precision": float(rec.meta["best_precision"]),
            "final_precision": float(rec.curves["precision"][-1]),
            "final_true_precision": float(rec.curves["true_precision"][-1]),
        }
    return rows


def background_shift_study(
    cfg: ReproduceConfig, policy: Any, test_ds: OfflineDataset
) -> dict[str, Any]:
    """A background that is no longer right (Sec. V-E): the membrane moved or the light changed.

    On the real taxim frames: the stored background stays, the sensor's own no-contact image
    shifts by ``k`` pixels or its brightness scales by ``g``; ContactRate of the no-contact
    frame and of the real presses is measured against the stale background. On the policy: the
    same change is added to the test images (frame = background + contact signal), and the
    precision of the trained SFDQN is measured.
    """
    from sfdqn.contact import Background, preprocess
    from sfdqn.data import real_gelsight

    real = real_gelsight()
    stale = Background.from_frame(real.background, cfg.env.contact)
    base_img = preprocess(real.background, cfg.env.contact).astype(np.int16)
    press = preprocess(real.frames, cfg.env.contact).astype(np.int16)
    frames = np.unique(test_ds.obs_index)
    test_images = test_ds.images[frames].astype(np.int16)

    def variant(shift_px: int, gain: float) -> np.ndarray:
        moved = np.roll(real.background, shift_px, axis=1).astype(np.float64) * gain
        return preprocess(np.clip(moved, 0, 255).astype(np.uint8), cfg.env.contact).astype(np.int16)

    rows = []
    for shift_px, gain in [
        (0, 1.0),
        (5, 1.0),
        (10, 1.0),
        (20, 1.0),
        (40, 1.0),
        (0, 0.95),
        (0, 0.9),
        (0, 1.1),
    ]:
        new_bg = variant(shift_px, gain)
        change = new_bg - base_img
        idle = np.clip(new_bg, 0, 255).astype(np.uint8)
        presses = np.clip(press + change, 0, 255).astype(np.uint8)
        moved_test = np.clip(test_images + change, 0, 255).astype(np.uint8)
        prec = policy_precision(policy, test_ds, images=moved_test)
        rows.append(
            {
                "shift_px": shift_px,
                "gain": gain,
                "no_contact_rate": float(stale.contact_rate(idle)),
                "median_press_rate": float(np.median(stale.contact_rate(presses))),
                "precision": prec["precision"],
                "true_precision": prec["true_precision"],
            }
        )
    return {"rows": rows}


def network_specs(cfg: ReproduceConfig) -> list[Spec]:
    """The runs of :func:`network_ablation`: strided and literal 2-conv, minibatch, one seed."""
    dqn = replace(cfg.dqn, num_steps=cfg.literal_steps, update="minibatch")
    return [
        (
            replace(dqn, network=replace(dqn.network, model=model)),
            cfg.seeds[0],
            f"ablation/{model}-minibatch-m{cfg.literal_steps}",
        )
        for model in ("shallow", "shallow_literal")
    ]


def network_ablation(
    cfg: ReproduceConfig,
    store: Store,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    *,
    progress: bool = True,
) -> dict[str, Any]:
    """The literal stride-1 networks against the strided defaults, on a short protocol.

    Minibatch updates and ``ablation_steps`` timeSteps for both, one seed: the literal
    networks' first dense layer holds millions of weights and costs tens of milliseconds a step.
    """
    from sfdqn.networks import build_q_net, count_parameters

    rows = {}
    for run, seed, name in network_specs(cfg):
        model = run.network.model
        rec = get_training(
            cfg, store, train_ds, test_ds, run, seed=seed, name=name, progress=progress
        )
        rows[model] = {
            "parameters": count_parameters(build_q_net(run.network)),
            "best_precision": float(rec.meta["best_precision"]),
            "final_precision": float(rec.curves["precision"][-1]),
            "final_true_precision": float(rec.curves["true_precision"][-1]),
            "seconds": float(rec.meta.get("seconds_this_call", float("nan"))),
            "steps": int(rec.meta["steps_done"]),
        }
    return rows


def scaling_spec(cfg: ReproduceConfig) -> Spec:
    """The run of :func:`input_scaling_ablation`: first model and seed, raw inputs."""
    model, seed = cfg.models[0], cfg.seeds[0]
    dqn = replace(cfg.dqn, network=replace(cfg.dqn.network, model=model, standardize_inputs=False))
    return dqn, seed, f"ablation/{model}-{dqn.update}-unscaled-s{seed}"


def input_scaling_ablation(
    cfg: ReproduceConfig,
    store: Store,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    standardised: TrainRecord,
    *,
    progress: bool = True,
) -> dict[str, dict[str, Any]]:
    """The paper's protocol with the raw inputs (``standardize_inputs`` off) beside the default.

    The first model and seed of the learning curves, trained again with the image only centred
    and the joints as they are; ``standardised`` is the learning-curve run of the same model
    and seed. The gain the assumption buys (chapter 8).
    """
    dqn, seed, name = scaling_spec(cfg)
    raw = get_training(cfg, store, train_ds, test_ds, dqn, seed=seed, name=name, progress=progress)

    def row(rec: TrainRecord) -> dict[str, Any]:
        counts = rec.curves["action_counts"][-1]
        return {
            "best_precision": float(rec.meta["best_precision"]),
            "final_precision": float(rec.curves["precision"][-1]),
            "final_true_precision": float(rec.curves["true_precision"][-1]),
            "final_class_precision": [float(x) for x in rec.curves["class_precision"][-1]],
            "greedy_actions_used": int(np.count_nonzero(counts)),
            "top_action_share": float(counts.max() / max(counts.sum(), 1)),
        }

    return {"standardised (default)": row(standardised), "raw inputs": row(raw)}


def offline_alternatives(
    cfg: ReproduceConfig,
    store: Store,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    *,
    cql_alpha: float = 1.0,
    progress: bool = True,
) -> dict[str, list[TrainRecord]]:
    """The paper's DQN against Double DQN and a CQL penalty, same data, same short protocol.

    The 2-conv model, the learning curves' update mode, ``ablation_steps`` timeSteps, every
    seed. ``cql_alpha``
    1.0 is the usual weight for discrete actions (Kumar et al., 2020), not tuned here.
    """
    variants = alternative_specs(cfg, cql_alpha)
    specs = [spec for runs in variants.values() for spec in runs]
    records = train_many(cfg, store, train_ds, test_ds, specs, progress=progress)
    n = len(cfg.seeds)
    return {name: records[i * n : (i + 1) * n] for i, name in enumerate(variants)}


def alternative_specs(cfg: ReproduceConfig, cql_alpha: float = 1.0) -> dict[str, list[Spec]]:
    """The runs of :func:`offline_alternatives`, by variant."""
    base = replace(cfg.dqn, num_steps=cfg.ablation_steps)
    variants = {
        "DQN (the paper's)": base,
        "Double DQN": replace(base, double_q=True),
        f"CQL (alpha {cql_alpha:g})": replace(base, cql_alpha=cql_alpha),
    }
    return {
        name: [(run, seed, f"offline/v{i}-s{seed}-m{cfg.ablation_steps}") for seed in cfg.seeds]
        for i, (name, run) in enumerate(variants.items())
    }


def band_class_probe(
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    *,
    model: str = "shallow",
    steps: int = 3_000,
    lr: float = 1e-3,
    seed: int = 0,
) -> dict[str, float]:
    """Can the Q-network's architecture see the contact at all? A supervised diagnostic.

    The same network (its first 3 outputs) is trained with cross-entropy to tell from the image
    and joints whether a state is below, in or above the band, on D_train's states; the test
    accuracy on D_test's states says whether the images carry the contact for this network.
    If it does while SFDQN's greedy action stays constant, the difficulty lies in the TD signal
    (the small Q-value gaps between actions), not in perception. Not a method of the paper.
    """
    import torch

    from sfdqn.metrics import band_class
    from sfdqn.networks import build_q_net
    from sfdqn.seeding import child_seed

    def xy(ds: OfflineDataset) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        frames = np.unique(ds.obs_index)
        rates = ds.contact_rates[frames]
        labels = band_class(rates)
        return (
            torch.from_numpy(ds.images[frames]),
            torch.from_numpy(ds.joints[frames]),
            torch.from_numpy(labels),
        )

    images, joints, labels = xy(train_ds)
    t_images, t_joints, t_labels = xy(test_ds)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(child_seed(seed, "band-probe"))
        net = build_q_net(model)
    net.set_input_stats(images, joints)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    gen = torch.Generator().manual_seed(child_seed(seed, "band-probe-plan"))
    for _ in range(steps):
        idx = torch.randint(len(labels), (64,), generator=gen)
        loss = torch.nn.functional.cross_entropy(net(images[idx], joints[idx])[:, :3], labels[idx])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    with torch.no_grad():
        pred = net(t_images, t_joints)[:, :3].argmax(dim=1)
    counts = np.bincount(t_labels.numpy(), minlength=3)
    return {
        "accuracy": float((pred == t_labels).float().mean()),
        "majority": float(counts.max() / counts.sum()),
        "steps": steps,
        "lr": lr,
    }


def slope_response(
    cfg: ReproduceConfig, slopes: tuple[float, ...], penetrations: tuple[float, ...], seeds: int = 8
) -> list[dict[str, float]]:
    """ContactRate against indentation on tilted surfaces of growing slope (Sec. V-E).

    For each largest slope and indentation, ``seeds`` episodes start on a tilted surface (the
    slope drawn within +-slope) at that indentation; each row is one start.
    """
    from sfdqn.env import SurfaceFollowEnv

    rows = []
    for slope in slopes:
        env_cfg = replace(cfg.env, surface=replace(cfg.env.surface, slope_max=slope))
        env = SurfaceFollowEnv(replace(env_cfg, fast_observation=True))
        for p in penetrations:
            for k in range(seeds):
                _, info = env.reset(seed=1000 + k, options={"surface": "tilted", "penetration": p})
                actual = env.unwrapped.get_state().world.surface.slope
                rows.append(
                    {
                        "slope_max": slope,
                        "slope": abs(float(actual)),
                        "penetration": p,
                        "contact_rate": float(info["contact_rate"]),
                    }
                )
        env.close()
    return rows


def reference_precisions(test_ds: OfflineDataset, reward_cfg: Any = None) -> dict[str, float]:
    """Precision floors and ceilings on D_test that the paper could not report (Sec. V-B).

    ``random`` / ``behaviour``: a uniformly random policy and the behaviour policy's own
    actions, judged by the paper's good sets; ``constant``: the best single action for every
    state (:func:`sfdqn.metrics.constant_precision`); ``*_true``: the same judged by the
    simulator's ground truth; ``oracle``: the share of test states where some action is truly
    good (the theoretical maximum of the true precision).
    """
    from sfdqn.actions import ActionSubsets
    from sfdqn.config import RewardConfig
    from sfdqn.dataset import true_good_actions
    from sfdqn.metrics import (
        behaviour_precision,
        constant_precision,
        oracle_precision,
        paper_good_actions,
        random_precision,
    )

    reward_cfg = RewardConfig() if reward_cfg is None else reward_cfg
    subsets = ActionSubsets(**test_ds.meta["action_subsets"])
    paper = paper_good_actions(test_ds.contact_rates.astype(np.float64), subsets, reward_cfg)
    true = true_good_actions(test_ds, reward_cfg=reward_cfg)
    states = np.unique(test_ds.obs_index)
    return {
        "random": random_precision(paper[states]),
        "behaviour": behaviour_precision(test_ds, paper),
        "constant": constant_precision(paper[states]),
        "random_true": random_precision(true[states]),
        "behaviour_true": behaviour_precision(test_ds, true),
        "constant_true": constant_precision(true[states]),
        "oracle": oracle_precision(true[states]),
    }


def _cfg_dict(cfg: ReproduceConfig) -> dict[str, Any]:
    return asdict(cfg)


# ------------------------------------------------------------------------------- everything
def reproduce(
    cfg: ReproduceConfig, store: Store | None = None, *, progress: bool = True
) -> dict[str, Any]:
    """Run (or reuse) every stage and write ``results.json``; return its content."""
    import time

    store = Store.for_preset(cfg.preset) if store is None else store
    started = time.perf_counter()
    timings: dict[str, float] = {}

    def timed(name: str, fn: Callable[[], Any]) -> Any:
        t0 = time.perf_counter()
        out = fn()
        timings[name] = time.perf_counter() - t0
        return out

    ds = timed("dataset", lambda: get_dataset(cfg, store, progress=progress))
    train_ds, test_ds = get_split(cfg, ds)
    other = "minibatch" if cfg.dqn.update == "per_unit" else "per_unit"
    ablations = timed("ablation datasets", lambda: ablation_runs(cfg, store, progress=progress))
    # every training run of every stage in one pool, longest first: the cores stay busy
    specs = curve_specs(cfg) + curve_specs(replace(cfg, models=cfg.models[:1]), other)
    specs += [spec for runs in alternative_specs(cfg).values() for spec in runs]
    specs += [*network_specs(cfg), scaling_spec(cfg)]
    jobs: list[Job] = [(train_ds, test_ds, d, s, n) for d, s, n in specs]
    jobs += [(tr, te, *spec) for _, _, tr, te, spec in ablations.values()]
    timed("training runs", lambda: run_pool(cfg, store, jobs, progress=progress))
    curves = timed(
        "learning curves", lambda: learning_curves(cfg, store, train_ds, test_ds, progress=progress)
    )
    modes = timed(
        "update modes",
        lambda: learning_curves(
            replace(cfg, models=cfg.models[:1]),
            store,
            train_ds,
            test_ds,
            update=other,
            progress=progress,
        ),
    )
    policies = {model: recs[0].policy() for model, recs in curves.items()}
    key = fingerprint({m: [r.meta["fingerprint"] for r in recs] for m, recs in curves.items()})
    closed = timed(
        "closed loop", lambda: closed_loop_study(cfg, store, policies, key=key, progress=progress)
    )
    speed = timed(
        "speed limit", lambda: speed_limit_study(cfg, store, policies, key=key, progress=progress)
    )
    ablation = timed(
        "ablations",
        lambda: threshold_delta_ablation(cfg, store, runs=ablations, progress=progress),
    )
    alternatives = timed(
        "offline alternatives",
        lambda: offline_alternatives(cfg, store, train_ds, test_ds, progress=progress),
    )
    networks = timed(
        "network ablation",
        lambda: network_ablation(cfg, store, train_ds, test_ds, progress=progress),
    )
    scaling = timed(
        "input scaling",
        lambda: input_scaling_ablation(
            cfg, store, train_ds, test_ds, curves[cfg.models[0]][0], progress=progress
        ),
    )
    background = timed(
        "background",
        lambda: store.cached_json(
            "background.json",
            fingerprint({"key": key, "test": test_ds.checksum()}),
            lambda: background_shift_study(cfg, policies[cfg.models[0]], test_ds),
        ),
    )

    def summary(recs: list[TrainRecord]) -> dict[str, Any]:
        prec = np.stack([r.curves["precision"] for r in recs])
        true = np.stack([r.curves["true_precision"] for r in recs])
        return {
            "eval_steps": recs[0].curves["eval_steps"].tolist(),
            "precision": prec.tolist(),
            "true_precision": true.tolist(),
            "best_step": [int(r.meta["best_step"]) for r in recs],
            "best_precision": [float(r.meta["best_precision"]) for r in recs],
            "seconds": [float(r.meta.get("seconds_this_call", float("nan"))) for r in recs],
        }

    results = {
        "preset": cfg.preset,
        "references": reference_precisions(test_ds),
        "dataset": {
            "num_units": ds.num_units,
            "num_episodes": ds.num_episodes,
            "collect_seconds": ds.meta.get("collect_seconds"),
            "action_counts": np.bincount(ds.action, minlength=9).tolist(),
            "max_contact_rate": float(ds.contact_rates.max()),
            "states_above_300": int(np.sum(ds.contact_rates > 300)),
            "share_reward": float(np.mean(ds.reward > 0)),
            "train_units": train_ds.num_units,
            "test_units": test_ds.num_units,
        },
        "learning_curves": {m: summary(r) for m, r in curves.items()},
        "update_modes": {f"{m} {other}": summary(r) for m, r in modes.items()},
        "closed_loop": closed,
        "speed_limit": speed,
        "ablations": ablation,
        "network_ablation": networks,
        "input_scaling": scaling,
        "offline_alternatives": {k: summary(v) for k, v in alternatives.items()},
        "background": background,
        "timings": timings,
        "total_seconds": time.perf_counter() - started,
    }
    store.write_json("results.json", results)
    return results
