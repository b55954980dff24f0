"""Figures of chapters 7, 8 and 10: closed-loop runs, the speed limit, ablations, the animation."""

from __future__ import annotations

import base64
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from sfdqn.config import RewardConfig
from sfdqn.intervals import Interval
from sfdqn.plotting import FONT_SIZE, PAGE_WIDTH

if TYPE_CHECKING:
    from sfdqn.actions import ActionSubsets
    from sfdqn.experiments.input_study.result import InputStudyResult
    from sfdqn.experiments.online import OnlineResult

__all__ = [
    "animation_html",
    "plot_closed_loop_traces",
    "plot_curves",
    "plot_input_study",
    "plot_learned_boundaries",
    "plot_network_inputs",
    "plot_online_study",
    "plot_real_frames",
    "plot_speed_limit",
    "plot_transfer",
    "write_animation_gif",
]


def plot_closed_loop_traces(
    traces: Mapping[str, NDArray[np.float64]],
    reward_cfg: RewardConfig = RewardConfig(),
    title: str = "",
) -> Figure:
    """ContactRate against time for several controllers on the same surface and seed."""
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH, 3.6), layout="constrained")
    for name, rates in traces.items():
        ax.plot(np.arange(1, len(rates) + 1), rates, lw=1.2, label=name)
    ax.axhspan(reward_cfg.cr_min, reward_cfg.cr_max, color="tab:green", alpha=0.15, label="band")
    ax.set_xlabel("step")
    ax.set_ylabel("ContactRate")
    ax.set_ylim(bottom=0)
    if title:
        ax.set_title(title)
    ax.legend(fontsize=FONT_SIZE - 1, ncol=3)
    return fig


def plot_speed_limit(
    x: NDArray[np.float64],
    shares: Mapping[str, NDArray[np.float64]],
    xlabel: str,
    spread: Mapping[str, NDArray[np.float64]] | None = None,
    ax: plt.Axes | None = None,
) -> Figure:
    """Share of steps in the band against a speed (base speed, or the finger's frequency)."""
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 3.6), layout="constrained")
    else:
        fig = ax.figure
    for name, y in shares.items():
        ax.plot(x, y, marker="o", label=name)
        if spread is not None and name in spread:
            ax.fill_between(x, y - spread[name], y + spread[name], alpha=0.15)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("share of steps in band")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=FONT_SIZE - 1)
    return fig


def plot_curves(
    x: NDArray[np.float64],
    curves: Mapping[str, NDArray[np.float64]],
    ylabel: str,
    xlabel: str = "timeStep",
    title: str = "",
) -> Figure:
    """Mean curves with a spread band, one per label: ``curves[name]`` has shape (seeds, K)."""
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH, 3.6), layout="constrained")
    for name, ys in curves.items():
        ys = np.atleast_2d(ys)
        mean = np.nanmean(ys, axis=0)
        ax.plot(x, mean, label=name)
        if ys.shape[0] > 1:
            lo, hi = np.nanmin(ys, axis=0), np.nanmax(ys, axis=0)
            ax.fill_between(x, lo, hi, alpha=0.15)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.legend(fontsize=FONT_SIZE - 1)
    return fig


