"""Algorithm 2 beside d3rlpy's DQN, DoubleDQN and DiscreteCQL on the same split and network.

Run in the comparison's own environment (``make d3rlpy-env``; d3rlpy 2.8.1 pins gymnasium 1.0.0)::

    .venv-d3rlpy/bin/python benchmarks/d3rlpy/compare.py --preset companion

Every learner fits D_train less D_val of the preset (the book's split, the network's input as
the preset's runs read it), with Fig. 5's network (d3rlpy's encoder is the project's
``QNetwork`` up to its 64-unit layer, d3rlpy adds the 9 outputs), the same input
standardisation (D_train's statistics), batch T = 10, target sync every C = 500 steps, Adam at
lr 1e-4, gamma of the preset, M steps; each is scored with the project's own paper precision
(Sec. V-B) on D_test's distinct states every E steps, and "final" is the mean of the last 10
evaluations, as the book reads its runs. Algorithm 2 runs in the same sitting three ways: its
per-unit reading (the book's default: T gradient steps of one unit per timeStep), and its
minibatch reading (one gradient step on the T units, as d3rlpy's) with Eq. 5's squared TD error
(the project's) and with the Huber loss that d3rlpy's DQN uses (``DQNConfig(loss="huber")``,
delta 1: the same function). Times are wall milliseconds per timeStep (T = 10 units consumed:
one gradient step for d3rlpy and the minibatch reading, ten for the per-unit one), evaluation
excluded, on this machine in this run.

Writes ``d3rlpy.json`` in the preset's results folder and prints the table.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import numpy as np
import torch

from sfdqn.experiments.against_d3rlpy import ALGORITHM2_READINGS as READINGS

ALGOS = ("dqn", "double_dqn", "discrete_cql")
FINAL_EVALUATIONS = 10


def chains(ds):
    """Runs of units where each s' is the next unit's s and no episode ends before the last."""
    out, start = [], 0
    for k in range(ds.num_units):
        last = k == ds.num_units - 1
        ends = bool(ds.terminated[k] or ds.truncated[k])
        if last or ends or ds.obs_index[k + 1] != ds.next_obs_index[k]:
            out.append(np.arange(start, k + 1))
            start = k + 1
    return out


def replay_buffer(ds):
    """D_train's units as a d3rlpy buffer: exactly one transition per unit <s, a, r, s'>.

    A chain that ends in a termination is a terminated episode of its units' s (d3rlpy does
    not bootstrap its last transition); one that ends otherwise closes with its last s' as the
    episode's last observation (with a placeholder action and reward, which d3rlpy's
    transitions never use), so its last unit bootstraps, as Algorithm 2's does.
    """
    import d3rlpy

    episodes = []
    for units in chains(ds):
        frames = ds.obs_index[units]
        actions, rewards = ds.action[units], ds.reward[units]
        terminated = bool(ds.terminated[units[-1]])
        if not terminated:
            frames = np.r_[frames, ds.next_obs_index[units[-1]]]
            actions, rewards = np.r_[actions, 0], np.r_[rewards, 0.0]
        episodes.append(
            d3rlpy.dataset.Episode(
                observations=[ds.images[frames][:, None], ds.joints[frames]],
                actions=actions.astype(np.int64)[:, None],
                rewards=rewards.astype(np.float32)[:, None],
                terminated=terminated,
            )
        )
    buffer = d3rlpy.dataset.create_infinite_replay_buffer(episodes=episodes)
    assert buffer.transition_count == ds.num_units, (buffer.transition_count, ds.num_units)
    return buffer


def encoder_factory(net_cfg, fit_ds):
    """Fig. 5 up to its 64-unit layer, with the project's input standardisation."""
    from d3rlpy.models.encoders import EncoderFactory
    from d3rlpy.models.torch.encoders import Encoder

    from sfdqn.networks import build_q_net

    images = torch.from_numpy(np.array(fit_ds.images))
    joints = torch.from_numpy(np.array(fit_ds.joints))

    class Fig5(Encoder):
        def __init__(self) -> None:
            super().__init__()
            self.q = build_q_net(net_cfg)
            self.q.set_input_stats(images, joints)
            self.torso = self.q.head[:2]  # Linear(., 64) + ReLU; d3rlpy adds Linear(64, 9)

        def forward(self, x):
            image, joint = x
            prepared = self.q.prepare(image.to(torch.uint8), joint.float())
            return self.torso(self.q.merged_features(*prepared))

    class Fig5Factory(EncoderFactory):
        def create(self, observation_shape):
            return Fig5()

        @staticmethod
        def get_type() -> str:
            return "sfdqn_fig5"

    return Fig5Factory()


