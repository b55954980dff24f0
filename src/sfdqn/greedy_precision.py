"""Precision of a Q-network's greedy policy on D_test, computed on device (Sec. V-B). Chapter 5.

Algorithm 2 records theta every E timeSteps "for evaluation of SFDQN on testing dataset D_test";
:func:`sfdqn.dqn.train` evaluates the live weights instead of storing 200 of them. The paper's
rule (Sec. V-B) judges the greedy action by the ContactRate of the state; the simulator's probes
of every action give the true good actions as well (:func:`sfdqn.dataset.true_good_actions`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from sfdqn.actions import NUM_ACTIONS, ActionSubsets
from sfdqn.config import RewardConfig
from sfdqn.dataset import OfflineDataset, true_good_actions
from sfdqn.metrics import BAND_CLASSES, band_class, paper_good_actions
from sfdqn.networks import QNetwork

__all__ = ["EvaluationLog", "PrecisionEvaluator", "mkldnn"]


@contextmanager
def mkldnn(enabled: bool) -> Iterator[None]:
    """Switch oneDNN convolutions on or off, restoring the previous setting (speed only)."""
    before = torch.backends.mkldnn.enabled
    torch.backends.mkldnn.enabled = enabled
    try:
        yield
    finally:
        torch.backends.mkldnn.enabled = before


class PrecisionEvaluator:
    """Precision of the greedy policy on the test states (Sec. V-B), computed on device.

    The good-action masks of the test states (paper: from ContactRate and the action subsets;
    true: from the simulator's probes) are built once; an evaluation is one forward pass of the
    whole test set under ``inference_mode``, an argmax and a gather.
    """

    def __init__(
        self,
        test: OfflineDataset,
        subsets: ActionSubsets,
        reward_cfg: RewardConfig,
        device: torch.device | str,
        chunk: int = 0,
    ) -> None:
        if test.num_units == 0:
            raise ValueError("dataset_test is empty: no states to evaluate precision on")
        frames = np.unique(test.obs_index)  # each test state once
        rates = test.contact_rates[frames]
        self.num_states = len(frames)
        self.images = torch.from_numpy(test.images[frames]).unsqueeze(1).to(device)
        self.joints = torch.from_numpy(test.joints[frames]).to(device)
        self.paper_good = torch.from_numpy(paper_good_actions(rates, subsets, reward_cfg)).to(
            device
        )
        probes = test.probe_contact_rates[frames]
        self.has_truth = bool(np.any(~np.isnan(probes)))
        self.true_good = torch.from_numpy(true_good_actions(probes, rates, reward_cfg)).to(device)
        self.classes = torch.from_numpy(band_class(rates, reward_cfg)).to(device)
        self.chunk = chunk if chunk > 0 else self.num_states

    def greedy_actions(self, q_net: QNetwork) -> torch.Tensor:
        """argmax_a Q(s, a) for every test state, (n,)."""
        out = []
        with torch.inference_mode(), mkldnn(True):  # oneDNN is faster on large batches
            for start in range(0, self.num_states, self.chunk):
                image = self.images[start : start + self.chunk].float().mul_(q_net.cfg.image_scale)
                joints = self.joints[start : start + self.chunk] * q_net.cfg.joint_scale
                out.append(q_net.q_values(image, joints).argmax(dim=1))
        return torch.cat(out)

    def __call__(self, q_net: QNetwork) -> dict[str, Any]:
        """Evaluate the greedy policy of ``q_net`` on the test states.

        Returns:
            ``precision``, ``true_precision`` (NaN without probes), ``class_precision`` (3,),
            ``action_counts`` (9,).
        """
        actions = self.greedy_actions(q_net)
        rows = torch.arange(self.num_states, device=actions.device)
        hits = self.paper_good[rows, actions].float()
        per_class = [
            hits[self.classes == k].mean().item() if bool((self.classes == k).any()) else np.nan
            for k in range(len(BAND_CLASSES))
        ]
        true = self.true_good[rows, actions].float().mean().item() if self.has_truth else np.nan
        return {
            "precision": hits.mean().item(),
            "true_precision": true,
            "class_precision": per_class,
            "action_counts": torch.bincount(actions, minlength=9).cpu().numpy(),
        }


@dataclass
class EvaluationLog:
    """The evaluations of a run so far and its best weights (what a checkpoint adds).

    Algorithm 2's "every E steps record theta for evaluation on D_test", kept as curves and the
    best weights instead of 200 stored copies of theta.

    Attributes:
        curves: ``precision``, ``true_precision``, ``val_precision`` (K,), ``class_precision``
            (K, 3), ``action_counts`` (K, 9); NaN (0) where not evaluated yet.
        best_step: timeStep of the best evaluation so far (0 before any).
        best_score: Its precision on the selection set (D_val, else D_test).
        best_state: Its weights (a CPU copy).
    """

    curves: dict[str, torch.Tensor]
    best_step: int
    best_score: float
    best_state: dict[str, torch.Tensor]

    @classmethod
    def start(cls, num_evals: int, state_dict: dict[str, torch.Tensor]) -> EvaluationLog:
        """An empty log of ``num_evals`` evaluations; the initial weights stand as the best."""
        nan = float("nan")
        curves = {
            "precision": torch.full((num_evals,), nan, dtype=torch.float64),
            "true_precision": torch.full((num_evals,), nan, dtype=torch.float64),
            "class_precision": torch.full((num_evals, 3), nan, dtype=torch.float64),
            "action_counts": torch.zeros((num_evals, NUM_ACTIONS), dtype=torch.int64),
            "val_precision": torch.full((num_evals,), nan, dtype=torch.float64),
        }
        return cls(curves, 0, -1.0, _cpu_copy(state_dict))

    @classmethod
    def from_checkpoint(cls, ckpt: dict[str, Any]) -> EvaluationLog:
        """The log :meth:`state` saved in a checkpoint."""
        curves = {k: v.clone() for k, v in ckpt["curves"].items()}
        best = ckpt["best_state_dict"]
        return cls(curves, int(ckpt["best_step"]), float(ckpt["best_score"]), best)

    def record(
        self,
        row: int,
        k: int,
        result: dict[str, Any],
        val_precision: float | None,
        state_dict: Callable[[], dict[str, torch.Tensor]],
    ) -> None:
        """Store evaluation ``row`` (at timeStep ``k``); keep the weights if they are the best.

        The best is chosen on ``val_precision`` (D_val) when there is one, else on D_test's
        precision; ``state_dict`` gives the live weights (read only for a new best).
        """
        self.curves["precision"][row] = result["precision"]
        self.curves["true_precision"][row] = result["true_precision"]
        self.curves["class_precision"][row] = torch.tensor(result["class_precision"])
        self.curves["action_counts"][row] = torch.from_numpy(result["action_counts"])
        score = result["precision"] if val_precision is None else val_precision
        if val_precision is not None:
            self.curves["val_precision"][row] = val_precision
        if score > self.best_score:  # the earliest best on ties
            self.best_step, self.best_score = k, score
            self.best_state = _cpu_copy(state_dict())

    def test_precision_at_best(self, eval_every: int) -> float:
        """D_test's paper precision at the chosen step (0.0 before any evaluation)."""
        if self.best_step == 0:
            return 0.0
        return float(self.curves["precision"][self.best_step // eval_every - 1])

    def state(self) -> dict[str, Any]:
        """Plain data for a checkpoint."""
        return {
            "curves": self.curves,
            "best_step": self.best_step,
            "best_score": self.best_score,
            "best_state_dict": self.best_state,
        }


def _cpu_copy(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k: v.detach().to("cpu", copy=True).contiguous() for k, v in state.items()}
