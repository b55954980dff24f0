"""Chapter 1-2 figures render (Agg backend)."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from sfdqn.plotting.pipeline import plot_image_process, plot_reward, plot_threshold_sweep


def test_figures_render():
    frame = np.zeros((480, 640, 3), np.uint8)
    zone = np.full((480, 640), np.nan)
    zone[100:200, 100:200] = 5.0
    figs = [
        plot_image_process(frame, frame, np.zeros((48, 64), np.uint8), zone, 12.0),
        plot_threshold_sweep(np.arange(5), np.ones((5, 3)), np.zeros(5), 2),
        plot_reward(np.array([10.0, 30.0]), np.array([0.0, 10.0])),
    ]
    for fig in figs:
        fig.canvas.draw()
        plt.close(fig)
