"""The results folder: every stage's output, reused while its fingerprint holds. Chapters 4-8.

Each stage (the dataset of Algorithm 1, Sec. III-C; each training run of Algorithm 2, Sec. III-D
and IV-C; the closed-loop tests and ablations) writes its result under ``data/<preset>/`` with a
fingerprint of what made it. A stage whose file exists, loads cleanly and carries the same
fingerprint is reused; anything else is recomputed. Every fingerprint includes
:data:`STORE_FORMAT_VERSION`, and a training run's also the version of the engine that computes
it, so that a change of layout or arithmetic recomputes what it touches. Training runs
checkpoint as they go, so a killed run resumes where it stopped and ends where an uninterrupted
run ends.

Files are written atomically (a temporary file, then a rename) and read without executing code
(``numpy.load(allow_pickle=False)``, ``torch.load(weights_only=True)``, JSON). Every tensor file
carries a SHA-256 of its content (datasets, :mod:`sfdqn.dataset`; policies, checkpoints and
training records, :mod:`sfdqn.fileio`). A file that is damaged or unreadable (truncated, a
flipped byte, a missing entry, a failed checksum, another format version) counts as absent: the
stage is recomputed, and one line on stderr names the file and what was wrong with it.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sfdqn.fileio import atomic_write

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.dqn import DQNConfig, TrainHistory
    from sfdqn.env import EnvConfig
    from sfdqn.policy import SFDQNPolicy
    from sfdqn.reproduce import ReproduceConfig
    from sfdqn.runtime import RuntimeConfig

__all__ = [
    "CURVES",
    "RECORD_FORMAT_VERSION",
    "RUNTIME_FIELDS",
    "STORE_FORMAT_VERSION",
    "Store",
    "TrainRecord",
    "data_root",
    "dataset_key",
    "dataset_summary",
    "fingerprint",
    "get_dataset",
    "get_split",
    "get_training",
    "json_default",
    "load_record",
    "network_datasets",
    "read_record",
    "recompute_notice",
    "results_key",
    "run_key",
    "save_record",
    "science_of",
    "source_digest",
    "training_key",
    "validation_split",
]

STORE_FORMAT_VERSION: int = 4
"""Version of the store's layout and of what its keys cover; part of every fingerprint.

Bump it when a change of the code moves stored numbers or files (the data layout, the arithmetic
of a study), so that every stage is recomputed. 2: the collection settings in the dataset key.
3: the runtime of a training run apart from its science, and the engine's version in its key.
4: a validation split carved from D_train (``DatasetConfig.val_fraction``) chooses the best
weights; runs store its precision curve.
"""


RECORD_FORMAT_VERSION: int = 2
"""Version of a training record's file (``<run>.npz``). 2: a SHA-256 of the curves and the meta
is stored with them (``__checksum__``) and checked on load; older records are recomputed."""


def recompute_notice(exc: BaseException) -> None:
    """Say on one line of stderr that a stored file is damaged and will be recomputed.

    ``exc`` is the error that refused the file; its message names the file.
    """
    text = " ".join(str(exc).split()) or type(exc).__name__
    print(f"sfdqn: {text}: recomputing it", file=sys.stderr, flush=True)


def data_root() -> Path:
    """Where results go: ``$SFDQN_DATA_DIR``, else this checkout's ``data/``, else ``./data``."""
    env = os.environ.get("SFDQN_DATA_DIR")
    if env:
        return Path(env)
    checkout = Path(__file__).resolve().parents[3]  # src/sfdqn/experiments/store.py
    if (checkout / "pyproject.toml").is_file() and (checkout / "src" / "sfdqn").is_dir():
        return checkout / "data"
    return Path.cwd() / "data"


