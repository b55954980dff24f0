"""The results folder: every stage's output, reused while its fingerprint holds. Chapters 4-12.

This module keeps the files, their keys and records, checks their integrity and holds the lock;
it runs no stage and imports no learner. :mod:`sfdqn.experiments.stages` collects the dataset
and trains the runs, and stores them here.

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
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from sfdqn.fileio import atomic_write, content_digest

if TYPE_CHECKING:
    from sfdqn.config import ContactConfig
    from sfdqn.env import EnvConfig
    from sfdqn.policy import PolicyRun, SFDQNPolicy
    from sfdqn.presets import ReproduceConfig

__all__ = [
    "CURVES",
    "RECORD_FORMAT_VERSION",
    "RUNTIME_FIELDS",
    "STORE_FORMAT_VERSION",
    "FinishedRun",
    "Store",
    "TrainRecord",
    "data_root",
    "dataset_key",
    "fingerprint",
    "json_default",
    "load_record",
    "read_record",
    "recompute_notice",
    "results_key",
    "save_record",
    "science_of",
    "source_digest",
]

STORE_FORMAT_VERSION: int = 4
"""Version of the store's layout and of what its keys cover; part of every fingerprint.

Bump it when a change of the code moves stored numbers or files (the data layout, the arithmetic
of a study), so that every stage is recomputed. 2: the collection settings in the dataset key.
3: the runtime of a training run apart from its science, and the engine's version in its key.
4: a validation split carved from D_train (``DatasetConfig.val_fraction``) chooses the best
weights; runs store its precision curve.
"""


RECORD_FORMAT_VERSION: int = 3
"""Version of a training record's file (``<run>.npz``). 2: a SHA-256 of the curves and the meta
is stored with them (``__checksum__``) and checked on load; 3: the meta names the SHA-256 of both
policy files (``files``), checked by :func:`load_record`. Older records are recomputed."""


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


def file_sha256(path: Path) -> str:
    """The SHA-256 of a file's bytes, hex."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists (signal 0 checks without sending anything)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, under another user
        return True
    return True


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
    def lock(
        self, *, wait: bool = True, command: str = "reproduce", announce: bool = True
    ) -> Iterator[None]:
        """Hold the store's lock file (``.lock``) for the whole of a ``reproduce`` (or sweep).

        A second run on the same folder waits for the first (saying on one line of stderr which
        command holds it: the holder writes ``sfdqn <command> (pid N)`` into the lock file) and
        then reuses everything it made, instead of doing all the work twice; with
        ``wait=False`` it raises ``RuntimeError`` instead; with ``announce=False`` it waits
        without the line (a caller that asked for no progress). The lock is the operating system's
        (``flock``): it goes with the process that held it, even if it is killed. On taking it,
        the leftovers of writes killed midway are removed (:meth:`remove_stale_partial_files`).
        """
        import fcntl

        self.root.mkdir(parents=True, exist_ok=True)
        with self.path(".lock").open("a+") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.seek(0)
                holder = handle.read().strip() or "another sfdqn command"
                if not wait:
                    raise RuntimeError(f"{self.root}: {holder} is using this folder") from None
                if announce:
                    print(
                        f"sfdqn: {self.root}: {holder} is using this folder; waiting for it to "
                        "finish",
                        file=sys.stderr,
                        flush=True,
                    )
                fcntl.flock(handle, fcntl.LOCK_EX)
            handle.seek(0)
            handle.truncate()
            handle.write(f"sfdqn {command} (pid {os.getpid()})\n")
            handle.flush()
            self.remove_stale_partial_files()
            try:
                yield
            finally:
                handle.seek(0)
                handle.truncate()
                handle.flush()
                fcntl.flock(handle, fcntl.LOCK_UN)

    def remove_stale_partial_files(self) -> list[Path]:
        """Delete the temporary files of writes whose writer is gone; returns them.

        :func:`sfdqn.fileio.atomic_write` names its temporary file
        ``.<name>.<pid>.<random>.tmp``; one whose process no longer runs (killed mid-write) is a
        leftover. A file without a pid in its name is one of an older writer: a leftover too.
        """
        found = []
        for path in sorted(self.root.rglob(".*.tmp")) if self.root.is_dir() else []:
            parts = path.name.split(".")
            pid = int(parts[-3]) if len(parts) >= 4 and parts[-3].isdigit() else None
            if pid is not None and (pid == os.getpid() or _running(pid)):
                continue  # a write in flight, of this process or another
            path.unlink(missing_ok=True)
            found.append(path)
        return found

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
        if _cache_holds(found, stamp):
            return found["result"]
        return None

    def cached_json(self, name: str, key: str, compute: Callable[[], Any]) -> Any:
        """``compute()``'s JSON result, reused while ``key`` (and the store format) is unchanged.

        The file holds the key's stamp, the result and a SHA-256 of the result's content
        (:func:`content_checksum`): a result edited by hand, even with the stamp kept, no longer
        matches and is recomputed, with one line on stderr.
        """
        stamp = fingerprint({"key": key, "store_format": STORE_FORMAT_VERSION})
        found = self.read_json(name)
        if _cache_holds(found, stamp):
            return found["result"]
        path = self.path(name)
        if path.is_file() and not (isinstance(found, dict) and "fingerprint" in found):
            recompute_notice(ValueError(f"{path}: unreadable or incomplete JSON"))
        elif isinstance(found, dict) and found.get("fingerprint") == stamp:
            recompute_notice(ValueError(f"{path}: its content does not match its checksum"))
        result = json.loads(json.dumps(compute(), default=json_default))
        self.write_json(
            name, {"fingerprint": stamp, "result": result, "checksum": content_checksum(result)}
        )
        return result


