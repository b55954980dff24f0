"""Figures of chapters 1 and 2: the image pipeline (Sec. III-A, Fig. 2) and the reward (Eq. 2)."""

from __future__ import annotations

import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from sfdqn.config import RewardConfig
from sfdqn.plotting import FONT_SIZE, PAGE_WIDTH
from sfdqn.reward import reward as eq2_reward

__all__ = ["plot_image_process", "plot_rate_vs_position", "plot_reward", "plot_threshold_sweep"]


def _rgb(frame: NDArray[np.uint8]) -> NDArray[np.uint8]:
    return frame[..., ::-1]  # BGR -> RGB for display


def plot_image_process(
    frame: NDArray[np.uint8],
    background_frame: NDArray[np.uint8],
    outline: NDArray[np.uint8],
    zone: NDArray[np.float64],
    contact_rate: float,
) -> Figure:
    """The paper's Fig. 2 rebuilt from real frames.

    Panels: (a) contact frame, (b) background, (c) outline, (d) sensitive zone.

    Args:
        frame: A BGR contact frame, (480, 640, 3).
        background_frame: The BGR no-contact frame, (480, 640, 3).
        outline: The threshold-filtered subtraction image, (48, 64).
        zone: The sensitive-zone map, (480, 640), NaN where unprobed.
        contact_rate: ContactRate of ``frame``, shown in panel (c).
    """
    fig, grid = plt.subplots(2, 2, figsize=(PAGE_WIDTH, 5.4), layout="constrained")
    axes = grid.ravel()
    axes[0].imshow(_rgb(frame))
    axes[0].set_title("(a) contact frame")
    axes[1].imshow(_rgb(background_frame))
    axes[1].set_title("(b) background")
    axes[2].imshow(outline > 0, cmap="gray", interpolation="nearest")
    axes[2].set_title(f"(c) outline (64x48), ContactRate {contact_rate:.1f}")
    im = axes[3].imshow(zone, cmap="magma")
    axes[3].set_title("(d) sensitive zone")
    fig.colorbar(im, ax=axes[3], label="mean |gray - background|")
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    return fig


def plot_threshold_sweep(
    thresholds: NDArray[np.integer],
    rates: NDArray[np.float64],
    off_contact: NDArray[np.float64],
    chosen: int,
    reward_cfg: RewardConfig = RewardConfig(),
) -> Figure:
    """ContactRate of real presses against the threshold, with the noise floor and the band.

    Args:
        thresholds: Thresholds, shape (k,).
        rates: ContactRate of each press at each threshold, shape (k, n).
        off_contact: ContactRate contributed by pixels away from the contact, shape (k,).
        chosen: The threshold in use.
        reward_cfg: The desired band (Sec. IV-C).
    """
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH, 4), layout="constrained")
    lo, med, hi = np.percentile(rates, [0, 50, 100], axis=1)
    ax.fill_between(thresholds, lo, hi, alpha=0.25, label="real presses: min-max")
    ax.plot(thresholds, med, marker="o", label="real presses: median")
    ax.plot(thresholds, off_contact, marker="s", color="0.4", label="away from contact (noise)")
    ax.axhspan(reward_cfg.cr_min, reward_cfg.cr_max, color="tab:green", alpha=0.15, label="band")
    ax.axvline(chosen, color="k", ls="--", lw=1, label=f"chosen threshold = {chosen}")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("threshold (grey levels)")
    ax.set_ylabel("ContactRate (per mille)")
    ax.legend(fontsize=FONT_SIZE - 1)
    return fig


def plot_reward(
    contact_rates: NDArray[np.float64],
    rewards: NDArray[np.float64],
    reward_cfg: RewardConfig = RewardConfig(),
    label: str = "real presses",
) -> Figure:
    """Eq. 2 as a step function over ContactRate, with observed states marked on it."""
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH, 3.2), layout="constrained")
    x = np.linspace(0, max(100.0, float(np.max(contact_rates)) * 1.2), 2001)
    y = eq2_reward(x, reward_cfg)
    ax.plot(x, y, color="k", lw=1.5, label="Eq. 2")
    ax.scatter(contact_rates, rewards, color=mpl.colormaps["tab10"](1), zorder=3, label=label)
    ax.axvline(reward_cfg.cr_ideal, color="tab:green", ls=":", label="cr_ideal")
    ax.set_xlabel("ContactRate of s' (per mille)")
    ax.set_ylabel("reward")
    ax.legend(fontsize=FONT_SIZE - 1)
    return fig


def plot_rate_vs_position(
    centers: NDArray[np.float64],
    rates: NDArray[np.float64],
    frame_size: tuple[int, int] = (640, 480),
) -> Figure:
    """ContactRate of each real press against its distance from the sensor's centre.

    The paper finds the sensor "very sensitive ... especially in the central area" and the edge
    "less sensitive" (Sec. V-D); this plots what the real presses say.

    Args:
        centers: Press centres (x, y) in frame pixels, shape (n, 2).
        rates: ContactRate of each press, shape (n,).
        frame_size: (width, height) of the frame, px.
    """
    cx, cy = frame_size[0] / 2, frame_size[1] / 2
    dist = np.hypot(centers[:, 0] - cx, centers[:, 1] - cy)
    fig, ax = plt.subplots(figsize=(6, 3.2), layout="constrained")
    ax.scatter(dist, rates)
    ax.set_xlabel("distance of the press from the frame centre (px)")
    ax.set_ylabel("ContactRate")
    return fig