def fingerprint(obj: Any) -> str:
    """A short SHA-256 of a JSON-able description of a stage's inputs.

    Config fields at their key-neutral defaults are left out (:func:`sfdqn.config.key_view`):
    a field added since a result was stored does not change its key while it keeps the value
    that reproduces it.
    """
    from sfdqn.config import key_view

    text = json.dumps(key_view(obj), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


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

    @contextmanager
    def lock(self, *, wait: bool = True) -> Iterator[None]:
        """Hold the store's lock file (``.lock``) for the whole of a ``reproduce``.

        A second ``reproduce`` on the same folder waits for the first (saying so on one line
        of stderr) and then reuses everything it made, instead of doing all the work twice;
        with ``wait=False`` it raises ``RuntimeError`` instead. The lock is the operating
        system's (``flock``): it goes with the process that held it, even if it is killed.
        """
        import fcntl

        self.root.mkdir(parents=True, exist_ok=True)
        with self.path(".lock").open("a+") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                if not wait:
                    raise RuntimeError(
                        f"{self.root}: another sfdqn reproduce is using this folder"
                    ) from None
                print(
                    f"sfdqn: {self.root}: another sfdqn reproduce is using this folder; "
                    "waiting for it to finish",
                    file=sys.stderr,
                    flush=True,
                )
                fcntl.flock(handle, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)

    def remove_partial_files(self) -> list[Path]:
        """Delete the temporary files of writes that never finished; returns them.

        Every file of the store is written to a temporary ``.<name>.<random>.tmp`` beside it and
        renamed when complete (:func:`sfdqn.fileio.atomic_write`); a process killed mid-write
        can leave one. Call it only while holding :meth:`lock` (no write is in flight then).
        """
        found = sorted(self.root.rglob(".*.tmp")) if self.root.is_dir() else []
        for path in found:
            path.unlink(missing_ok=True)
        return found

    def content_digest(self, skip: tuple[str, ...] = ()) -> str:
        """A SHA-256 over the path and bytes of every file of the store but those under ``skip``.

        ``skip`` holds top-level names (files or folders) or shell-style patterns of them
        (``fnmatch``: ``inputs*.json``); lock and temporary files never count. Reading a few
        hundred megabytes costs a fraction of a second.
        """
        from fnmatch import fnmatchcase

        digest = hashlib.sha256()
        files = sorted(self.root.rglob("*")) if self.root.is_dir() else []
        for path in files:
            rel = path.relative_to(self.root)
            top = rel.parts[0]
            if any(fnmatchcase(top, pattern) for pattern in skip) or rel.name.startswith("."):
                continue
            if path.is_file():
                digest.update(f"{rel.as_posix()}\0{path.stat().st_size}\0".encode())
                with path.open("rb") as handle:
                    for block in iter(lambda: handle.read(1 << 20), b""):
                        digest.update(block)
        return digest.hexdigest()[:32]

    def write_json(self, name: str, obj: Any) -> Path:
        """Write ``obj`` as JSON, atomically."""
        path = self.path(name)
        text = json.dumps(obj, indent=1, sort_keys=True, default=json_default)
        atomic_write(path, lambda h: h.write(text), text=True)
        return path

    def read_json(self, name: str) -> Any | None:
        """The JSON in ``name``, or None when it is missing or unreadable."""
        path = self.path(name)
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            return None

    def stored_json(self, name: str, key: str) -> Any:
        """What :meth:`cached_json` stored under ``key``, or None (nothing is computed)."""
        stamp = fingerprint({"key": key, "store_format": STORE_FORMAT_VERSION})
        found = self.read_json(name)
        if isinstance(found, dict) and found.get("fingerprint") == stamp and "result" in found:
            return found["result"]
        return None

    def cached_json(self, name: str, key: str, compute: Callable[[], Any]) -> Any:
        """``compute()``'s JSON result, reused while ``key`` (and the store format) is unchanged."""
        stamp = fingerprint({"key": key, "store_format": STORE_FORMAT_VERSION})
        found = self.read_json(name)
        if isinstance(found, dict) and found.get("fingerprint") == stamp and "result" in found:
            return found["result"]
        if self.path(name).is_file() and not (isinstance(found, dict) and "fingerprint" in found):
            recompute_notice(ValueError(f"{self.path(name)}: unreadable or incomplete JSON"))
        result = compute()
        self.write_json(name, {"fingerprint": stamp, "result": result})
        return json.loads(json.dumps(result, default=json_default))


def json_default(obj: Any) -> Any:
    """JSON form of the NumPy values and tuples that stages return (``json.dumps(default=)``)."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.integer | np.floating | np.bool_):
        return obj.item()
    if isinstance(obj, tuple | set | frozenset):
        return list(obj)
    raise TypeError(f"not JSON-serialisable: {type(obj).__name__}")


def source_digest() -> str:
    """A SHA-256 of the package's source files and of the NumPy and torch versions.

    Part of :func:`results_key`: a change of any line of ``sfdqn`` may change a number.
    """
    import torch

    root = Path(__file__).resolve().parents[1]  # src/sfdqn
    digest = hashlib.sha256(f"{np.__version__} {torch.__version__}".encode())
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:32]


NOT_STAGE_INPUTS: tuple[str, ...] = (
    "results.json",
    "sweep",
    "inputs*.json",
    "closed_loop.gif",
)
"""The store's files that no stage of ``reproduce`` reads: ``results.json`` itself, the sweeps'
folder, the standalone input study's files (``inputs.json``, its image-only and other-seeds
variants) and chapter 7's animation (drawn while the book renders). Shell-style patterns."""