def _strip(
    rates: Sequence[float], upto: int, width: int, height: int, cfg: RewardConfig
) -> NDArray:
    """A ContactRate-against-time strip drawn with OpenCV (RGB)."""
    img = np.full((height, width, 3), 255, np.uint8)
    top = max(2.0 * cfg.cr_max, float(np.max(rates)) * 1.1)
    n = len(rates)

    def y(v: float) -> int:
        return round((height - 8) * (1.0 - v / top)) + 4

    def x(i: int) -> int:
        return round(30 + (width - 40) * i / max(n - 1, 1))

    cv2.rectangle(img, (30, y(cfg.cr_max)), (width - 10, y(cfg.cr_min)), (200, 235, 200), -1)
    pts = np.array([[x(i), y(v)] for i, v in enumerate(rates[: upto + 1])], np.int32)
    if len(pts) > 1:
        cv2.polylines(img, [pts], False, (31, 119, 180), 2, cv2.LINE_AA)
    cv2.putText(  # about 12 px capitals: legible on the page at the GIF's width
        img, "ContactRate", (36, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA
    )
    cv2.line(img, (30, 4), (30, height - 4), (0, 0, 0), 1)
    return img


def write_animation_gif(
    frames: Sequence[NDArray[np.uint8]],
    contact_rates: Sequence[float],
    path: str | os.PathLike[str],
    reward_cfg: RewardConfig = RewardConfig(),
    fps: float = 10.0,
    every: int = 1,
    max_width: int = 720,
) -> Path:
    """Write a GIF of a run: the env's view (arm, surface, tactile frame) above a ContactRate strip.

    Args:
        frames: ``rgb_array`` renders of each step, (H, W, 3) uint8 RGB.
        contact_rates: ContactRate after each step.
        path: Where to write the GIF (atomically).
        reward_cfg: The band drawn on the strip.
        fps: Frames per second of the animation.
        every: Keep every ``every``-th step (to keep the file small).
        max_width: Frames wider than this are scaled down.
    """
    from PIL import Image

    if len(frames) != len(contact_rates) or not frames:
        raise ValueError("need one ContactRate per frame, and at least one frame")
    h, w = frames[0].shape[:2]
    scale = min(1.0, max_width / w)
    size = (int(w * scale), int(h * scale))
    images = []
    for i in range(0, len(frames), every):
        view = cv2.resize(frames[i], size, interpolation=cv2.INTER_AREA)
        strip = _strip(contact_rates, i, size[0], 110, reward_cfg)
        images.append(
            Image.fromarray(np.vstack([view, strip])).convert("P", palette=Image.ADAPTIVE)
        )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    images[0].save(
        tmp,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=int(1000 * every / fps),
        loop=0,
    )
    tmp.replace(path)
    return path


def animation_html(path: str | os.PathLike[str], width: int = 720) -> str:
    """An ``<img>`` tag embedding a GIF file, for a notebook's HTML output."""
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f'<img src="data:image/gif;base64,{data}" width="{width}" alt="closed-loop run"/>'


def plot_real_frames(
    real: Mapping[str, object], model: str = "shallow", weights: str = "final"
) -> Figure:
    """Precision per band class of one model's policies on real, semi-real and simulated states.

    ``real`` is :func:`sfdqn.experiments.real_frames.real_frame_study`'s result: bars are the
    means over training seeds, whiskers their 95 % bootstrap intervals.
    """
    rows = [r for r in real["summary"] if r["model"] == model and r["weights"] == weights]
    if not rows:
        raise ValueError(f"no rows for model {model!r} with {weights!r} weights")
    sets = [r["set"] for r in rows]
    columns = ("precision_below", "precision_in", "precision_above", "balanced_precision")
    labels = ("below the band", "in the band", "above the band", "class-balanced")
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH, 3.4), layout="constrained")
    width = 0.8 / len(sets)
    for j, row in enumerate(rows):
        est = np.array(
            [np.nan if row[c]["estimate"] is None else row[c]["estimate"] for c in columns]
        )
        low = np.array([np.nan if row[c]["low"] is None else row[c]["low"] for c in columns])
        high = np.array([np.nan if row[c]["high"] is None else row[c]["high"] for c in columns])
        x = np.arange(len(columns)) + (j - (len(sets) - 1) / 2) * width
        err = np.vstack([est - low, high - est])
        ax.bar(x, est, width, label=sets[j])
        ax.errorbar(x, est, yerr=np.nan_to_num(err), fmt="none", ecolor="black", lw=0.8)
    ax.set_xticks(np.arange(len(columns)), labels)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("precision (Sec. V-B)")
    ax.axhline(0.8, color="gray", ls="--", lw=0.8)
    ax.legend(fontsize=FONT_SIZE - 1, ncols=2)
    ax.set_title(f"{model}, {weights} weights", fontsize=FONT_SIZE)
    return fig


