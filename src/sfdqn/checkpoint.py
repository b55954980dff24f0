"""Checkpoints of a training run: written atomically, read without executing code. Chapter 5.

A checkpoint holds tensors, numbers and strings only (``torch.load(weights_only=True)``), a
format tag, and a fingerprint of the run (config, runtime, seed, datasets) that a resume must
match.
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path
from typing import Any

import torch

from sfdqn.fileio import atomic_write

__all__ = ["CHECKPOINT_FORMAT", "CheckpointMismatchError", "load_checkpoint", "save_checkpoint"]

CHECKPOINT_FORMAT: str = "sfdqn-dqn-checkpoint-v2"
"""Tag stored in every checkpoint; anything else is refused. v2: the runtime is apart from the
science (:class:`sfdqn.runtime.RuntimeConfig`)."""


class CheckpointMismatchError(ValueError):
    """A checkpoint belongs to another run (config, runtime, seed or datasets differ)."""


def save_checkpoint(obj: dict[str, Any], path: str | os.PathLike[str]) -> None:
    """Write ``obj`` (plain data) with its format tag, atomically."""
    atomic_write(
        Path(path), lambda handle: torch.save({**obj, "format": CHECKPOINT_FORMAT}, handle)
    )


def load_checkpoint(path: str | os.PathLike[str], device: str = "cpu") -> dict[str, Any]:
    """Read a checkpoint of :func:`sfdqn.dqn.train` with ``torch.load(weights_only=True)``.

    Only tensors, numbers, strings and containers of them are accepted: a file holding any other
    pickled object (code that would run on loading) is refused.

    Raises:
        FileNotFoundError: No file at ``path``.
        ValueError: The file is not a plain-data sfdqn checkpoint of this format.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        ckpt = torch.load(path, map_location=device, weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, OSError, ValueError) as exc:
        raise ValueError(
            f"{path}: refused: not a plain-data checkpoint (weights_only load failed: "
            f"{str(exc).splitlines()[0]})"
        ) from exc
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path}: refused: not an sfdqn checkpoint (format {CHECKPOINT_FORMAT})")
    return ckpt
