"""Checkpoints of a training run: written atomically, read without executing code. Chapter 5.

A checkpoint holds tensors, numbers and strings only (``torch.load(weights_only=True)``), a
format tag, a fingerprint of the run (config, runtime, seed, datasets) that a resume must
match, and a SHA-256 of its content (:mod:`sfdqn.fileio`) that loading checks: PyTorch's zip
reader does not verify its records, and a flipped byte would make a resumed run diverge
silently from an uninterrupted one.

:func:`resume_run` continues a learner and its evaluation log from a checkpoint (refusing one
of another run); :func:`save_run` writes them.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import torch

from sfdqn.fileio import atomic_write, nonfinite_entries, verify_digest, with_digest
from sfdqn.greedy_precision import EvaluationLog

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.runtime import RuntimeConfig

__all__ = [
    "CHECKPOINT_FORMAT",
    "CheckpointError",
    "CheckpointMismatchError",
    "Resumable",
    "load_checkpoint",
    "resume_run",
    "run_fingerprint",
    "save_checkpoint",
    "save_run",
]

CHECKPOINT_FORMAT: str = "sfdqn-dqn-checkpoint-v3"
"""Tag stored in every checkpoint; anything else is refused. v2: the runtime is apart from the
science (:class:`sfdqn.runtime.RuntimeConfig`). v3: a SHA-256 of the content is stored with it
and checked on load."""

_LEARNER_KEYS: tuple[str, ...] = (
    "q_net",
    "target_net",
    "optimizer",
    "steps_done",
    "losses",
    "torch_rng_state",
)
_RUN_KEYS: tuple[str, ...] = ("curves", "best_step", "best_score", "best_state_dict")
_WEIGHTS: tuple[tuple[str, ...], ...] = (
    ("learner", "q_net"),
    ("learner", "target_net"),
    ("learner", "optimizer"),
    ("best_state_dict",),
)


class CheckpointError(ValueError):
    """A checkpoint cannot be resumed from: damaged, incomplete, or of another format."""


class CheckpointMismatchError(CheckpointError):
    """A checkpoint belongs to another run (config, runtime, seed or datasets differ)."""


class Recorded(Protocol):
    """A config with a JSON-able form (:class:`sfdqn.dqn.DQNConfig` is one)."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        ...


def run_fingerprint(
    cfg: Recorded,
    runtime: RuntimeConfig,
    engine: str,
    seed: int,
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    val_ds: OfflineDataset | None = None,
) -> str:
    """What a checkpoint must match to be resumed (engines differ in the low digits)."""
    return json.dumps(
        {
            "config": cfg.to_dict(),
            "runtime": runtime.to_dict(),
            "engine": engine,
            "seed": seed,
            "train": train_ds.checksum(),
            "test": test_ds.checksum(),
            "val": None if val_ds is None else val_ds.checksum(),
        },
        sort_keys=True,
    )


