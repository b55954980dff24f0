"""How a run executes, apart from what it computes: threads, engine, kernels, chunks. Chapter 5.

The scientific configs (:class:`~sfdqn.dqn.DQNConfig`, :class:`~sfdqn.networks.NetworkConfig`,
...) say what Algorithm 2 computes; :class:`RuntimeConfig` says how fast it runs. None of these
knobs is the paper's, and none changes the algorithm, but several change the low digits of the
weights (the order of float32 sums), so a stored run records its runtime and is keyed by it.
The assumptions tables of appendices A and B list the science only and point here.

:func:`sfdqn.dqn.measure_step_seconds` times a timeStep under a runtime.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np

from sfdqn.config import check_bools, check_ints

__all__ = ["ENGINES", "RuntimeConfig", "flushes_denormals", "run_settings"]

ENGINES: tuple[str, ...] = ("auto", "torch", "numba")
"""``RuntimeConfig.engine`` values: ``auto`` resolves to ``numba`` or ``torch``."""

_BACKENDS: tuple[str, ...] = ("auto", "native", "onednn")


@dataclass(frozen=True)
class RuntimeConfig:
    """Runtime knobs of a training run (speed only: the algorithm is the same).

    Attributes:
        num_threads: Torch intra-op threads for the run, and the cap on the BLAS threads the
            ``numba`` engine's products use; ``None`` keeps the process settings. Default 1:
            the networks are small and batches tiny, a second thread costs more in
            synchronisation than it saves (``benchmarks/bench_train.py``) and it leaves a core
            for another run. Results depend on the thread count in the low digits.
        engine: How the updates of a C-window run (:mod:`sfdqn.engines`). ``torch``: autograd,
            the reference (and the only engine on CUDA). ``numba``: the per-unit step (or the
            minibatch's mean gradient), its gradient and Adam compiled, all the timeSteps of a
            C-window in one call. ``auto``: ``numba`` on the CPU but for minibatch updates of
            ``shallow_literal`` (:func:`sfdqn.engines.resolve_engine`), ``torch`` on CUDA.
            Measured on the 2-core CPU (benchmarks README): a 2-conv per-unit timeStep in about
            1 ms compiled against 18-32 ms with autograd; a 2-conv minibatch timeStep in 0.6
            against 2.1 ms.
        conv_backend: Convolution kernels of the ``torch`` engine's updates. ``native``:
            torch's own CPU convolutions. ``onednn``: oneDNN with channels-last weights.
            ``auto``: ``onednn`` for minibatch updates of every model but ``shallow``,
            ``native`` otherwise (and on CUDA). Measured in interleaved A/B runs: at batches of
            1-10 oneDNN's per-call overhead dominates (native 1.2-1.5x faster) while deep
            minibatch steps run 1.25x faster with oneDNN. Evaluations and the TD targets of a
            C-window (batches without gradients) always use oneDNN.
        eval_chunk: States per forward pass in an evaluation, and units per pass of a
            C-window's TD targets; 0 = all at once. Default 256: chunks that fit the cache ran
            about 2x faster than one pass over thousands of states.
        checkpoint_every: timeSteps between checkpoints when a checkpoint path is given.
            Default 1,000.
        flush_denormal: ``torch.set_flush_denormal(True)`` for the run: denormal numbers in
            Adam's moments slowed the CPU 2.6x; the loss was unchanged to 7 digits.
    """

    num_threads: int | None = 1
    engine: Literal["auto", "torch", "numba"] = "auto"
    conv_backend: Literal["auto", "native", "onednn"] = "auto"
    eval_chunk: int = 256
    checkpoint_every: int = 1_000
    flush_denormal: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.num_threads, np.integer):  # a NumPy int is stored as an int
            object.__setattr__(self, "num_threads", int(self.num_threads))
        if self.num_threads is not None and (
            isinstance(self.num_threads, bool)
            or not isinstance(self.num_threads, int)
            or self.num_threads < 1
        ):
            raise ValueError(
                f"RuntimeConfig.num_threads must be None or an int >= 1, got {self.num_threads!r}"
            )
        if self.engine not in ENGINES:
            raise ValueError(f"unknown engine {self.engine!r}: choose one of {ENGINES}")
        if self.conv_backend not in _BACKENDS:
            raise ValueError(
                f"unknown conv_backend {self.conv_backend!r}: choose one of {_BACKENDS}"
            )
        check_ints(self, "eval_chunk", low=0)
        check_ints(self, "checkpoint_every", low=1)
        check_bools(self, "flush_denormal")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (for checkpoints and run records)."""
        return asdict(self)


@contextmanager
def run_settings(runtime: RuntimeConfig) -> Iterator[None]:
    """Apply the run's thread counts and denormal flushing; restore what was there on exit.

    ``num_threads`` caps torch's threads and those of the BLAS libraries loaded in the process
    (the compiled engine's matrix products call SciPy's OpenBLAS, loaded here first).
    """
    import scipy.linalg.cython_blas  # noqa: F401  (the BLAS the compiled engine calls)
    import torch
    from threadpoolctl import threadpool_limits

    threads, flushes = torch.get_num_threads(), flushes_denormals()
    limits = None
    try:
        if runtime.num_threads is not None:
            # BLAS limits first, torch last: a BLAS library on torch's OpenMP runtime would
            # otherwise record (and restore) torch's new count as its "original"
            limits = threadpool_limits(limits=runtime.num_threads, user_api="blas")
            torch.set_num_threads(runtime.num_threads)
        if runtime.flush_denormal:
            torch.set_flush_denormal(True)
        yield
    finally:
        if limits is not None:
            limits.restore_original_limits()
        torch.set_num_threads(threads)
        torch.set_flush_denormal(flushes)


def flushes_denormals() -> bool:
    """Whether the CPU currently flushes denormal floats to zero (torch has no getter)."""
    import torch

    tiny = torch.tensor([1e-39], dtype=torch.float32)  # below float32's smallest normal
    return bool((tiny * 1.0).item() == 0.0)
