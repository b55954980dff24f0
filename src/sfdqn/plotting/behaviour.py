"""Figures of chapter 4: the action subsets and the offline dataset (Sec. III-C, Fig. 6)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from numpy.typing import NDArray

from sfdqn.actions import NUM_ACTIONS, joint_steps
from sfdqn.config import RewardConfig
from sfdqn.plotting import FONT_SIZE, PAGE_WIDTH

__all__ = [
    "action_labels",
    "plot_action_distribution",
    "plot_action_effects",
    "plot_contact_rate_distribution",
    "plot_example_frames",
    "plot_subset_map",
]

_SIGN = {-1: "-", 0: "0", 1: "+"}


def action_labels() -> list[str]:
    """Labels "a: (j3, j4)" of the 9 actions, e.g. ``"8: (+,+)"``."""
    out = []
    for a in range(NUM_ACTIONS):
        s3, s4 = joint_steps(a)
        out.append(f"{a}: ({_SIGN[s3]},{_SIGN[s4]})")
    return out


def plot_action_effects(
    analytic_mm: NDArray[np.float64],
    tested: NDArray[np.float64],
) -> Figure:
    """Effect of each action by analysis (penetration change) and by tests (ContactRate change).

    Args:
        analytic_mm: Change of penetration per action, mm, shape (9,).
        tested: Change of ContactRate per action from many states, shape (n, 9).
    """
    fig, (ax1, ax2) = plt.subplots(
        2, 1, figsize=(PAGE_WIDTH, 6.0), layout="constrained", sharex=True
    )
    x = np.arange(NUM_ACTIONS)
    ax1.bar(x, analytic_mm, color="tab:blue")
    ax1.set_title("by analysis: change of penetration")
    ax1.set_ylabel("mm")
    ax2.boxplot(tested, positions=x, widths=0.6, showfliers=False)
    ax2.plot(x, tested.mean(axis=0), "o", color="tab:red", label="mean")
    ax2.set_title(f"by tests: change of ContactRate ({tested.shape[0]} states)")
    ax2.set_ylabel("ContactRate")
    ax2.legend(fontsize=FONT_SIZE - 1)
    for ax in (ax1, ax2):
        ax.axhline(0, color="k", lw=0.8)
    ax2.set_xticks(x, action_labels(), rotation=45, fontsize=FONT_SIZE - 1)
    ax2.set_xlabel("action: (joint 3, joint 4)")
    return fig


def plot_subset_map(
    q3: NDArray[np.float64],
    q4: NDArray[np.float64],
    classes: NDArray[np.int64],
    actions: tuple[int, ...] = (6, 3, 2),
) -> Figure:
    """How the class of an action depends on the arm's pose.

    Args:
        q3: Joint 3 angles of the grid, rad, shape (n3,).
        q4: Joint 4 angles of the grid, rad, shape (n4,).
        classes: Class per pose and action, shape (n4, n3, 9): +1 A_ic, 0 A_uc, -1 A_dc.
        actions: Which actions to show, one panel each.
    """
    cmap = ListedColormap(["tab:blue", "0.85", "tab:red"])
    fig, axes = plt.subplots(
        1, len(actions), figsize=(PAGE_WIDTH, 2.9), layout="constrained", sharey=True
    )
    labels = action_labels()
    for k, (ax, a) in enumerate(zip(np.atleast_1d(axes), actions, strict=True)):
        im = ax.pcolormesh(q3, q4, classes[:, :, a], cmap=cmap, vmin=-1.5, vmax=1.5, shading="auto")
        ax.set_title(f"action {labels[a]}")
        ax.set_xlabel("joint 3 (rad)")
        if k == 0:
            ax.set_ylabel("joint 4 (rad)")
    cbar = fig.colorbar(im, ax=axes, ticks=[-1, 0, 1])
    cbar.ax.set_yticklabels(["decrease", "unchanged", "increase"])
    return fig


def plot_action_distribution(
    actions: NDArray[np.int64], complete_rule: NDArray[np.bool_]
) -> Figure:
    """The paper's Fig. 6: how often each action was taken, split by the rule that chose it."""
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH, 3.3), layout="constrained")
    x = np.arange(NUM_ACTIONS)
    part = np.bincount(actions[~complete_rule], minlength=NUM_ACTIONS)
    comp = np.bincount(actions[complete_rule], minlength=NUM_ACTIONS)
    ax.bar(x, part, label="partial random rule")
    ax.bar(x, comp, bottom=part, label="complete random rule")
    ax.axhline(len(actions) / NUM_ACTIONS, color="k", ls=":", lw=1, label="even")
    ax.set_xticks(x, action_labels(), rotation=45, fontsize=FONT_SIZE - 1)
    ax.set_ylabel("units")
    ax.legend(fontsize=FONT_SIZE - 1)
    return fig


def plot_contact_rate_distribution(
    contact_rates: NDArray[np.float64],
    rewards: NDArray[np.float64],
    reward_cfg: RewardConfig = RewardConfig(),
) -> Figure:
    """Histogram of ContactRate of the dataset's states, and the share of each reward."""
    fig, (ax1, ax2) = plt.subplots(
        1, 2, figsize=(PAGE_WIDTH, 3.3), layout="constrained", gridspec_kw={"width_ratios": [3, 1]}
    )
    top = max(60.0, float(np.max(contact_rates)) * 1.05)
    ax1.hist(contact_rates, bins=np.linspace(0, top, 61), color="tab:blue")
    ax1.axvspan(reward_cfg.cr_min, reward_cfg.cr_max, color="tab:green", alpha=0.2, label="band")
    ax1.set_xlabel("ContactRate of s")
    ax1.set_ylabel("units")
    ax1.legend(fontsize=FONT_SIZE - 1)
    values, counts = np.unique(rewards, return_counts=True)
    ax2.bar([f"{v:g}" for v in values], counts / counts.sum())
    ax2.set_xlabel("reward (Eq. 2)")
    ax2.set_ylabel("share of units")
    return fig


def plot_example_frames(images: NDArray[np.uint8], contact_rates: NDArray[np.float64]) -> Figure:
    """A row of 64x48 tactile images with their ContactRate."""
    n = len(images)
    width = min(PAGE_WIDTH, 2.2 * n)
    fig, axes = plt.subplots(1, n, figsize=(width, width / n * 0.75 + 0.6), layout="constrained")
    for ax, img, cr in zip(np.atleast_1d(axes), images, contact_rates, strict=True):
        ax.imshow(img, cmap="gray", vmin=0, vmax=255)
        ax.set_title(f"ContactRate\n{cr:.1f}", fontsize=FONT_SIZE - 1)
        ax.set_xticks([])
        ax.set_yticks([])
    return fig