def results_key(cfg: ReproduceConfig, store: Store) -> str:
    """What ``results.json`` must have been made from to be returned as it is.

    The config (but its ``workers``, which no number depends on), the package's source
    (:func:`source_digest`) and the bytes of every stored file but :data:`NOT_STAGE_INPUTS`:
    when none of them changed, no stage would compute anything new, so ``reproduce`` reads the
    results instead of checking each stage again.
    """
    return fingerprint(
        {
            "cfg": {k: v for k, v in asdict(cfg).items() if k != "workers"},
            "source": source_digest(),
            "files": store.content_digest(skip=NOT_STAGE_INPUTS),
            "store_format": STORE_FORMAT_VERSION,
        }
    )


RUNTIME_FIELDS: tuple[str, ...] = ("runtime", "workers")
"""The fields of :class:`~sfdqn.reproduce.ReproduceConfig` that say how fast it runs, not what."""


def science_of(cfg: ReproduceConfig) -> dict[str, Any]:
    """``cfg`` as a dict without its runtime fields: the part a study's key covers.

    A study that uses trained policies keys them separately (their training keys hold the
    runtime they were trained with).
    """
    return {k: v for k, v in asdict(cfg).items() if k not in RUNTIME_FIELDS}


# ------------------------------------------------------------------------- the dataset
def dataset_key(num_units: int, seed: int, env: EnvConfig, collect_cfg: Any) -> str:
    """What a stored dataset must have been collected with to be reused."""
    return fingerprint(
        {
            "num_units": num_units,
            "seed": seed,
            "env": asdict(env),
            "collect": asdict(collect_cfg),  # episode ends, streams: they change the data
            "store_format": STORE_FORMAT_VERSION,
        }
    )


