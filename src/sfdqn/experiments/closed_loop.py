"""Every controller on every test surface: SFDQN against its references. Chapter 7.

Sec. V-C tests the trained network on a real wood surface and against a moving finger, in words.
Here every controller (random, the behaviour policy, a proportional controller, the one-step
oracle and every seed of each trained SFDQN) follows the flat board the networks trained on and
each unseen test surface of the simulated world from the same world seeds, and the closed-loop
metrics of :mod:`sfdqn.evaluate` are recorded per run.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from sfdqn.experiments.pool import parallel_map
from sfdqn.experiments.store import Store, TrainRecord, fingerprint, science_of

if TYPE_CHECKING:
    from sfdqn.env import EnvConfig
    from sfdqn.evaluate import Controller
    from sfdqn.policy import SFDQNPolicy
    from sfdqn.presets import ReproduceConfig

__all__ = ["closed_loop_study", "closed_loop_task", "controllers"]


def controllers(
    env_cfg: EnvConfig, policies: dict[str, SFDQNPolicy], seed: int
) -> list[Controller]:
    """The controllers of chapter 7 for world ``env_cfg``, seeded by ``seed``.

    Random, the behaviour policy (Algorithm 1's rule, Sec. III-C), a proportional controller on
    the analytic effects of the actions, the one-step oracle, and one SFDQN controller per entry
    of ``policies`` (named ``SFDQN (<name>)``).
    """
    from sfdqn.behaviour import analytic_penetration_change, default_subsets
    from sfdqn.evaluate import (
        BehaviourController,
        OracleController,
        ProportionalController,
        RandomController,
        SFDQNController,
    )
    from sfdqn.seeding import rng

    arm = env_cfg.arm
    effects = analytic_penetration_change(arm.q3_nominal, arm.q4_nominal, env_cfg.gel_length, arm)
    subsets = default_subsets(env_cfg)
    out: list[Controller] = [
        RandomController(rng(seed, "random-controller")),
        BehaviourController(subsets, rng(seed, "behaviour-controller")),
        ProportionalController(int(np.argmax(effects)), int(np.argmin(effects)), arm.delta),
        OracleController(effects),
    ]
    out += [SFDQNController(p, name=f"SFDQN ({name})") for name, p in policies.items()]
    return out


def closed_loop_study(
    cfg: ReproduceConfig,
    store: Store,
    policies: dict[str, list[TrainRecord]],
    *,
    key: str,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Every controller on every surface and world seed: one row per run (chapter 7).

    ``policies`` maps a model to its training runs: every seed's final policy runs on every
    surface (the flat board the networks trained on and the unseen ones) from every world seed,
    as do the four references, so that controllers are compared on the same worlds (paired).
    Rows carry ``policy_seed`` (the training seed of an SFDQN policy; None for the others).
    ``key`` is a fingerprint of the policies' training runs; the rows are reused while it and
    the configuration hold. The runs go to ``cfg.workers`` processes.
    """

    def compute() -> list[dict[str, Any]]:
        base = (cfg.env, cfg.closed_loop, cfg.runtime)
        tasks = []
        for surface in cfg.closed_loop.surfaces:
            for world in cfg.closed_loop_seeds:
                tasks.append((*base, surface, world, None))
                for model, recs in policies.items():
                    for rec in recs:
                        policy = (model, int(rec.meta["seed"]), str(rec.policy_path))
                        tasks.append((*base, surface, world, policy))
        out = parallel_map(
            closed_loop_task, tasks, cfg.workers, desc="closed loop", progress=progress
        )
        return [row for rows in out for row in rows]

    return store.cached_json(
        "closed_loop.json", fingerprint({"cfg": science_of(cfg), "policies": key}), compute
    )


def closed_loop_task(task: tuple) -> list[dict[str, Any]]:
    """The rows of one task of :func:`closed_loop_study` (runs in a worker process).

    ``(env_cfg, loop_cfg, runtime, surface, world, policy)``: the four references when
    ``policy`` is None, else the SFDQN policy ``(model, training seed, policy file)``.
    """
    from sfdqn.evaluate import SFDQNController, run_closed_loop
    from sfdqn.policy import SFDQNPolicy
    from sfdqn.runtime import run_settings

    env_cfg, loop_cfg, runtime, surface, world, policy = task
    with run_settings(runtime):  # one thread: the same greedy actions in any process
        if policy is None:
            ctrls, seed = controllers(env_cfg, {}, world), None
        else:
            model, seed, path = policy
            ctrls = [SFDQNController(SFDQNPolicy.load(path), name=f"SFDQN ({model})")]
        rows = []
        for ctrl in ctrls:
            run = run_closed_loop(ctrl, surface=surface, seed=world, env_cfg=env_cfg, cfg=loop_cfg)
            rows.append(
                {"controller": ctrl.name, "surface": surface, "seed": world, "policy_seed": seed}
                | run.metrics.as_dict()
                | {"trace": run.contact_rates.round(2).tolist()}
            )
    return rows
