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

__all__ = ["StepCost", "step_cost_findings", "step_cost_rows", "step_costs"]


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


def step_cost_findings(costs: Sequence[StepCost]) -> str:
    """What :func:`step_cost_rows`' table shows, read: the ratios between its rows.

    For each model timed per unit with both engines, how many times faster the compiled engine
    runs a timeStep than the reference, and the paper's protocol in minutes that way; for each
    literal (stride-1) network, how many times its minibatch timeStep costs that of the strided
    network it reads literally. Empty where no ratio can be formed.

    Raises:
        ValueError: A cost's seconds are not positive.
    """
    for c in costs:
        if not c.seconds > 0:
            raise ValueError(f"{c.model} {c.update} {c.engine}: seconds must be positive")
    by = {(c.model, c.update, c.engine): c for c in costs}
    lines = []
    fast = [
        (m, by[(m, "per_unit", "torch")].seconds / by[(m, "per_unit", "numba")].seconds)
        for m in dict.fromkeys(c.model for c in costs)
        if (m, "per_unit", "numba") in by and (m, "per_unit", "torch") in by
    ]
    if fast:
        lines.append(
            "- Per unit, the compiled engine (`numba`) runs a timeStep "
            + ", ".join(f"{r:.1f} times as fast as `torch` for {m}" for m, r in fast)
            + "; the paper's protocol takes "
            + ", ".join(
                f"{by[(m, 'per_unit', 'numba')].paper_minutes:.1f} min for {m}" for m, _ in fast
            )
            + " that way."
        )
    literal = [
        (c.model, c.seconds / by[(base, "minibatch", "torch")].seconds)
        for c in costs
        if c.model.endswith("_literal")
        and c.update == "minibatch"
        and (base := c.model.removesuffix("_literal"), "minibatch", "torch") in by
    ]
    if literal:
        lines.append(
            "- Read literally (every convolution at stride 1), a minibatch timeStep costs "
            + ", ".join(f"{r:.1f} times the strided one for {m}" for m, r in literal)
            + ": the strides the paper does not give decide much of what a run costs on a CPU."
        )
    return "\n".join(lines)