def get_dataset(
    cfg: ReproduceConfig,
    store: Store,
    *,
    env: EnvConfig | None = None,
    name: str = "dataset",
    progress: bool = True,
    workers: int | None = None,
) -> OfflineDataset:
    """The offline dataset of Algorithm 1: loaded if valid and current, else collected and saved.

    ``workers`` are the collection's processes (:func:`sfdqn.behaviour.collect`; its result does
    not depend on them): pass 1 inside a worker process, which may not start processes of its
    own.
    """
    from sfdqn.behaviour import CollectConfig, collect
    from sfdqn.dataset import OfflineDataset

    env = cfg.env if env is None else env
    collect_cfg = CollectConfig()
    key = dataset_key(cfg.dataset.num_units, cfg.data_seed, env, collect_cfg)
    path = store.path(f"{name}.npz")
    if path.is_file():
        try:
            ds = OfflineDataset.load(path)
            if ds.meta.get("fingerprint") == key:
                return ds
        except ValueError as exc:  # damaged, or of another format version: collect again
            recompute_notice(exc)
    ds = collect(
        cfg.dataset.num_units,
        seed=cfg.data_seed,
        env_cfg=env,
        cfg=collect_cfg,
        progress=progress,
        workers=workers,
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


def validation_split(
    cfg: ReproduceConfig, train_ds: OfflineDataset
) -> tuple[OfflineDataset, OfflineDataset]:
    """D_train less D_val, and D_val: the validation set carved from D_train by episodes.

    The same grouped split as :func:`get_split` (whole episodes, cut into blocks of
    ``split_block_units``), ``cfg.dataset.val_fraction`` of D_train's units, from the data
    seed: every training run on one D_train fits on the same units and is selected on the same
    D_val. "Best" weights are chosen on D_val and reported on D_test.
    """
    from sfdqn.seeding import rng

    return train_ds.split(
        cfg.dataset.val_fraction,
        rng(cfg.data_seed, "validation"),
        block_units=cfg.dataset.split_block_units,
    )


def dataset_summary(
    ds: OfflineDataset, train_ds: OfflineDataset, test_ds: OfflineDataset
) -> dict[str, Any]:
    """The numbers of a dataset that chapter 4 and the claims read (Sec. V-A), as JSON.

    Its size, episodes and collection time, the action counts (Fig. 6), the largest ContactRate
    and the states above 300, the share of units with a reward, and the sizes of the split.
    """
    return {
        "num_units": ds.num_units,
        "num_episodes": ds.num_episodes,
        "collect_seconds": ds.meta.get("collect_seconds"),
        "action_counts": np.bincount(ds.action, minlength=9).tolist(),
        "max_contact_rate": float(ds.contact_rates.max()),
        "states_above_300": int(np.sum(ds.contact_rates > 300)),
        "share_reward": float(np.mean(ds.reward > 0)),
        "train_units": train_ds.num_units,
        "test_units": test_ds.num_units,
    }


# ---------------------------------------------------------------------- training runs
CURVES: tuple[str, ...] = (
    "loss",
    "eval_steps",
    "precision",
    "true_precision",
    "class_precision",
    "action_counts",
    "val_precision",
)
"""The curves a training run stores (the arrays of :class:`sfdqn.dqn.TrainHistory`)."""


@dataclass(frozen=True)
class TrainRecord:
    """What a finished training run leaves: its curves and its weights.

    Attributes:
        name: Name of the run in the store.
        curves: ``loss`` (M,), ``eval_steps`` (K,), ``precision`` (K,), ``true_precision``
            (K,), ``class_precision`` (K, 3), ``action_counts`` (K, 9).
        meta: Best step and precision, config, runtime, seed, threads, wall time.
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

    def policy(self) -> SFDQNPolicy:
        """The final weights as an :class:`sfdqn.policy.SFDQNPolicy`."""
        from sfdqn.policy import SFDQNPolicy

        return SFDQNPolicy.load(self.policy_path)


def save_record(store: Store, name: str, history: TrainHistory, key: str) -> TrainRecord:
    """Store a finished run's curves, meta (with its ``key``) and weights as ``name``.

    The weights go to two policy files (final and best), then the curves and meta to
    ``<name>.npz`` with their checksum: the record is written last, so a record on disk always
    has its weights beside it.
    """
    from sfdqn.config import stored_config
    from sfdqn.networks import NetworkConfig
    from sfdqn.policy import SFDQNPolicy

    network = stored_config(NetworkConfig, history.meta["config"]["network"], "network")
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
    curves = {k: np.asarray(getattr(history, k)) for k in CURVES}
    meta_bytes = np.frombuffer(json.dumps(meta, default=json_default).encode(), np.uint8)
    arrays = {
        **curves,
        _RECORD_VERSION_KEY: np.asarray(RECORD_FORMAT_VERSION, dtype=np.int64),
        _RECORD_META_KEY: meta_bytes,
        _RECORD_CHECKSUM_KEY: np.frombuffer(
            _record_checksum(curves, meta_bytes).encode("ascii"), np.uint8
        ),
    }
    atomic_write(store.path(f"{name}.npz"), lambda h: np.savez(h, **arrays))
    return TrainRecord(name, curves, meta, policy_path, best_path)


_RECORD_VERSION_KEY = "__format_version__"
_RECORD_META_KEY = "__meta__"
_RECORD_CHECKSUM_KEY = "__checksum__"


def _record_checksum(curves: dict[str, np.ndarray], meta_bytes: np.ndarray) -> str:
    from sfdqn.fileio import content_digest

    return content_digest({"version": RECORD_FORMAT_VERSION, "curves": curves, "meta": meta_bytes})


def read_record(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The curves and meta of a training record file, after checking its format and checksum.

    Raises:
        ValueError: The file is truncated or corrupt, of another format version, lacks an
            entry, or fails its checksum; the message names the file.
    """
    try:
        with np.load(io.BytesIO(path.read_bytes()), allow_pickle=False) as npz:
            stored = {k: npz[k] for k in npz.files}
    except Exception as exc:  # any failure to parse the file: truncated or corrupt
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"{path}: not a readable training record ({first})") from exc
    version = stored.get(_RECORD_VERSION_KEY)
    if version is None or version.shape != () or version.dtype.kind not in "iu":
        raise ValueError(f"{path}: training record without a format version: an older format")
    if int(version) != RECORD_FORMAT_VERSION:
        raise ValueError(
            f"{path}: training record format {int(version)}, this code reads "
            f"{RECORD_FORMAT_VERSION}"
        )
    missing = [k for k in (*CURVES, _RECORD_META_KEY, _RECORD_CHECKSUM_KEY) if k not in stored]
    if missing:
        raise ValueError(f"{path}: training record lacks {', '.join(missing)}")
    curves = {k: stored[k] for k in CURVES}
    meta_bytes = stored[_RECORD_META_KEY]
    checksum = stored[_RECORD_CHECKSUM_KEY].tobytes().decode("ascii", errors="replace")
    actual = _record_checksum(curves, meta_bytes)
    if actual != checksum:
        raise ValueError(
            f"{path}: training record fails its checksum (stored {checksum[:12]}..., computed "
            f"{actual[:12]}...): the file was modified or corrupted"
        )
    try:
        meta = json.loads(meta_bytes.tobytes().decode())
    except ValueError as exc:
        raise ValueError(f"{path}: training record's meta is not JSON: {exc}") from exc
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: training record's meta is not a JSON object")
    return curves, meta