def plot_input_study(study: Mapping[str, object]) -> Figure:
    """Paper precision per network input: in simulation (final, best) and on the real presses.

    ``study`` is :func:`sfdqn.experiments.input_study.input_study`'s result: bars are the means over
    training seeds, whiskers their 95 % bootstrap intervals; the dashed line is the paper's ~80 %.
    """
    summary = study["summary"]
    kinds = list(study["kinds"])  # type: ignore[call-overload]
    groups = (
        ("sim", "final", "precision", "D_test, final"),
        ("sim", "best", "precision", "D_test, best (on D_val)"),
        ("real", "final", "balanced_precision", "real presses, class-balanced"),
    )
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH, 3.2), layout="constrained")
    width = 0.8 / len(kinds)
    for j, kind in enumerate(kinds):
        cells = [summary[kind][where][when][metric] for where, when, metric, _ in groups]  # type: ignore[index]
        est = np.array([np.nan if c["estimate"] is None else c["estimate"] for c in cells])
        low = np.array([np.nan if c["low"] is None else c["low"] for c in cells])
        high = np.array([np.nan if c["high"] is None else c["high"] for c in cells])
        x = np.arange(len(groups)) + (j - (len(kinds) - 1) / 2) * width
        ax.bar(x, est, width, label=kind)
        err = np.vstack([est - low, high - est])
        ax.errorbar(x, est, yerr=np.nan_to_num(err), fmt="none", ecolor="black", lw=0.8)
    ax.set_xticks(np.arange(len(groups)), [g[3] for g in groups])
    ax.set_ylim(0, 1.2)  # room above the bars for the legend
    ax.set_ylabel("precision (Sec. V-B)")
    ax.axhline(0.8, color="gray", ls="--", lw=0.8)
    ax.legend(
        title="network input",
        loc="upper center",
        fontsize=FONT_SIZE - 1,
        title_fontsize=FONT_SIZE - 1,
        ncols=3,
    )
    return fig