def d3rlpy_run(algo_name, seed, fit_ds, test_eval, cfg, steps):
    from d3rlpy.optimizers import AdamFactory

    import d3rlpy

    d3rlpy.seed(seed)
    torch.manual_seed(seed)
    common = {
        "batch_size": cfg.dqn.units_per_step,
        "learning_rate": cfg.dqn.lr,
        "gamma": cfg.dqn.gamma,
        "target_update_interval": cfg.dqn.target_sync_every,
        "encoder_factory": encoder_factory(cfg.dqn.network, fit_ds),
        "optim_factory": AdamFactory(
            betas=(cfg.dqn.adam_beta1, cfg.dqn.adam_beta2), eps=cfg.dqn.adam_eps
        ),
    }
    if algo_name == "dqn":
        algo = d3rlpy.algos.DQNConfig(**common).create(device="cpu:0")
    elif algo_name == "double_dqn":
        algo = d3rlpy.algos.DoubleDQNConfig(**common).create(device="cpu:0")
    else:
        algo = d3rlpy.algos.DiscreteCQLConfig(**common, alpha=1.0).create(device="cpu:0")
    buffer = replay_buffer(fit_ds)
    curve, spent = [], {"eval": 0.0}
    every = cfg.dqn.eval_every

    def callback(algo, epoch, total_step):
        if total_step % every == 0:
            t0 = time.perf_counter()
            curve.append(test_eval(algo))
            spent["eval"] += time.perf_counter() - t0

    t0 = time.perf_counter()
    algo.fit(
        buffer,
        n_steps=steps,
        n_steps_per_epoch=steps,
        show_progress=False,
        save_interval=10**9,
        callback=callback,
        experiment_name=f"sfdqn-{algo_name}-s{seed}",
        with_timestamp=False,
        logger_adapter=d3rlpy.logging.NoopAdapterFactory(),
    )
    seconds = time.perf_counter() - t0 - spent["eval"]
    return np.asarray(curve), seconds


_DATA: dict[tuple[str, int], tuple] = {}


def prepared(preset: str, steps: int):
    """The preset's split as its runs read it, and the evaluator on D_test (once per process)."""
    from sfdqn.dqn import _subsets_from
    from sfdqn.experiments.stages import get_dataset, get_split, prepared_split
    from sfdqn.experiments.store import Store
    from sfdqn.greedy_precision import PrecisionEvaluator
    from sfdqn.presets import ReproduceConfig

    if (preset, steps) not in _DATA:
        cfg = ReproduceConfig.named(preset)
        cfg = replace(cfg, dqn=replace(cfg.dqn, num_steps=steps))
        store = Store.for_preset(cfg.preset)
        ds = get_dataset(cfg, store, progress=False)
        train_ds, test_ds = get_split(cfg, ds)
        image_input = cfg.dqn.network.image_input
        fit_ds, val_ds, net_test = prepared_split(cfg, image_input, train_ds, test_ds)
        evaluator = PrecisionEvaluator(net_test, _subsets_from(net_test), cfg.env.reward, "cpu")
        _DATA[(preset, steps)] = (cfg, store, fit_ds, val_ds, net_test, evaluator)
    return _DATA[(preset, steps)]


