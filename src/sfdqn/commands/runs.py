"""``sfdqn collect``, ``export-minari``, ``train``, ``evaluate``: one stage each. Sec. V-C.

Algorithm 1's dataset (collected, or exported to Minari), one run of Algorithm 2, a policy in
closed loop.

Each takes the parsed flags (:mod:`sfdqn.commands.flags`), prints its result and returns the exit
status.
"""

import json
from dataclasses import replace
from typing import Any

from sfdqn.commands.errors import UsageError
from sfdqn.commands.options import (
    aliased,
    checked_store,
    dataset_flags,
    dataset_name,
    non_negative,
    parsed_config,
    positive,
    short_fingerprint,
)


def _selected_dataset(args: Any) -> tuple[Any, Any, Any, str]:
    """The preset, config, store and dataset name that the dataset flags select.

    ``--units``, ``--seed`` and the config flags: ``collect`` and ``export-minari`` read the
    same dataset.
    """
    from sfdqn.presets import ReproduceConfig

    preset = ReproduceConfig.named(args.preset)
    cfg = parsed_config(args)
    positive(args.units, "--units")
    non_negative(args.seed, "--seed")
    units = aliased(
        args, args.units, "--units", cfg.dataset.num_units, preset.dataset.num_units,
        "--dataset.num-units",
    )  # fmt: skip
    seed = aliased(args, args.seed, "--seed", cfg.data_seed, preset.data_seed, "--data-seed")
    cfg = replace(cfg, dataset=replace(cfg.dataset, num_units=units), data_seed=seed)
    return preset, cfg, checked_store(args, cfg.preset), dataset_name(cfg, preset)


def collect_command(args: Any) -> int:
    """``sfdqn collect``: the offline dataset of Algorithm 1, named by its config."""
    from sfdqn.experiments.stages import get_dataset

    preset, cfg, store, name = _selected_dataset(args)
    ds = get_dataset(cfg, store, name=name, progress=not args.quiet)
    path = store.path(f"{name}.npz")
    print(f"{path}: {ds.num_units} units, {ds.num_frames} frames, {ds.num_episodes} episodes")
    if name != "dataset":
        flags = dataset_flags(cfg, preset, name)
        print(f"train on it with: sfdqn train --preset {args.preset} {flags}")
    return 0


def export_minari_command(args: Any) -> int:
    """``sfdqn export-minari``: the offline dataset of Algorithm 1 as a Minari dataset."""
    from sfdqn.experiments.stages import get_dataset
    from sfdqn.minari_export import default_dataset_id, export_minari, minari_root

    _, cfg, store, name = _selected_dataset(args)
    dataset_id = args.dataset_id or default_dataset_id(args.preset, name)
    out = args.out or minari_root(store.root.parent)
    ds = get_dataset(cfg, store, name=name, progress=not args.quiet)
    try:
        made = export_minari(ds, dataset_id, out, env_cfg=cfg.env, overwrite=args.overwrite)
    except FileExistsError as err:
        raise UsageError(str(err).replace("overwrite=True (--overwrite)", "--overwrite")) from None
    print(
        f"{made.path}: {made.episodes} episodes, {made.steps} steps, from "
        f"{store.path(name + '.npz')} (checksum {made.checksum[:12]})"
    )
    print(f'load it with: MINARI_DATASETS_PATH={out} and minari.load_dataset("{dataset_id}")')
    return 0


