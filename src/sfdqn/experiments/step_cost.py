"""What one timeStep of Algorithm 2 costs, per model, update mode and engine. Chapter 5.

The paper gives no training time. :func:`step_costs` times a few timeSteps of each model
(:func:`sfdqn.dqn.measure_step_seconds`) and scales them to the paper's protocol (M timeSteps,
Algorithm 2). The literal networks are timed in the minibatch mode only: that step already
shows what they cost. ``benchmarks/bench_train.py`` is the longer, steadier measurement.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from sfdqn.dataset import OfflineDataset
from sfdqn.dqn import DQNConfig, measure_step_seconds, with_model
from sfdqn.runtime import RuntimeConfig

__all__ = ["StepCost", "step_cost_rows", "step_costs"]


@dataclass(frozen=True)
class StepCost:
    """The mean wall time of one timeStep of one model, update mode and engine."""

    model: str
    update: str
    engine: str
    seconds: float
    num_steps: int
    """M of the paper's protocol (Algorithm 2), to which :attr:`paper_minutes` scales."""

    @property
    def paper_minutes(self) -> float:
        """The paper's protocol (M timeSteps) at this speed, in minutes."""
        return self.seconds * self.num_steps / 60


def _modes(model: str) -> list[tuple[str, str]]:
    modes = [("minibatch", "torch")]
    if not model.endswith("_literal"):
        modes += [("per_unit", "numba"), ("per_unit", "torch")]
    return modes


def step_costs(train_ds: OfflineDataset, models: Sequence[str], *, steps: int) -> list[StepCost]:
    """Time ``steps`` timeSteps (after as many untimed) of each model in each of its modes.

    Raises:
        ValueError: ``steps`` is not a positive integer, or ``models`` is empty.
    """
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    if not models:
        raise ValueError("models is empty: name at least one model")
    out = []
    for model in models:
        for update, engine in _modes(model):
            cfg = with_model(DQNConfig.paper(update=update), model)
            seconds = measure_step_seconds(
                train_ds, cfg, steps=steps, warmup=steps, runtime=RuntimeConfig(engine=engine)
            )
            out.append(StepCost(model, update, engine, seconds, cfg.num_steps))
    return out


def step_cost_rows(costs: Sequence[StepCost]) -> list[dict[str, str | float]]:
    """One table row per cost, in chapter 5's columns."""
    return [
        {
            "model": c.model,
            "update": c.update,
            "engine": c.engine,
            "ms per timeStep": 1e3 * c.seconds,
            "paper protocol (M steps), min": c.paper_minutes,
        }
        for c in costs
    ]
