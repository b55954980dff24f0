"""Chapter 5-6 figures render (Agg backend), and the bootstrap band behaves."""

import matplotlib

matplotlib.use("Agg")

import itertools
from types import SimpleNamespace

import matplotlib.pyplot as plt
import numpy as np
import pytest

from sfdqn.plotting import PAGE_WIDTH
from sfdqn.plotting.learning import (
    bootstrap_band,
    plot_learning_curves,
    plot_precision_panels,
)


def _histories(seeds: int, steps: np.ndarray, rng: np.random.Generator) -> list[SimpleNamespace]:
    out = []
    for _ in range(seeds):
        p = np.clip(0.3 + 0.5 * (1 - np.exp(-steps / 3000)) + rng.normal(0, 0.03, len(steps)), 0, 1)
        out.append(SimpleNamespace(eval_steps=steps, precision=p, true_precision=0.9 * p))
    return out


def _has_vline(ax, x: float) -> bool:
    return any(
        len(line.get_xdata()) == 2 and np.allclose(np.asarray(line.get_xdata(), float), x)
        for line in ax.lines
    )


def _texts(fig) -> list[str]:
    return [t.get_text() for ax in fig.axes for t in ax.texts]


def test_precision_panels_have_the_papers_form():
    rng = np.random.default_rng(0)
    steps = np.arange(0, 20_001, 500)
    runs = {"2-conv model": _histories(3, steps, rng), "10-conv model": _histories(3, steps, rng)}
    fig = plot_precision_panels(runs, rng=np.random.default_rng(1), references={"random": 0.33})
    fig.canvas.draw()
    assert len(fig.axes) == 2
    assert [ax.get_title(loc="left") for ax in fig.axes] == [
        "(a) 2-conv model",
        "(b) 10-conv model",
    ]
    for ax in fig.axes:
        # 3 seeds (thin), the mean (thick), the 80 % line, the reference line, the 5,000-step mark
        widths = sorted(line.get_linewidth() for line in ax.lines)
        assert widths.count(2.0) == 1
        assert len(ax.lines) == 3 + 1 + 2 + 1
        assert _has_vline(ax, 5000)
        assert ax.collections, "no interval band"
    assert "80%" in _texts(fig)
    assert fig.get_size_inches()[0] <= PAGE_WIDTH + 1e-9
    plt.close(fig)


def test_precision_panels_take_intervals_and_skip_a_mark_past_the_end():
    steps = np.arange(0, 1001, 100)
    runs = {"2-conv model": _histories(2, steps, np.random.default_rng(2))}
    low, high = np.full(len(steps), 0.2), np.full(len(steps), 0.6)
    fig = plot_precision_panels(runs, intervals={"2-conv model": (low, high)}, target=None)
    fig.canvas.draw()
    (ax,) = fig.axes
    assert not _has_vline(ax, 5000)
    plt.close(fig)
    with pytest.raises(ValueError, match="rng"):
        plot_precision_panels(runs)


def test_bootstrap_band_brackets_the_mean():
    rng = np.random.default_rng(3)
    values = rng.uniform(0, 1, (5, 12))
    low, high = bootstrap_band(values, np.random.default_rng(4))
    mean = values.mean(axis=0)
    assert np.all(low <= mean + 1e-12)
    assert np.all(mean <= high + 1e-12)
    assert np.all(low >= values.min(axis=0))
    assert np.all(high <= values.max(axis=0))
    again = bootstrap_band(values, np.random.default_rng(4))
    assert np.array_equal(low, again[0])
    assert np.array_equal(high, again[1])
    one_low, one_high = bootstrap_band(values[:1], rng)
    assert np.array_equal(one_low, values[0])
    assert np.array_equal(one_high, values[0])


def test_learning_curves_take_references_per_metric():
    steps = np.arange(0, 2001, 100)
    runs = {"2-conv": _histories(2, steps, np.random.default_rng(5))}
    refs = {"precision": {"random": 0.333}, "true_precision": {"random": 0.594, "oracle": 0.98}}
    fig = plot_learning_curves(runs, references=refs)
    fig.canvas.draw()
    paper, true = fig.axes
    assert [t.get_text() for t in paper.texts] == ["random 0.33"]
    assert sorted(t.get_text() for t in true.texts) == ["oracle 0.98", "random 0.59"]
    plt.close(fig)
    fig = plot_learning_curves(runs, references={"random": 0.3})  # the same on every panel
    assert [len(ax.texts) for ax in fig.axes] == [1, 1]
    plt.close(fig)


def test_reference_labels_do_not_overlap():
    steps = np.arange(0, 2001, 100)
    runs = {"2-conv": _histories(2, steps, np.random.default_rng(6))}
    refs = {"random": 0.333, "behaviour": 0.34, "best constant action": 0.35}
    fig = plot_learning_curves(runs, which=("precision",), references=refs)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    boxes = sorted((t.get_window_extent(renderer) for t in fig.axes[0].texts), key=lambda b: b.y0)
    for lower, upper in itertools.pairwise(boxes):
        assert lower.y1 <= upper.y0 + 1.0
    plt.close(fig)


def test_sweep_factor_plot_draws_each_point_with_its_interval():
    import pandas as pd

    from sfdqn.plotting.learning import plot_sweep_factor

    summary = pd.DataFrame(
        {
            "env.arm.delta": [0.002, 0.0003, 0.2],
            "final_precision": [0.5, 0.4, 0.2],
            "final_precision low": [0.45, 0.35, float("nan")],
            "final_precision high": [0.55, 0.45, float("nan")],
        }
    )
    fig = plot_sweep_factor(
        summary, "env.arm.delta", ("final_precision",), references={"paper: 80 %": 0.8}
    )
    ax = fig.axes[0]
    assert ax.get_xscale() == "log"  # 0.0003 to 0.2: more than a decade
    line = ax.lines[0]
    np.testing.assert_allclose(line.get_xdata(), [0.0003, 0.002, 0.2])  # sorted by the field
    np.testing.assert_allclose(line.get_ydata(), [0.4, 0.5, 0.2])
    assert any(np.allclose(ln.get_ydata(), 0.8) for ln in ax.lines[1:])
    labels = {t.get_text() for t in ax.get_legend().get_texts()}
    assert labels == {"paper: 80 %", "final precision"}
    plt.close(fig)