def run_task(task: tuple) -> dict:
    """One learner and seed: its final precision and ms per gradient step (a worker)."""
    import logging

    import structlog

    from sfdqn.dqn import measure_step_seconds, train
    from sfdqn.runtime import RuntimeConfig

    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.WARNING))
    torch.set_num_threads(1)
    preset, steps, kind, name, seed = task
    cfg, _, fit_ds, val_ds, net_test, evaluator = prepared(preset, steps)
    if kind == "sfdqn":
        from sfdqn.experiments.against_d3rlpy import algorithm2_label

        update, loss = name
        dqn = replace(cfg.dqn, update=update, loss=loss)
        history = train(fit_ds, net_test, dqn, seed=seed, runtime=RuntimeConfig(),
                        dataset_val=val_ds, progress=False)  # fmt: skip
        # the timeSteps alone, as train runs them (no evaluation): 2,000 after 200
        ms = 1000 * measure_step_seconds(fit_ds, dqn, steps=2000, warmup=200, seed=seed)
        final = float(np.mean(history.precision[-FINAL_EVALUATIONS:]))
        label = algorithm2_label(update, loss)
    else:
        rows = torch.arange(evaluator.num_states)
        images, joints = evaluator.images.numpy(), evaluator.joints.numpy()

        def test_eval(algo) -> float:
            actions = np.asarray(algo.predict([images, joints]), dtype=np.int64)
            return float(evaluator.paper_good[rows, torch.from_numpy(actions)].float().mean())

        curve, seconds = d3rlpy_run(name, seed, fit_ds, test_eval, cfg, steps)
        final, ms, label = (
            float(np.mean(curve[-FINAL_EVALUATIONS:])),
            1000 * seconds / steps,
            f"d3rlpy {name}",
        )
    print(f"{label} s{seed}: final {final:.3f} ({ms:.2f} ms/step)", flush=True)
    return {"label": label, "seed": seed, "final": final, "ms_per_step": ms}


def main() -> None:
    import multiprocessing

    from sfdqn.intervals import bootstrap_interval, format_interval
    from sfdqn.seeding import rng

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="companion", choices=("companion", "paper", "smoke"))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=None, help="M (default: the preset's)")
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), choices=ALGOS)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()

    from sfdqn.presets import ReproduceConfig

    base = ReproduceConfig.named(args.preset)
    steps = args.steps or base.dqn.num_steps
    if steps < base.dqn.eval_every * FINAL_EVALUATIONS:
        raise SystemExit(f"--steps must be at least {base.dqn.eval_every * FINAL_EVALUATIONS}")
    cfg, store, *_ = prepared(args.preset, steps)  # collects the dataset once, if missing
    tasks = [(args.preset, steps, "sfdqn", r, s) for r in READINGS for s in args.seeds]
    tasks += [(args.preset, steps, "d3rlpy", a, s) for a in args.algos for s in args.seeds]
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        done = pool.map(run_task, tasks, chunksize=1)

    results: dict[str, list[dict[str, float]]] = {}
    for r in done:
        results.setdefault(r.pop("label"), []).append(r)
    print(f"\n{'learner':36s} {'final precision (seeds)':28s} ms per timeStep (T units)")
    table = {}
    for label, runs in results.items():
        finals = np.asarray([r["final"] for r in runs])
        iv = bootstrap_interval(finals, rng(0, f"d3rlpy-{label}"))
        ms = float(np.mean([r["ms_per_step"] for r in runs]))
        table[label] = {"runs": runs, "final": iv.to_json(), "ms_per_step": ms}
        print(f"{label:36s} {format_interval(iv):28s} {ms:.2f}")
    import d3rlpy
    from sfdqn.experiments.against_d3rlpy import STORE_NAME, comparison_key

    payload = {
        "preset": cfg.preset,
        "steps": steps,
        "seeds": args.seeds,
        "image_input": cfg.dqn.network.image_input,
        "readings": [list(r) for r in READINGS],
        "threads_per_run": 1,
        "workers": args.workers,
        "versions": {"d3rlpy": d3rlpy.__version__, "torch": torch.__version__},
        "learners": table,
    }
    store.path(STORE_NAME).unlink(missing_ok=True)  # this run's result, not an earlier one
    key = comparison_key(cfg.preset, steps, args.seeds, args.algos, READINGS)
    store.cached_json(STORE_NAME, key, lambda: payload)  # with its key and content checksum
    print(f"\nwritten: {store.path(STORE_NAME)}")


if __name__ == "__main__":
    main()