def plot_learned_boundaries(
    study: InputStudyResult,
    real_rates: NDArray[np.float64],
    subsets: ActionSubsets,
    reward: RewardConfig | None = None,
    weights: str = "final",
) -> Figure:
    """Each seed's greedy class on the real presses against their ContactRate, with its boundaries.

    One row per input and seed: a marker per real press at its ContactRate (Eq. 1), coloured by
    the class of the policy's greedy action there (increase, unchanged, decrease, Algorithm 1's
    A_ic, A_uc, A_dc); the vertical bars are the boundaries the same weights learned on D_test
    (:class:`~sfdqn.experiments.input_study.result.LearnedBoundaries`), the shaded span the band
    of Eq. 2. A marker outside its colour's span of the band is a press the paper's rule counts
    wrong. Within a row the presses sit on three sub-rows, by their order in ContactRate, so that
    presses of nearly the same ContactRate do not hide each other.

    Raises:
        ValueError: A run holds no greedy actions of ``weights``, or not one per press.
    """
    from sfdqn.experiments.boundaries import action_classes

    reward = RewardConfig() if reward is None else reward
    rates = np.asarray(real_rates, dtype=np.float64)
    kinds = [k for k in study.kinds if study.runs.get(k)]
    rows = [(k, r) for k in kinds for r in study.runs[k]]
    if not rows:
        raise ValueError("the input study holds no runs to draw")
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH, 0.9 + 0.34 * len(rows)), layout="constrained")
    ax.axvspan(reward.cr_min, reward.cr_max, color="0.92", lw=0)
    styles = (
        ("increase", "tab:blue", "^"),
        ("unchanged", "0.45", "o"),
        ("decrease", "tab:red", "v"),
    )
    # three sub-rows, by the presses' order in ContactRate: neighbours in rate do not overlap
    lift = np.empty(len(rates))
    lift[np.argsort(rates, kind="stable")] = ((np.arange(len(rates)) % 3) - 1) * 0.22
    labels, y = [], len(rows) - 1
    for i, (kind, run) in enumerate(rows):
        if i and rows[i - 1][0] != kind:  # a thin line between two inputs' seeds
            ax.axhline(y + 0.5, color="0.7", lw=0.5)
        real = run.scores(weights)
        if len(real.actions) != len(rates):
            raise ValueError(
                f"run of seed {run.seed} ({kind}) holds {len(real.actions)} greedy actions of "
                f"its {weights} weights for {len(rates)} presses"
            )
        classes = action_classes(np.asarray(real.actions, dtype=np.int64), subsets)
        for c, (name, colour, marker) in enumerate(styles):
            hit = classes == c
            first = name if not labels else None
            ax.scatter(rates[hit], y + lift[hit], s=14, c=colour, marker=marker, label=first)
        edges = run.boundaries.get(weights)
        for edge in () if edges is None else (edges.lower, edges.upper):
            if edge is not None:
                ax.plot([edge, edge], [y - 0.4, y + 0.4], color="black", lw=1.2)
        labels.append((y, f"{kind} s{run.seed}"))
        y -= 1
    ax.set_yticks([p for p, _ in labels], [t for _, t in labels], fontsize=FONT_SIZE - 1)
    ax.set_ylim(-0.7, len(rows) - 0.3)
    low = min(float(rates.min()), reward.cr_min) - 5
    high = max(float(rates.max()), reward.cr_max) + 5
    ax.set_xlim(low, high)
    ax.set_xlabel("ContactRate of the real press (Eq. 1); shaded: the band of Eq. 2")
    ax.plot([], [], color="black", lw=1.2, label="boundary learned on D_test")
    fig.legend(fontsize=FONT_SIZE - 1, loc="outside lower center", ncols=4, frameon=False)
    return fig


def plot_transfer(study: InputStudyResult, target: float = 0.8, max_gap: float = 0.05) -> Figure:
    """Each training seed's policy: real presses against simulated states of the same ContactRate.

    ``study`` is :func:`sfdqn.experiments.input_study.input_study`'s typed result; one marker per
    seed and input, the final weights' class-balanced precision on the real presses (y) against
    the D_test states matched to them (x, the benchmark's ``simulated-real`` set). The goal of
    :class:`sfdqn.experiments.transfer.TransferRules` is the shaded corner: y at least
    ``target`` and at most ``max_gap`` below x.
    """
    runs, kinds = study.runs, list(study.kinds)
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH * 0.6, 3.4), layout="constrained")
    grid = np.linspace(0, 1, 101)
    ax.fill_between(grid, np.maximum(target, grid - max_gap), 1.02, color="0.9", lw=0)
    ax.plot(grid, grid, color="gray", lw=0.6, ls=":")
    ax.axhline(target, color="gray", ls="--", lw=0.8)
    for kind, marker in zip(kinds, "osD^v", strict=False):
        rows = runs.get(kind, ())
        x = [r.scores("final").on("simulated-real") for r in rows]
        y = [r.scores("final").balanced_precision for r in rows]
        ax.scatter(x, y, marker=marker, label=f"{kind} ({len(rows)} seeds)", alpha=0.8)
    ax.set_xlim(0, 1.02)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("simulated, same ContactRate (class-balanced)")
    ax.set_ylabel("real presses (class-balanced)")
    ax.legend(fontsize=FONT_SIZE - 1, loc="lower right")
    return fig


