"""Atomic file writes and checksums of stored content. Chapters 4-12.

Every file the package writes (datasets, checkpoints, policies, results) goes through
:func:`atomic_write`: the content goes to a temporary file in the target's folder, is flushed to
disk, and is renamed over the target in one step. So a crash never leaves a half-written file
under the real name.

PyTorch's zip reader does not verify the CRCs of a file's records: a flipped bit in a tensor of
a ``.pt`` file loads silently. So every stored tensor file (policies, checkpoints, training
records; the datasets have their own checksum, :mod:`sfdqn.dataset`) carries a SHA-256 of its
content, computed when it is written (:func:`with_digest`) and checked when it is read
(:func:`verify_digest`). :func:`content_digest` hashes a canonical encoding of plain data
(tensors, NumPy arrays, numbers, strings, ``None``, lists, tuples and dicts of them): a tensor by
its dtype, shape and bytes, a dict by its items in a fixed order, a list and a tuple alike (a
tuple may come back from a file as either). The digest covers the values, not the file's bytes.
"""

from __future__ import annotations

import errno
import hashlib
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = [
    "CHECKSUM_KEY",
    "atomic_write",
    "content_digest",
    "nonfinite_entries",
    "verify_digest",
    "with_digest",
]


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

    Raises:
        OSError: ``ENOSPC``, "No space left on device", naming the file, where the write failed
            because the disk is full, whatever the writer's own message (torch's says
            ``unexpected pos``); the temporary file is removed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # the writer's pid in the name: a later run can tell a killed write's leftover from a
    # write in flight (sfdqn.experiments.store.Store.remove_stale_partial_files)
    fd, tmp = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp"
    )
    try:
        with os.fdopen(
            fd, "w" if text else "wb", **({"encoding": "utf-8"} if text else {})
        ) as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        Path(tmp).chmod(0o644)
        Path(tmp).replace(path)
    except BaseException as exc:
        written = Path(tmp).stat().st_size if Path(tmp).exists() else 0
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, Exception) and _disk_full(exc, path.parent, written):
            raise OSError(
                errno.ENOSPC, f"No space left on device while writing {path}", str(path)
            ) from exc
        raise
    return path


_MIN_FREE_BYTES = 1 << 20  # below a megabyte free after a failed write, the disk was full


def _disk_full(exc: Exception, folder: Path, written: int) -> bool:
    """Whether a failed write failed for want of space (``ENOSPC``, or a disk now full)."""
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return True
    if not isinstance(exc, RuntimeError | OSError):
        return False
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return False
    return free - written < _MIN_FREE_BYTES  # the removed temporary file freed `written`


CHECKSUM_KEY: str = "checksum"
"""The entry of a stored dict that holds the hex SHA-256 of the rest of it."""


def content_digest(obj: Any) -> str:
    """The hex SHA-256 of a canonical encoding of ``obj`` (plain data only).

    Raises:
        TypeError: ``obj`` holds something other than tensors, arrays, numbers, strings,
            ``None``, lists, tuples and dicts.
    """
    digest = hashlib.sha256()
    _feed(digest, obj)
    return digest.hexdigest()


def _feed(digest: Any, obj: Any) -> None:
    if _is_tensor(obj):
        import torch

        t = obj.detach().to("cpu").contiguous()
        digest.update(f"T|{t.dtype}|{tuple(t.shape)}|".encode())
        if t.numel():
            digest.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
    elif isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        digest.update(f"A|{a.dtype.str}|{a.shape}|".encode())
        digest.update(a.tobytes())
    elif obj is None:
        digest.update(b"N|")
    elif isinstance(obj, bool | np.bool_):
        digest.update(b"B|1|" if obj else b"B|0|")
    elif isinstance(obj, int | np.integer):
        digest.update(f"I|{int(obj)}|".encode())
    elif isinstance(obj, float | np.floating):
        digest.update(f"F|{float(obj).hex()}|".encode())
    elif isinstance(obj, str):
        data = obj.encode("utf-8")
        digest.update(f"S|{len(data)}|".encode())
        digest.update(data)
    elif isinstance(obj, Mapping):
        keys = sorted(obj, key=lambda k: (type(k).__name__, repr(k)))
        digest.update(f"D|{len(keys)}|".encode())
        for key in keys:
            _feed(digest, key)
            _feed(digest, obj[key])
    elif isinstance(obj, list | tuple):
        digest.update(f"L|{len(obj)}|".encode())
        for item in obj:
            _feed(digest, item)
    else:
        raise TypeError(f"cannot checksum a {type(obj).__name__}: not plain data")


def with_digest(obj: Mapping[str, Any]) -> dict[str, Any]:
    """``obj`` with :data:`CHECKSUM_KEY` set to the digest of its other entries."""
    body = {k: v for k, v in obj.items() if k != CHECKSUM_KEY}
    return {**body, CHECKSUM_KEY: content_digest(body)}


def verify_digest(obj: Any, path: str | os.PathLike[str], what: str) -> dict[str, Any]:
    """``obj`` without its checksum entry, after checking that the checksum holds.

    Args:
        obj: A dict read from ``path``.
        path: The file it was read from (for the message).
        what: What the file is, e.g. ``"policy file"``.

    Raises:
        ValueError: ``obj`` is not a dict, has no checksum, or its content does not match it;
            the message names ``path``.
    """
    path = Path(path)
    if not isinstance(obj, dict) or not isinstance(obj.get(CHECKSUM_KEY), str):
        raise ValueError(f"{path}: {what} without a checksum: not written by this version")
    body = {k: v for k, v in obj.items() if k != CHECKSUM_KEY}
    try:
        actual = content_digest(body)
    except TypeError as exc:
        raise ValueError(f"{path}: {what} holds data of an unexpected kind: {exc}") from exc
    stored = obj[CHECKSUM_KEY]
    if actual != stored:
        raise ValueError(
            f"{path}: {what} fails its checksum (stored {stored[:12]}..., computed "
            f"{actual[:12]}...): the file was modified or corrupted"
        )
    return body


def nonfinite_entries(state: Mapping[str, Any], prefix: str = "") -> list[str]:
    """Names of the floating-point tensors (or numbers) in ``state`` holding NaN or inf.

    Nested dicts, lists and tuples are searched; their names are joined with dots.
    """
    bad: list[str] = []
    items = state.items() if isinstance(state, Mapping) else enumerate(state)
    for key, value in items:
        name = f"{prefix}{key}"
        if _is_tensor(value):
            if value.is_floating_point() and not bool(value.isfinite().all()):
                bad.append(name)
        elif isinstance(value, float):
            if not math.isfinite(value):
                bad.append(name)
        elif isinstance(value, Mapping | list | tuple):
            bad.extend(nonfinite_entries(value, f"{name}."))
    return bad


def _is_tensor(obj: Any) -> bool:
    """Whether ``obj`` is a torch tensor (without importing torch where it is not loaded)."""
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(obj, torch.Tensor)
