"""Speed of Algorithm 2 (chapter 5) beside a plain reference loop measured in the same run.

One training step, one test-set evaluation and the whole paper protocol, for each model.

The reference is a straightforward PyTorch DQN update on the same network, the same initial
weights and the same sampled units: ``torch.optim.Adam`` with its defaults, ``zero_grad`` +
``backward`` + ``step``, the module's checked ``forward``, oneDNN convolutions (torch's default)
and, in per-unit mode, the target computed unit by unit. ``torch.set_flush_denormal(True)`` is a
process setting and is on for both. Steps are timed after a warm-up past the point where
denormals would appear (DESIGN.md).

Usage::

    python benchmarks/bench_train.py            # paper protocol (minutes)
    python benchmarks/bench_train.py --quick    # short, for iterating
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from sfdqn.config import RewardConfig
from sfdqn.dataset import synthetic_action_subsets, synthetic_dataset
from sfdqn.dqn import DQNConfig, OfflineDQN, train
from sfdqn.greedy_precision import PrecisionEvaluator
from sfdqn.networks import count_parameters
from sfdqn.runtime import RuntimeConfig

PAPER_STEPS = DQNConfig.paper().num_steps


def reference_step(learner: OfflineDQN, opt: torch.optim.Optimizer, k: int, per_unit: bool) -> None:
    """A plain DQN update of ``learner.q_net`` on the units of step ``k`` of its plan."""
    d, cfg = learner.data, learner.cfg
    units = learner.plan[k]
    groups = [units[t : t + 1] for t in range(len(units))] if per_unit else [units]
    for g in groups:
        o, n = d.obs_index[g], d.next_obs_index[g]
        q = learner.q_net(d.images[o], d.joints[o]).gather(1, d.action[g][:, None]).squeeze(1)
        with torch.no_grad():
            next_q = learner.target_net(d.images[n], d.joints[n]).max(dim=1).values
            y = d.reward[g] + cfg.gamma * d.not_terminal[g] * next_q
        loss = F.mse_loss(q, y)
        opt.zero_grad()
        loss.backward()
        opt.step()


def time_steps(fn, warmup: int, steps: int) -> float:
    """Seconds per call of ``fn(k)``, after ``warmup`` calls.

    Process CPU time, not wall time: with one torch thread it equals the wall time on an idle
    machine and stays meaningful when other jobs share the cores (the wall time is printed for
    the whole protocol).
    """
    for k in range(warmup):
        fn(k)
    start = time.process_time()
    for k in range(warmup, warmup + steps):
        fn(k)
    return (time.process_time() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs for iterating")
    parser.add_argument("--models", nargs="+", default=["shallow", "deep"])
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    parser.add_argument("--device", default="cpu")
    parser.add_argument(
        "--protocol",
        nargs="*",
        default=None,
        help="update modes to run the whole paper protocol for (default: minibatch; "
        "--quick: none). per_unit takes minutes per model.",
    )
    parser.add_argument("--out", type=Path, default=None, help="write the results as JSON")
    args = parser.parse_args()
    protocol = args.protocol if args.protocol is not None else ([] if args.quick else ["minibatch"])
    num_units = 3_000 if args.quick else 12_000
    warmup, steps = (100, 100) if args.quick else (1_000, 500)
    torch.set_num_threads(args.threads)
    torch.set_flush_denormal(True)

    ds = synthetic_dataset(num_units, np.random.default_rng(0))
    train_ds, test_ds = ds.split(0.2, np.random.default_rng(1))
    subsets = synthetic_action_subsets()
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} thread(s), device {args.device}, "
        f"load average {os.getloadavg()[0]:.2f}; "
        f"synthetic dataset: {train_ds.num_units} train units, {test_ds.num_units} test units"
    )
    results: dict = {"threads": torch.get_num_threads(), "device": args.device, "models": {}}
    for model in args.models:
        row: dict = {}
        base = DQNConfig.paper(model, num_steps=warmup + steps)
        runtime = RuntimeConfig(num_threads=args.threads)
        for update in ("minibatch", "per_unit"):
            cfg = replace(base, update=update)
            fast = OfflineDQN(train_ds, cfg, seed=0, runtime=runtime, device=args.device)
            ref = OfflineDQN(train_ds, cfg, seed=0, device=args.device)
            opt = torch.optim.Adam(ref.q_net.parameters(), lr=cfg.lr)
            w = warmup // cfg.units_per_step if update == "per_unit" else warmup
            n = steps // cfg.units_per_step * 2 if update == "per_unit" else steps
            t_fast = time_steps(lambda _k, fast=fast: fast.step(), w, n)
            t_ref = time_steps(
                lambda k, ref=ref, opt=opt, update=update: reference_step(
                    ref, opt, k, update == "per_unit"
                ),
                w,
                n,
            )
            row[update] = {
                "step_ms": t_fast * 1e3,
                "reference_step_ms": t_ref * 1e3,
                "conv_backend": fast.backend,
                "engine": fast.engine.name,
            }
            print(
                f"{model:8s} {update:9s} step: {t_fast * 1e3:7.2f} ms/timeStep   reference "
                f"{t_ref * 1e3:7.2f} ms   speed-up {t_ref / t_fast:4.2f}x   -> M steps "
                f"{t_fast * PAPER_STEPS:6.1f} s  ({fast.engine.name} engine, "
                f"{fast.backend} convolutions)"
            )
        evaluator = PrecisionEvaluator(test_ds, subsets, RewardConfig(), args.device)
        q_net = fast.q_net
        t_eval = time_steps(lambda _k, ev=evaluator, net=q_net: ev(net), 2, 5 if args.quick else 20)

        def reference_eval(_k: int, q_net=q_net, evaluator=evaluator) -> float:
            with torch.no_grad():
                actions = q_net(evaluator.images, evaluator.joints).argmax(dim=1)
            return evaluator.paper_good[torch.arange(len(actions)), actions].float().mean().item()

        t_eval_ref = time_steps(reference_eval, 2, 5 if args.quick else 20)
        row["eval_ms"] = t_eval * 1e3
        row["reference_eval_ms"] = t_eval_ref * 1e3
        row["num_test_states"] = evaluator.num_states
        row["parameters"] = count_parameters(q_net)
        print(
            f"{model:8s} evaluation of {evaluator.num_states} test states: {t_eval * 1e3:6.1f} ms"
            f"   reference {t_eval_ref * 1e3:6.1f} ms   -> 200 evaluations "
            f"{t_eval * 200:5.1f} s   ({row['parameters']} parameters)"
        )
        for update in protocol:
            cfg = DQNConfig.paper(model, update=update)
            start, start_cpu = time.perf_counter(), time.process_time()
            h = train(
                train_ds, test_ds, cfg, seed=0, runtime=runtime, device=args.device, progress=False
            )
            wall = time.perf_counter() - start
            cpu = time.process_time() - start_cpu
            row[update]["protocol_s"] = wall
            row[update]["protocol_cpu_s"] = cpu
            row[update]["best_precision"] = h.best_precision
            row[update]["best_step"] = h.best_step
            print(
                f"{model:8s} {update:9s} whole paper protocol (M={cfg.num_steps}, T="
                f"{cfg.units_per_step}, {len(h.eval_steps)} evaluations): {wall:6.1f} s wall, "
                f"{cpu:6.1f} s CPU; best "
                f"precision {h.best_precision:.3f} at step {h.best_step}"
            )
        results["models"][model] = row
    if args.out is not None:
        args.out.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
