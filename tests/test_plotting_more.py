"""Chapter 4, 7 and 8 figures render (Agg backend)."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from sfdqn.plotting.behaviour import (
    action_labels,
    plot_action_distribution,
    plot_action_effects,
    plot_contact_rate_distribution,
    plot_example_frames,
    plot_subset_map,
)
from sfdqn.plotting.closed_loop import (
    animation_html,
    plot_closed_loop_traces,
    plot_curves,
    plot_speed_limit,
    write_animation_gif,
)


def _draw(fig):
    fig.canvas.draw()
    plt.close(fig)


def test_behaviour_figures():
    rng = np.random.default_rng(0)
    assert action_labels()[8] == "8: (+,+)"
    assert action_labels()[4] == "4: (0,0)"
    _draw(plot_action_effects(rng.normal(size=9), rng.normal(size=(5, 9))))
    _draw(plot_subset_map(np.arange(3.0), np.arange(2.0), rng.integers(-1, 2, (2, 3, 9))))
    actions = rng.integers(0, 9, 50)
    _draw(plot_action_distribution(actions, np.arange(50) % 2 == 0))
    _draw(plot_contact_rate_distribution(rng.uniform(0, 80, 50), rng.choice([0.0, 10.0], 50)))
    _draw(plot_example_frames(rng.integers(0, 255, (3, 48, 64), dtype=np.uint8), np.ones(3)))


def test_closed_loop_figures(tmp_path):
    x = np.arange(4.0)
    _draw(plot_closed_loop_traces({"a": np.array([0.0, 30.0, 50.0])}))
    _draw(plot_speed_limit(x, {"a": x / 4}, "speed", spread={"a": x / 10}))
    _draw(plot_curves(x, {"a": np.ones((3, 4))}, "precision"))
    frames = [np.zeros((40, 60, 3), np.uint8) for _ in range(3)]
    path = write_animation_gif(frames, [0.0, 30.0, 60.0], tmp_path / "a.gif")
    assert path.read_bytes()[:6] == b"GIF89a"
    assert animation_html(path).startswith('<img src="data:image/gif;base64,')