class Resumable(Protocol):
    """A learner a checkpoint can continue (:class:`sfdqn.dqn.OfflineDQN` is one)."""

    def state(self) -> dict[str, Any]:
        """Everything needed to continue (tensors, numbers and strings only)."""
        ...

    def load_state(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state`'s output."""
        ...


def save_run(
    path: str | os.PathLike[str], fingerprint: str, learner: Resumable, log: EvaluationLog
) -> None:
    """Checkpoint a run: its fingerprint, the learner's state and the evaluation log."""
    save_checkpoint({"fingerprint": fingerprint, "learner": learner.state(), **log.state()}, path)


def resume_run(
    path: str | os.PathLike[str], fingerprint: str, learner: Resumable
) -> EvaluationLog | None:
    """Continue ``learner`` from the checkpoint at ``path``; returns its evaluation log.

    None (and ``learner`` untouched) where there is no file at ``path``. The result of the
    resumed run is bit-identical to an uninterrupted one on the same device and thread count.

    Raises:
        CheckpointMismatchError: The checkpoint's fingerprint is not ``fingerprint``.
        CheckpointError: The checkpoint is damaged, incomplete, of another format, or does not
            fit the learner.
    """
    path = Path(path)
    if not path.exists():
        return None
    ckpt = load_checkpoint(path)
    if ckpt["fingerprint"] != fingerprint:
        raise CheckpointMismatchError(
            f"{path}: checkpoint of another run (config, runtime, seed or datasets "
            "differ); delete it or pass resume=False"
        )
    try:
        learner.load_state(ckpt["learner"])
        return EvaluationLog.from_checkpoint(ckpt)
    except (KeyError, RuntimeError, TypeError, ValueError) as exc:
        raise CheckpointError(
            f"{path}: checkpoint does not fit this run: {_one_line(exc)}"
        ) from exc


def _one_line(exc: BaseException) -> str:
    """The first line of an exception's message (its type when it has none)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def save_checkpoint(obj: dict[str, Any], path: str | os.PathLike[str]) -> None:
    """Write ``obj`` (plain data) with its format tag and checksum, atomically."""
    content = with_digest({**obj, "format": CHECKPOINT_FORMAT})
    atomic_write(Path(path), lambda handle: torch.save(content, handle))


def load_checkpoint(path: str | os.PathLike[str], device: str = "cpu") -> dict[str, Any]:
    """Read a checkpoint of :func:`sfdqn.dqn.train` with ``torch.load(weights_only=True)``.

    Only tensors, numbers, strings and containers of them are accepted: a file holding any other
    pickled object (code that would run on loading) is refused. The checksum must hold, the
    entries a resume reads must be there, and the weights, the optimiser's moments and the
    losses of the steps done must be finite.

    Raises:
        FileNotFoundError: No file at ``path``.
        CheckpointError: The file is not a plain-data sfdqn checkpoint of this format, fails
            its checksum, lacks an entry, or holds non-finite numbers; the message names it.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        ckpt = torch.load(path, map_location=device, weights_only=True)
    except Exception as exc:  # any failure to parse the file: damaged or not plain data
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CheckpointError(
            f"{path}: refused: not a plain-data checkpoint (weights_only load failed: {first})"
        ) from exc
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        found = ckpt.get("format") if isinstance(ckpt, dict) else None
        raise CheckpointError(
            f"{path}: refused: not an sfdqn checkpoint of format {CHECKPOINT_FORMAT}"
            + (f" (found {found})" if isinstance(found, str) else "")
        )
    try:
        ckpt = verify_digest(ckpt, path, "checkpoint")
    except ValueError as exc:
        raise CheckpointError(str(exc)) from exc
    _check_structure(ckpt, path)
    return ckpt


def _check_structure(ckpt: dict[str, Any], path: Path) -> None:
    """The entries a resume reads are there, of the right kind, and finite."""
    learner = ckpt.get("learner")
    missing = [k for k in ("fingerprint", "learner", *_RUN_KEYS) if k not in ckpt]
    if isinstance(learner, dict):
        missing += [f"learner.{k}" for k in _LEARNER_KEYS if k not in learner]
    elif learner is not None:
        missing.append("learner (not a dict)")
    if missing:
        raise CheckpointError(f"{path}: checkpoint is incomplete: missing {', '.join(missing)}")
    if not isinstance(ckpt["fingerprint"], str):
        raise CheckpointError(f"{path}: checkpoint's fingerprint is not a string")
    for keys in _WEIGHTS:
        value: Any = ckpt
        for key in keys:
            value = value[key]
        if not isinstance(value, dict):
            raise CheckpointError(f"{path}: checkpoint entry {'.'.join(keys)} is not a dict")
        bad = nonfinite_entries(value, f"{'.'.join(keys)}.")
        if bad:
            raise CheckpointError(
                f"{path}: checkpoint holds NaN or infinite values in {', '.join(bad[:5])}"
            )
    losses, steps = learner["losses"], learner["steps_done"]
    if not isinstance(losses, torch.Tensor) or not isinstance(steps, int):
        raise CheckpointError(f"{path}: checkpoint's losses or steps_done are malformed")
    if not 0 <= steps <= losses.numel():
        raise CheckpointError(f"{path}: checkpoint's steps_done {steps} is out of range")
    if not bool(torch.isfinite(losses[:steps]).all()):
        raise CheckpointError(f"{path}: checkpoint holds NaN or infinite losses")
