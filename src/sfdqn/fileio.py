"""Atomic file writes: a crash never leaves a half-written file under the real name.

Every file the package writes (datasets, checkpoints, policies, results) goes through
:func:`atomic_write`: the content goes to a temporary file in the target's folder, is flushed to
disk, and is renamed over the target in one step.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_write"]


def atomic_write(
    path: str | os.PathLike[str], write: Callable[[IO[Any]], object], *, text: bool = False
) -> Path:
    """Write a file atomically.

    Args:
        path: The target; its folder is created if missing.
        write: Called with the open temporary file (binary, or text with ``text=True``).
        text: Open the temporary file in text mode (UTF-8).

    Returns:
        The target path.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(
            fd, "w" if text else "wb", **({"encoding": "utf-8"} if text else {})
        ) as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        Path(tmp).chmod(0o644)
        Path(tmp).replace(path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
