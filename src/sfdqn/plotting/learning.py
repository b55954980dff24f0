"""Figures of chapters 5 and 6: loss, precision learning curves (Fig. 6), per-class precision.

Also the share of greedy actions over training.

Functions take :class:`sfdqn.dqn.TrainHistory` objects (or anything with the same attributes:
``eval_steps``, ``precision``, ``true_precision``, ``class_precision``, ``action_counts``,
``loss``) and return a :class:`matplotlib.figure.Figure`. Torch is not imported here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

__all__ = [
    "curve_band",
    "plot_action_counts",
    "plot_class_precision",
    "plot_learning_curves",
    "plot_loss",
]

_CLASS_NAMES = ("below band", "in band", "above band")


def curve_band(
    histories: Sequence[Any], which: str = "precision"
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Steps, mean, min and max across seeds of one curve (``precision`` or ``true_precision``).

    All histories must share their evaluation steps (same E and M).
    """
    if not histories:
        raise ValueError("need at least one history")
    steps = np.asarray(histories[0].eval_steps)
    for h in histories[1:]:
        if not np.array_equal(np.asarray(h.eval_steps), steps):
            raise ValueError("histories have different evaluation steps")
    values = np.stack([np.asarray(getattr(h, which), dtype=np.float64) for h in histories])
    return steps, np.nanmean(values, axis=0), np.nanmin(values, axis=0), np.nanmax(values, axis=0)


def plot_learning_curves(
    runs: Mapping[str, Sequence[Any]],
    which: Sequence[str] = ("precision", "true_precision"),
    references: Mapping[str, float] | None = None,
    figsize: tuple[float, float] = (11.0, 3.6),
) -> Figure:
    """The paper's Fig. 6: precision every E steps, mean (line) and min-max (band) across seeds.

    Args:
        runs: Model name -> histories of its seeds (e.g. ``{"2-conv": [...], "10-conv": [...]}``).
        which: One panel per curve: ``precision`` (the paper's), ``true_precision``.
        references: Horizontal reference lines, e.g. ``{"random": 0.33, "oracle": 0.98}``.
        figsize: Figure size, inches.
    """
    fig, axes = plt.subplots(1, len(which), figsize=figsize, layout="constrained", squeeze=False)
    for ax, curve in zip(axes[0], which, strict=True):
        for name, histories in runs.items():
            steps, mean, low, high = curve_band(histories, curve)
            (line,) = ax.plot(steps, mean, label=f"{name} (n={len(histories)})")
            ax.fill_between(steps, low, high, color=line.get_color(), alpha=0.2, linewidth=0)
        for label, value in (references or {}).items():
            ax.axhline(value, linestyle="--", linewidth=1, color="0.4")
            ax.annotate(
                label,
                (1.0, value),
                xycoords=("axes fraction", "data"),
                ha="right",
                va="bottom",
                fontsize=8,
                color="0.3",
            )
        ax.set_xlabel("time step")
        ax.set_ylabel(curve.replace("_", " "))
        ax.set_ylim(0.0, 1.0)
        ax.legend(loc="lower right", fontsize=8)
    return fig


def _smooth(x: NDArray[np.float64], window: int) -> NDArray[np.float64]:
    if window <= 1 or len(x) < window:
        return x
    kernel = np.ones(window) / window
    return np.convolve(x, kernel, mode="valid")


def plot_loss(
    runs: Mapping[str, Sequence[Any]],
    window: int = 100,
    figsize: tuple[float, float] = (6.0, 3.4),
) -> Figure:
    """TD loss per time step (moving average over ``window`` steps), one line per run."""
    fig, ax = plt.subplots(figsize=figsize, layout="constrained")
    for name, histories in runs.items():
        for i, h in enumerate(histories):
            loss = _smooth(np.asarray(h.loss, dtype=np.float64), window)
            steps = np.arange(len(loss)) + min(window, len(h.loss))
            ax.plot(
                steps,
                loss,
                linewidth=1,
                label=name if i == 0 else None,
                color=f"C{list(runs).index(name)}",
                alpha=0.8,
            )
    ax.set_xlabel("time step")
    ax.set_ylabel(f"loss (Eq. 6), mean of {window} steps")
    ax.set_yscale("log")
    ax.legend(fontsize=8)
    return fig


def plot_class_precision(
    history: Any, ax: Axes | None = None, figsize: tuple[float, float] = (6.0, 3.4)
) -> Figure:
    """Paper precision of one run for states below, in and above the band, over time."""
    if ax is None:
        fig, ax = plt.subplots(figsize=figsize, layout="constrained")
    else:
        fig = ax.figure
    values = np.asarray(history.class_precision)
    for k, name in enumerate(_CLASS_NAMES):
        ax.plot(history.eval_steps, values[:, k], label=name)
    ax.set_xlabel("time step")
    ax.set_ylabel("precision")
    ax.set_ylim(0.0, 1.0)
    ax.legend(fontsize=8)
    return fig


def plot_action_counts(
    history: Any,
    action_labels: Sequence[str] | None = None,
    figsize: tuple[float, float] = (6.0, 3.4),
) -> Figure:
    """Share of test states given each greedy action, over time (a stacked area)."""
    counts = np.asarray(history.action_counts, dtype=np.float64)
    shares = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1.0)
    labels = action_labels or [f"a={a}" for a in range(counts.shape[1])]
    fig, ax = plt.subplots(figsize=figsize, layout="constrained")
    ax.stackplot(history.eval_steps, shares.T, labels=labels)
    ax.set_xlabel("time step")
    ax.set_ylabel("share of test states")
    ax.set_ylim(0.0, 1.0)
    ax.legend(fontsize=7, ncol=3, loc="upper right")
    return fig