def train_command(args: Any) -> int:
    """``sfdqn train``: one run of Algorithm 2, resumed if interrupted."""
    from sfdqn.experiments.stages import get_dataset, get_split, get_training
    from sfdqn.presets import ReproduceConfig

    preset = ReproduceConfig.named(args.preset)
    cfg = parsed_config(args)
    positive(args.steps, "--steps")
    positive(args.units, "--units")
    non_negative(args.seed, "--seed")
    dqn, base = cfg.dqn, preset.dqn
    model = aliased(
        args, args.model, "--model", dqn.network.model, base.network.model, "--network.model"
    )
    update = aliased(args, args.update, "--update", dqn.update, base.update, "--dqn.update")
    steps = aliased(args, args.steps, "--steps", dqn.num_steps, base.num_steps, "--dqn.num-steps")
    if steps < dqn.eval_every:
        raise ValueError(
            f"--steps {steps} is shorter than one evaluation period of the "
            f"{cfg.preset} preset (E = {dqn.eval_every} timeSteps): no evaluation would run"
        )
    dqn = replace(dqn, network=replace(dqn.network, model=model), update=update, num_steps=steps)
    units = aliased(
        args, args.units, "--units", cfg.dataset.num_units, preset.dataset.num_units,
        "--dataset.num-units",
    )  # fmt: skip
    cfg = replace(cfg, dqn=dqn, dataset=replace(cfg.dataset, num_units=units))
    dataset = dataset_name(cfg, preset)

    name = f"train/{model}-{update}-s{args.seed}"
    if args.steps is not None or steps != base.num_steps:
        name += f"-m{steps}"
    if dataset != "dataset":
        name += f"-{dataset}"
    same = replace(base, network=replace(base.network, model=model), update=update, num_steps=steps)
    if dqn != same or cfg.runtime != preset.runtime:  # another science or runtime: its own run
        name += f"-{short_fingerprint({'dqn': dqn.to_dict(), 'runtime': cfg.runtime.to_dict()})}"

    store = checked_store(args, cfg.preset)
    ds = get_dataset(cfg, store, name=dataset, progress=not args.quiet)
    train_ds, test_ds = get_split(cfg, ds)
    rec = get_training(
        cfg, store, train_ds, test_ds, dqn, seed=args.seed, name=name, progress=not args.quiet
    )
    print(
        json.dumps(
            {
                "run": name,
                "best_step": rec.meta["best_step"],
                "best_precision": rec.meta["best_precision"],
                "final_precision": float(rec.curves["precision"][-1]),
                "final_true_precision": float(rec.curves["true_precision"][-1]),
                "policy": str(rec.policy_path),
            },
            indent=1,
        )
    )
    return 0


def evaluate_command(args: Any) -> int:
    """``sfdqn evaluate POLICY``: the policy in closed loop on each surface and seed (JSON)."""
    from sfdqn.following import SFDQNController, run_closed_loop
    from sfdqn.policy import SFDQNPolicy
    from sfdqn.presets import ReproduceConfig

    preset = ReproduceConfig.named(args.preset)
    cfg = parsed_config(args)
    positive(args.steps, "--steps")
    checked_store(args, cfg.preset)  # the same check of --data-dir as elsewhere
    loop, base = cfg.closed_loop, preset.closed_loop
    steps = aliased(args, args.steps, "--steps", loop.steps, base.steps, "--closed-loop.steps")
    if args.surfaces is not None and len(args.surfaces) == 0:
        raise UsageError("argument --surfaces: give at least one surface, or leave the flag out")
    surfaces = aliased(
        args, tuple(args.surfaces) if args.surfaces else None, "--surfaces", loop.surfaces,
        base.surfaces, "--closed-loop.surfaces",
    )  # fmt: skip
    loop = replace(loop, steps=steps, surfaces=tuple(surfaces))
    # the policy keeps the contact config and network it was trained with; flags that would
    # read it otherwise are refused, not ignored
    contact = cfg.env.contact if cfg.env.contact != preset.env.contact else None
    policy = SFDQNPolicy.load(args.policy, contact_cfg=contact)
    network = cfg.dqn.network
    if network != preset.dqn.network and network != policy.q_net.cfg:
        raise UsageError(
            f"--network.* flags do not apply to evaluate: {args.policy} holds its own network "
            f"({policy.q_net.cfg.model}, input {policy.q_net.cfg.image_input})"
        )
    env_cfg = replace(cfg.env, contact=policy.contact_cfg)  # the world measures as it trained
    rows = []
    for surface in loop.surfaces:
        for seed in cfg.closed_loop_seeds:
            run = run_closed_loop(
                SFDQNController(policy), surface=surface, seed=seed, env_cfg=env_cfg, cfg=loop
            )
            rows.append({"surface": surface, "seed": seed} | run.metrics.as_dict())
    print(json.dumps(rows, indent=1))
    return 0