def content_checksum(obj: Any) -> str:
    """SHA-256 of a JSON value (:func:`sfdqn.fileio.content_digest`): what a cache entry holds."""
    return content_digest(obj)


def _cache_holds(found: Any, stamp: str) -> bool:
    """A cache entry of this stamp whose result still matches its checksum."""
    return (
        isinstance(found, dict)
        and found.get("fingerprint") == stamp
        and "result" in found
        and found.get("checksum") == content_checksum(found["result"])
    )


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
    "online.json",
    "d3rlpy.json",
    "fp_paths.json",
    "lookahead.json",
)
"""The store's files that no stage of ``reproduce`` reads: ``results.json`` itself, the sweeps'
folder, the standalone input study's files (``inputs.json``, its image-only and other-seeds
variants), chapter 7's animation (drawn while the book renders), the library comparisons'
results (``online.json``, which chapter 7 may write while the book renders, and
``d3rlpy.json``), the claims on the other floating-point path and the long lookahead
(``lookahead.json``): a file written beside the results while the chapters run must not make
them stale for the chapters still running. Shell-style patterns."""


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
"""The fields of :class:`~sfdqn.presets.ReproduceConfig` that say how fast it runs, not what."""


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
        """The final weights as an :class:`sfdqn.policy.SFDQNPolicy` (checked to be this run's)."""
        from sfdqn.policy import SFDQNPolicy

        run = policy_run(self.name, "final", int(self.meta["seed"]), self.meta["fingerprint"])
        return SFDQNPolicy.load(self.policy_path, run=run)


class FinishedRun(Protocol):
    """What :func:`save_record` reads of a finished run (:class:`sfdqn.dqn.TrainHistory`).

    Its :data:`CURVES` as attributes, its meta (with ``meta["config"]["network"]``), both sets
    of weights, the best step and precision, and the steps done.
    """

    meta: dict[str, Any]
    last_state_dict: dict[str, Any]
    best_state_dict: dict[str, Any]
    best_step: int
    best_precision: float
    steps_done: int


def save_record(
    store: Store,
    name: str,
    history: FinishedRun,
    key: str,
    contact: ContactConfig | None = None,
) -> TrainRecord:
    """Store a finished run's curves, meta (with its ``key``) and weights as ``name``.

    The weights go to two policy files (final and best) with the run's ``contact`` config (the
    threshold its network input was made at; the default config when None), then the curves
    and meta to
    ``<name>.npz`` with their checksum: the record is written last, so a record on disk always
    has its weights beside it.
    """
    from sfdqn.config import ContactConfig, stored_config
    from sfdqn.networks import NetworkConfig
    from sfdqn.policy import SFDQNPolicy

    network = stored_config(NetworkConfig, history.meta["config"]["network"], "network")
    policy_path = store.path(f"{name}.policy.pt")
    best_path = store.path(f"{name}.best.policy.pt")
    contact = ContactConfig() if contact is None else contact
    for state, path, weights in (
        (history.last_state_dict, policy_path, "final"),
        (history.best_state_dict, best_path, "best"),
    ):
        run = policy_run(name, weights, int(history.meta["seed"]), key)  # the file states it
        SFDQNPolicy.from_state_dict(state, network, contact_cfg=contact, run=run).save(path)
    meta = {
        **history.meta,
        "fingerprint": key,
        "best_step": history.best_step,
        "best_precision": history.best_precision,
        "steps_done": history.steps_done,
        # the record names its weights by content: a valid policy file under this run's name
        # that is not this run's (swapped, copied over) is refused by load_record
        "files": {"policy": file_sha256(policy_path), "best_policy": file_sha256(best_path)},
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


def policy_run(name: str, weights: str, seed: int, key: str) -> PolicyRun:
    """The :class:`sfdqn.policy.PolicyRun` a stored run's ``weights`` file states."""
    from sfdqn.policy import PolicyRun

    return PolicyRun(name=Path(name).name, weights=weights, seed=seed, key=key)  # type: ignore[arg-type]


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

    Intact: the record passes :func:`read_record`, both policy files load (their checksums
    hold, their weights are finite) and each is the file the record names by SHA-256 (a valid
    policy of another run under this name is refused). A missing file, or a record of another
    key, is absent.

    Args:
        store: The results folder.
        name: The run's name in the store.
        key: Its key (:func:`sfdqn.experiments.stages.training_key`).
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
        seed = meta.get("seed")
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise ValueError(f"{path}: training record names no seed (got {seed!r})")
        SFDQNPolicy.load(policy_path, run=policy_run(name, "final", seed, key))
        SFDQNPolicy.load(best_path, run=policy_run(name, "best", seed, key))
        named = meta.get("files")
        if not isinstance(named, dict):
            raise ValueError(f"{path}: training record names no policy files (an older record)")
        for role, file in (("policy", policy_path), ("best_policy", best_path)):
            if named.get(role) != file_sha256(file):
                raise ValueError(
                    f"{file}: not the policy file its record names (SHA-256 differs: swapped, "
                    "copied over or edited)"
                )
    except ValueError as exc:
        if report:
            recompute_notice(exc)
        return None
    return TrainRecord(name, curves, meta, policy_path, best_path)