def load_record(store: Store, name: str, key: str, *, report: bool = False) -> TrainRecord | None:
    """The stored run ``name`` if it is complete, intact and made with ``key``; else None.

    Intact: the record passes :func:`read_record` and both policy files load (their checksums
    hold, their weights are finite). A missing file, or a record of another key, is absent.

    Args:
        store: The results folder.
        name: The run's name in the store.
        key: Its :func:`training_key`.
        report: Print one line (:func:`recompute_notice`) when a file is damaged.
    """
    from sfdqn.policy import SFDQNPolicy

    path = store.path(f"{name}.npz")
    policy_path = store.path(f"{name}.policy.pt")
    best_path = store.path(f"{name}.best.policy.pt")
    if not (path.is_file() and policy_path.is_file() and best_path.is_file()):
        return None
    try:
        curves, meta = read_record(path)
        if meta.get("fingerprint") != key:
            return None
        SFDQNPolicy.load(policy_path)
        SFDQNPolicy.load(best_path)
    except ValueError as exc:
        if report:
            recompute_notice(exc)
        return None
    return TrainRecord(name, curves, meta, policy_path, best_path)


def training_key(
    dqn: DQNConfig,
    runtime: RuntimeConfig,
    seed: int,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    val_ds: OfflineDataset | None = None,
) -> str:
    """What a stored training run must have been made with to be reused.

    The science (``dqn``, the conv layers its model names, the seed, both datasets), the runtime
    (it moves the low digits of the weights) and the version of the engine that ``runtime``
    resolves to on the CPU (:func:`sfdqn.engines.engine_version`).
    """
    from sfdqn.engines import engine_version, resolve_engine
    from sfdqn.networks import conv_specs

    engine = resolve_engine(dqn.update, runtime, "cpu", dqn.network.model)  # what "auto" runs
    return fingerprint(
        {
            "dqn": dqn.to_dict(),
            "runtime": runtime.to_dict(),
            "engine": engine_version(engine, dqn.double_q),
            "convs": [asdict(spec) for spec in conv_specs(dqn.network.model)],
            "seed": seed,
            "train": train_ds.checksum(),
            "test": test_ds.checksum(),
            "val": None if val_ds is None else val_ds.checksum(),
            "store_format": STORE_FORMAT_VERSION,
        }
    )