def plot_network_inputs(
    real_images: NDArray[np.uint8],
    real_background: NDArray[np.uint8],
    sim_images: NDArray[np.uint8],
    sim_backgrounds: NDArray[np.uint8],
    real_rates: NDArray[np.float64],
    sim_rates: NDArray[np.float64],
    threshold: int,
    kinds: tuple[str, ...] = ("raw", "mask", "centred_mask", "disc"),
) -> Figure:
    """What the network reads: real presses beside simulated states of the same ContactRate.

    Two rows per pair (the real press, then the simulated state), one column per input of
    :func:`sfdqn.inputs.network_input`. ``real_images`` (n, 48, 64) share ``real_background``;
    ``sim_images`` (n, 48, 64) each have their own row of ``sim_backgrounds``.
    """
    from sfdqn.inputs import network_input

    n = len(real_images)
    if len(sim_images) != n or len(real_rates) != n or len(sim_rates) != n:
        raise ValueError("real and simulated images and rates must pair up one to one")
    fig, axes = plt.subplots(
        2 * n, len(kinds), figsize=(PAGE_WIDTH, 1.05 * 2 * n), layout="constrained", squeeze=False
    )
    for i in range(n):
        pairs = (
            ("real", real_images[i], real_background, real_rates[i]),
            ("sim", sim_images[i], sim_backgrounds[i], sim_rates[i]),
        )
        for r, (label, image, background, rate) in enumerate(pairs):
            for c, kind in enumerate(kinds):
                ax = axes[2 * i + r, c]
                ax.imshow(network_input(image, background, kind, threshold), cmap="gray")
                ax.set_xticks([])
                ax.set_yticks([])
                if c == 0:
                    ax.set_ylabel(f"{label}\nCR {rate:.1f}", fontsize=FONT_SIZE - 1)
                if i == 0 and r == 0:
                    ax.set_title(kind, fontsize=FONT_SIZE)
    return fig


def plot_online_study(result: OnlineResult, sfdqn: Mapping[str, Interval] | None = None) -> Figure:
    """Share of closed-loop steps in the band against environment steps, online learners.

    One line per Stable-Baselines3 learner (mean over training seeds, whiskers its 95 %
    bootstrap interval), the references on the same worlds as horizontal lines (the
    proportional controller, the best constant action; ``sfdqn``,
    :func:`sfdqn.experiments.online.sfdqn_references`, each with its interval over training
    seeds as a band), and N, the offline dataset's size
    (what SFDQN's data cost), as a dotted vertical line.
    """
    fig, ax = plt.subplots(figsize=(PAGE_WIDTH, 3.4), layout="constrained")
    for algorithm in result.config.algorithms:
        steps, ivs = result.curve(algorithm)
        est = np.array([iv.estimate for iv in ivs])
        low = np.array([iv.low for iv in ivs])
        high = np.array([iv.high for iv in ivs])
        line = ax.plot(steps, est, marker="o", label=f"SB3 {algorithm.upper()} (online)")[0]
        err = np.nan_to_num(np.vstack([est - low, high - est]))
        ax.errorbar(steps, est, yerr=err, fmt="none", ecolor=line.get_color(), lw=0.8)
    references = {**result.references, **(sfdqn or {})}
    if result.constant_actions:
        action, share = result.best_constant()
        references[f"best constant action ({action})"] = Interval(share, np.nan, np.nan, 1, 0.95)
    for k, (name, iv) in enumerate(references.items()):
        colour = f"C{len(result.config.algorithms) + k}"
        ax.axhline(iv.estimate, color=colour, ls="--", lw=1.0, label=name)
        if iv.has_interval:
            ax.axhspan(iv.low, iv.high, color=colour, alpha=0.12, lw=0)
    if result.dataset_units <= max(result.config.budgets):  # N within the curves' range
        ax.axvline(result.dataset_units, color="gray", ls=":", lw=1.0)
        ax.annotate(
            f" N = {result.dataset_units:,} units\n (SFDQN's dataset)",
            (result.dataset_units, 0.3),
            xycoords=("data", "axes fraction"),
            ha="left",
            va="center",
            fontsize=FONT_SIZE - 1,
        )
    ax.set_xlabel("environment steps of online learning (units of Algorithm 1)")
    ax.set_ylabel("share of steps in the band")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=FONT_SIZE - 1, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return fig
