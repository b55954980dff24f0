"""Figures of chapter 3: the simulated youBot, surfaces, GelSight sensor and environment."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from sfdqn.config import RewardConfig
from sfdqn.plotting import FONT_SIZE, PAGE_WIDTH
from sfdqn.sim.youbot import ArmConfig, joint_positions, sensor_displacement_per_step

__all__ = [
    "plot_arm",
    "plot_benchmark",
    "plot_contact_model",
    "plot_held_out_gain",
    "plot_rate_vs_penetration",
    "plot_rollout",
    "plot_sim_vs_real",
    "plot_surfaces",
]


def _rgb(frame: NDArray[np.uint8]) -> NDArray[np.uint8]:
    return frame[..., ::-1]  # BGR -> RGB for display


def _no_ticks(ax) -> None:
    ax.set_xticks([])
    ax.set_yticks([])


def plot_arm(cfg: ArmConfig = ArmConfig(), paper: ArmConfig | None = None) -> Figure:
    """The arm in its nominal pose, and what one action step moves at the sensor.

    Args:
        cfg: The arm (default step ``delta``).
        paper: The paper's preset, drawn as a second table row.
    """
    fig, (ax, tab) = plt.subplots(
        2, 1, figsize=(PAGE_WIDTH, 6.6), layout="constrained", height_ratios=(1.5, 1)
    )
    q = (cfg.q2, cfg.q3_nominal, cfg.q4_nominal)
    pts = joint_positions(*q, cfg) * 1000.0
    ax.plot(pts[:, 0], pts[:, 1], "-o", color="0.3", lw=3)
    for i, name in enumerate(("joint 2", "joint 3", "joint 4", "joint 5")):
        ax.annotate(name, pts[i], textcoords="offset points", xytext=(6, 6))
    ax.plot(
        pts[-1, 0] + np.array([-9.45, 9.45]),
        [pts[-1, 1]] * 2,
        color="tab:green",
        lw=4,
        label="gel (18.9 mm)",
    )
    for d3, d4, colour, label in (
        (1, 0, "tab:red", "joint 3 +50 delta"),
        (0, 1, "tab:blue", "joint 4 +50 delta"),
    ):
        moved = (
            joint_positions(q[0], q[1] + 50 * d3 * cfg.delta, q[2] + 50 * d4 * cfg.delta, cfg)
            * 1000.0
        )
        ax.plot(moved[:, 0], moved[:, 1], "--", color=colour, lw=1, label=label)
    ax.set_aspect("equal")
    ax.set_xlabel("x along travel (mm)")
    ax.set_ylabel("z (mm)")
    ax.set_title("youBot joints 2-5 and the sensor, nominal pose")
    ax.legend(loc="lower left", fontsize=FONT_SIZE - 1)
    rows, labels = [], []
    for name, arm in (("default", cfg), ("paper", paper)):
        if arm is None:
            continue
        moves = sensor_displacement_per_step(arm)
        for joint, (dx, dz, dtilt) in moves.items():
            rows.append([f"{arm.delta:g}", joint, f"{dx:+.3f}", f"{dz:+.3f}", f"{dtilt:+.2f}"])
            labels.append(name)
    tab.axis("off")
    table = tab.table(
        cellText=rows,
        rowLabels=labels,
        colLabels=["delta (rad)", "+delta on", "dx (mm)", "dz (mm)", "dtilt (mrad)"],
        loc="center",
    )
    table.auto_set_font_size(False)
    table.set_fontsize(FONT_SIZE - 1)
    table.scale(1, 1.5)
    tab.set_title("one action step at the sensor")
    return fig


def plot_surfaces(
    profiles: Mapping[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
) -> Figure:
    """Height profiles along the travel direction, one panel per surface kind.

    Args:
        profiles: ``kind -> (x, z)`` in mm (the centre line, texture included).
    """
    n = len(profiles)
    fig, axes = plt.subplots(n, 1, figsize=(PAGE_WIDTH, 1.3 * n), layout="constrained", sharex=True)
    for ax, (kind, (x, z)) in zip(np.atleast_1d(axes), profiles.items(), strict=True):
        ax.plot(x, z, lw=1)
        ax.set_ylabel(f"{kind}\nz (mm)")
    np.atleast_1d(axes)[-1].set_xlabel("x along travel (mm)")
    return fig


def plot_contact_model(
    indentation: NDArray, displacement: NDArray, gray_change: NDArray, frame: NDArray[np.uint8]
) -> Figure:
    """The stages of the sensor model for one contact.

    Args:
        indentation: Geometric indentation ``p``, mm, (rows, cols).
        displacement: Gel displacement after the elastic spread ``w``, mm, (rows, cols).
        gray_change: Gray-level change of the optical response, (rows, cols).
        frame: The rendered BGR frame, (480, 640, 3).
    """
    fig, grid = plt.subplots(2, 2, figsize=(PAGE_WIDTH, 5.4), layout="constrained")
    axes = grid.ravel()
    for ax, data, title, cmap in (
        (axes[0], indentation, "indentation p (mm)", "viridis"),
        (axes[1], displacement, "after elastic spread w (mm)", "viridis"),
        (axes[2], gray_change, "gray change (grey levels)", "coolwarm"),
    ):
        lim = np.abs(data).max() or 1.0
        im = ax.imshow(data, cmap=cmap, vmin=-lim if cmap == "coolwarm" else 0, vmax=lim)
        fig.colorbar(im, ax=ax, shrink=0.8)
        ax.set_title(title)
        _no_ticks(ax)
    axes[3].imshow(_rgb(frame))
    axes[3].set_title("rendered frame")
    _no_ticks(axes[3])
    return fig


def plot_sim_vs_real(
    real_frames: Sequence[NDArray[np.uint8]],
    sim_frames: Sequence[NDArray[np.uint8]],
    real_rates: NDArray[np.float64],
    sim_rates: NDArray[np.float64],
) -> Figure:
    """Real ball presses above simulated ones, and ContactRate of sim against real.

    Args:
        real_frames: A few real BGR frames.
        sim_frames: The simulated frames of the same presses.
        real_rates: ContactRate of all compared real presses.
        sim_rates: ContactRate of their simulations.
    """
    n = len(real_frames)
    cell = PAGE_WIDTH / max(n, 1)
    fig = plt.figure(figsize=(PAGE_WIDTH, 2 * (0.75 * cell + 0.3) + 3.0), layout="constrained")
    grid = fig.add_gridspec(3, n, height_ratios=[0.75 * cell + 0.3] * 2 + [3.0])
    for i, (real, sim) in enumerate(zip(real_frames, sim_frames, strict=True)):
        for row, frame, name in ((0, real, "real"), (1, sim, "simulated")):
            ax = fig.add_subplot(grid[row, i])
            ax.imshow(_rgb(frame))
            ax.set_title(name, fontsize=FONT_SIZE - 1)
            _no_ticks(ax)
    ax = fig.add_subplot(grid[2, :])
    ax.scatter(real_rates, sim_rates, s=14)
    lim = max(real_rates.max(), sim_rates.max()) * 1.1
    ax.plot([0, lim], [0, lim], "k--", lw=1)
    ax.set_xlabel("ContactRate, real press")
    ax.set_ylabel("ContactRate, simulated\n(same radius)")
    ax.set_title("Eq. 1 at threshold 10")
    return fig


def plot_rate_vs_penetration(
    penetration: NDArray[np.float64],
    rates: Mapping[str, NDArray[np.float64]],
    reward_cfg: RewardConfig = RewardConfig(),
) -> Figure:
    """ContactRate against the deepest indentation, per surface, with the band of Eq. 2.

    Args:
        penetration: Penetrations, mm, shape (n,).
        rates: ``kind -> ContactRate`` of shape (n,) or (seeds, n) (mean and range drawn).
        reward_cfg: The band to shade.
    """
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH, 4), layout="constrained")
    for kind, r in rates.items():
        r = np.atleast_2d(r)
        line = ax.plot(penetration, r.mean(axis=0), label=kind)[0]
        if r.shape[0] > 1:
            ax.fill_between(
                penetration, r.min(axis=0), r.max(axis=0), color=line.get_color(), alpha=0.15
            )
    ax.axhspan(
        reward_cfg.cr_min, reward_cfg.cr_max, color="tab:green", alpha=0.15, label="band of Eq. 2"
    )
    ax.set_xlabel("deepest indentation (mm)")
    ax.set_ylabel("ContactRate")
    ax.legend(fontsize=FONT_SIZE - 1)
    return fig


def plot_press_vs_surface(
    real_frames: Sequence[NDArray[np.uint8]],
    ball_frames: Sequence[NDArray[np.uint8]],
    surface_frames: Sequence[NDArray[np.uint8]],
    rates: Sequence[tuple[float, float, float]],
    surface: str = "plank",
) -> Figure:
    """A real ball press, its simulation and a simulated surface contact at the same ContactRate.

    One column per press, three rows: the real frame, the simulated ball press of the same
    radius, and the contact with ``surface`` whose ContactRate matches the real press's
    (:func:`sfdqn.experiments.realism.surface_contact_at`). ``rates`` are each column's
    (real, ball, surface) ContactRates, shown in the titles.
    """
    n = len(real_frames)
    if not (n == len(ball_frames) == len(surface_frames) == len(rates)) or n == 0:
        raise ValueError("need as many ball and surface frames and rates as real frames (>= 1)")
    cell = PAGE_WIDTH / n
    fig, axes = plt.subplots(
        3, n, figsize=(PAGE_WIDTH, 3 * (0.75 * cell + 0.35)), layout="constrained", squeeze=False
    )
    names = ("real ball press", "simulated ball press", f"simulated {surface}")
    for i in range(n):
        for row, frame in enumerate((real_frames[i], ball_frames[i], surface_frames[i])):
            ax = axes[row, i]
            ax.imshow(_rgb(frame))
            ax.set_title(f"{names[row]}, CR {rates[i][row]:.1f}", fontsize=FONT_SIZE - 1)
            _no_ticks(ax)
    return fig


def plot_rollout(
    views: Sequence[NDArray[np.uint8]],
    contact_rates: NDArray[np.float64],
    rewards: NDArray[np.float64],
) -> Figure:
    """A short rollout: a few render views and the ContactRate trace.

    Args:
        views: RGB render views (``render_mode="rgb_array"``).
        contact_rates: ContactRate per step.
        rewards: Reward per step.
    """
    n = len(views)
    cols = 1  # one view a row: a view's text stays legible at the page's width
    rows = -(-n // cols) if n else 0
    aspect = views[0].shape[0] / views[0].shape[1] if n else 0.5
    view_h = PAGE_WIDTH / max(cols, 1) * aspect
    fig = plt.figure(figsize=(PAGE_WIDTH, rows * view_h + 2.8), layout="constrained")
    grid = fig.add_gridspec(rows + 1, cols, height_ratios=[view_h] * rows + [2.6])
    for i, view in enumerate(views):
        ax = fig.add_subplot(grid[i // cols, i % cols])
        ax.imshow(view)
        _no_ticks(ax)
    ax = fig.add_subplot(grid[rows, :])
    ax.plot(contact_rates, label="ContactRate")
    ax.plot(np.flatnonzero(rewards > 0), contact_rates[rewards > 0], ".", label="reward 10")
    ax.axhspan(RewardConfig().cr_min, RewardConfig().cr_max, color="tab:green", alpha=0.15)
    ax.set_xlabel("step")
    ax.set_ylabel("ContactRate")
    ax.legend(fontsize=FONT_SIZE - 1)
    return fig


def plot_benchmark(results: Mapping[str, float]) -> Figure:
    """Frames per second of each path (log scale).

    Args:
        results: ``path name -> frames (or units) per second``.
    """
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH, 3.2), layout="constrained")
    names = list(results)
    values = [results[k] for k in names]
    bars = ax.barh(
        names, values, color=["tab:gray" if k.startswith("taxim") else "tab:blue" for k in names]
    )
    ax.bar_label(bars, labels=[f"{v:,.1f}" for v in values], padding=3, fontsize=FONT_SIZE - 1)
    ax.set_xscale("log")
    ax.set_xlabel("per second, one core")
    ax.invert_yaxis()
    return fig


def plot_held_out_gain(held: Mapping[str, Any], band: tuple[float, float] = (20.0, 40.0)) -> Figure:
    """Simulated against real ContactRate per press, the gain fitted on one half of the presses.

    ``held`` is :func:`sfdqn.experiments.realism.held_out_gain`'s result.
    """
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH * 0.6, PAGE_WIDTH * 0.5), layout="constrained")
    lo = min(min(held[k]["real"] + held[k]["sim"]) for k in ("fit", "held_out"))
    hi = max(max(held[k]["real"] + held[k]["sim"]) for k in ("fit", "held_out"))
    ax.axhspan(*band, color="tab:green", alpha=0.12, label="band of Eq. 2")
    ax.plot([lo, hi], [lo, hi], color="gray", lw=0.8, ls="--", label="sim = real")
    ax.scatter(
        held["fit"]["real"],
        held["fit"]["sim"],
        facecolors="none",
        edgecolors="tab:blue",
        label=f"fitting half ({len(held['fit']['real'])})",
    )
    ax.scatter(
        held["held_out"]["real"],
        held["held_out"]["sim"],
        color="tab:orange",
        label=f"held-out half ({len(held['held_out']['real'])})",
    )
    ax.set_xlabel("ContactRate, real press")
    ax.set_ylabel("ContactRate, simulated press")
    ax.set_title(f"response gain {held['gain']:.3f}, fitted on one half", fontsize=FONT_SIZE)
    ax.legend(fontsize=FONT_SIZE - 1)
    return fig