def network_datasets(
    cfg: ReproduceConfig, dqn: DQNConfig, *datasets: OfflineDataset
) -> tuple[OfflineDataset, ...]:
    """``datasets`` as the network of ``dqn`` reads them (``dqn.network.image_input``).

    :func:`sfdqn.inputs.dataset_input` against each episode's background, at the threshold of
    Eq. 1 (``cfg.env.contact.threshold``); raw images (the default) are returned as they are.
    """
    from sfdqn.inputs import dataset_input

    kind, threshold = dqn.network.image_input, cfg.env.contact.threshold
    return tuple(dataset_input(ds, kind, threshold) for ds in datasets)


def run_key(
    cfg: ReproduceConfig,
    dqn: DQNConfig,
    seed: int,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
) -> str:
    """The :func:`training_key` of the run :func:`get_training` makes on this split."""
    train_ds, test_ds = network_datasets(cfg, dqn, train_ds, test_ds)
    fit_ds, val_ds = validation_split(cfg, train_ds)
    return training_key(dqn, cfg.runtime, seed, fit_ds, test_ds, val_ds)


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
    """One run of Algorithm 2 under ``cfg.runtime``, reused if complete and current.

    ``train_ds`` and ``test_ds`` hold raw images; a network that reads another image
    (``dqn.network.image_input``) gets them transformed (:func:`network_datasets`). The run
    fits on ``train_ds`` less its validation split and chooses its best weights on that split
    (:func:`validation_split`); precision is reported on ``test_ds``. A missing or
    damaged run is trained (resuming from its checkpoint if one of the same run is there; a
    checkpoint of another run, or a damaged one, is deleted) and saved. A damaged file is named
    on one line of stderr (:func:`recompute_notice`).

    Raises:
        NonFiniteTrainingError: The run diverged (:func:`sfdqn.dqn.train`); nothing is saved.
    """
    from sfdqn.checkpoint import CheckpointError, CheckpointMismatchError
    from sfdqn.dqn import train

    train_ds, test_ds = network_datasets(cfg, dqn, train_ds, test_ds)
    fit_ds, val_ds = validation_split(cfg, train_ds)
    key = run_key(cfg, dqn, seed, train_ds, test_ds)
    found = load_record(store, name, key, report=True)
    if found is not None:
        return found
    ckpt = store.path(f"{name}.ckpt.pt")
    ckpt.parent.mkdir(parents=True, exist_ok=True)

    def run(resume: bool) -> TrainHistory:
        return train(
            fit_ds,
            test_ds,
            dqn,
            seed=seed,
            runtime=cfg.runtime,
            dataset_val=val_ds,
            progress=progress,
            checkpoint_path=ckpt,
            resume=resume,
        )

    try:
        history = run(resume=True)
    except CheckpointError as exc:  # of another run, damaged, or of another format
        if not isinstance(exc, CheckpointMismatchError):
            recompute_notice(exc)
        ckpt.unlink(missing_ok=True)
        history = run(resume=False)
    record = save_record(store, name, history, key)
    ckpt.unlink(missing_ok=True)
    return record
