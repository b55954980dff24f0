"""Seeds: one integer per run, split into named, independent child streams. Chapters 4-6.

A run is reproducible from one integer ``seed``. Each consumer (dataset collection, the split,
network initialisation, the sampling plan of Algorithm 2, ...) draws from its own child stream,
derived from ``seed`` and the consumer's *name* with :class:`numpy.random.SeedSequence`. Adding a
new consumer therefore never changes the numbers another consumer sees.

Torch is imported lazily, so ``import sfdqn.seeding`` stays cheap.
"""

from __future__ import annotations

import hashlib
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import torch

__all__ = ["child_seed", "child_seeds", "configure_torch", "rng", "torch_generator"]

_KEY_BYTES = 4
"""Bytes of the name's SHA-256 used as the SeedSequence spawn key (32 bits)."""


def _check_seed(seed: int) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def _sequence(seed: int, name: str) -> np.random.SeedSequence:
    if not isinstance(name, str) or not name:
        raise ValueError(f"stream name must be a non-empty string, got {name!r}")
    key = int.from_bytes(hashlib.sha256(name.encode()).digest()[:_KEY_BYTES], "little")
    return np.random.SeedSequence(entropy=_check_seed(seed), spawn_key=(key,))


def rng(seed: int, name: str) -> np.random.Generator:
    """The NumPy generator of the child stream ``name`` of ``seed``."""
    return np.random.default_rng(_sequence(seed, name))


def child_seed(seed: int, name: str) -> int:
    """A 63-bit integer seed for the child stream ``name`` of ``seed`` (for torch, say)."""
    return int(_sequence(seed, name).generate_state(1, np.uint64)[0] >> np.uint64(1))


def child_seeds(seed: int, names: list[str] | tuple[str, ...]) -> dict[str, int]:
    """:func:`child_seed` for several names at once, as a dict."""
    return {name: child_seed(seed, name) for name in names}


def torch_generator(seed: int, name: str, device: str = "cpu") -> torch.Generator:
    """A ``torch.Generator`` seeded from the child stream ``name`` of ``seed``."""
    import torch

    gen = torch.Generator(device=device)
    gen.manual_seed(child_seed(seed, name))
    return gen


def configure_torch(num_threads: int | None = None, *, deterministic: bool = True) -> int:
    """Set torch's intra-op thread count and determinism switches; return the thread count.

    Same seed and same thread count give bit-identical CPU training; another thread count
    changes the low digits (reductions are split differently), so record the returned count
    with every run.

    Args:
        num_threads: Intra-op threads; ``None`` keeps torch's current setting.
        deterministic: Ask torch for deterministic algorithms (``warn_only`` so that an op
            without a deterministic variant warns instead of failing) and disable cuDNN
            autotuning.
    """
    import torch

    if num_threads is not None:
        if num_threads < 1:
            raise ValueError(f"num_threads must be >= 1, got {num_threads}")
        torch.set_num_threads(int(num_threads))
    if deterministic:
        torch.use_deterministic_algorithms(True, warn_only=True)
        torch.backends.cudnn.benchmark = False
    return torch.get_num_threads()
