"""The ``sfdqn`` command: ``collect``, ``train``, ``evaluate``, ``reproduce``. Chapter 8.

Every subcommand takes ``--preset companion|paper|smoke`` and writes under ``data/<preset>/``
(or ``--data-dir``). ``sfdqn reproduce --preset companion`` regenerates every number and figure
of the book; a second run reuses every stage that is complete and valid.

Every error is one line on stderr and exit status 2 (``--debug`` shows the traceback instead).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line: ``sfdqn <command>: error: ...``."""

    def error(self, message: str) -> NoReturn:
        """Print the error on one line with a pointer to ``--help`` and exit with status 2."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _int_at_least(low: int, what: str) -> Callable[[str], int]:
    """An argparse type: an integer >= ``low``, its error naming ``what`` it must be."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be {what}, got {value}")
        return value

    return parse


_positive_int = _int_at_least(1, "a positive integer")
_seed = _int_at_least(0, "an integer >= 0")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--preset",
        choices=("companion", "paper", "smoke"),  # sfdqn.reproduce.PRESETS (tested)
        default="companion",
        help="companion: the book, the paper's protocol with delta = 0.0003 rad (default); "
        "paper: the paper's values wherever it gives them, delta = 0.2 rad included; "
        "smoke: seconds, for tests",
    )
    p.add_argument(
        "--data-dir",
        type=Path,
        default=None,
        help="results folder root (default: $SFDQN_DATA_DIR or the checkout's data/)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--debug", action="store_true", help="show the traceback of an error")


def _setup(args: argparse.Namespace):
    from sfdqn.experiments.store import Store
    from sfdqn.reproduce import ReproduceConfig

    cfg = ReproduceConfig.named(args.preset)
    store = Store.for_preset(cfg.preset, args.data_dir)
    for folder in (store.root.parent, store.root):
        if folder.exists() and not folder.is_dir():
            raise ValueError(f"{folder} is a file, not a folder: pass a folder as --data-dir")
    return cfg, store


def _dataset_choice(cfg, units: int | None, seed: int | None):  # type: ignore[no-untyped-def]
    """The config and store name of the dataset ``--units`` / ``--data-seed`` ask for.

    The preset's own dataset is ``dataset``; any other size or seed is its own file,
    ``dataset-n<units>-s<seed>``, so that it never replaces the one ``reproduce`` reads.
    """
    from dataclasses import replace

    units = cfg.dataset.num_units if units is None else units
    seed = cfg.data_seed if seed is None else seed
    if (units, seed) == (cfg.dataset.num_units, cfg.data_seed):
        return cfg, "dataset"
    cfg = replace(cfg, dataset=replace(cfg.dataset, num_units=units), data_seed=seed)
    return cfg, f"dataset-n{units}-s{seed}"


def _collect(args: argparse.Namespace) -> int:
    from sfdqn.experiments.store import get_dataset

    cfg, store = _setup(args)
    cfg, name = _dataset_choice(cfg, args.units, args.seed)
    ds = get_dataset(cfg, store, name=name, progress=not args.quiet)
    path = store.path(f"{name}.npz")
    print(f"{path}: {ds.num_units} units, {ds.num_frames} frames, {ds.num_episodes} episodes")
    if name != "dataset":
        print(f"train on it with: sfdqn train --preset {args.preset} {_dataset_flags(name)}")
    return 0


def _dataset_flags(name: str) -> str:
    """The ``train`` flags that select the named dataset ``dataset-n<units>-s<seed>``."""
    units, seed = name.removeprefix("dataset-n").split("-s")
    return f"--units {units} --data-seed {seed}"


def _train(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from sfdqn.experiments.store import get_dataset, get_split, get_training

    cfg, store = _setup(args)
    dqn = replace(cfg.dqn, network=replace(cfg.dqn.network, model=args.model))
    if args.update is not None:
        dqn = replace(dqn, update=args.update)
    if args.steps is not None:
        if args.steps < dqn.eval_every:
            raise ValueError(
                f"--steps {args.steps} is shorter than one evaluation period of the "
                f"{cfg.preset} preset (E = {dqn.eval_every} timeSteps): no evaluation would run"
            )
        dqn = replace(dqn, num_steps=args.steps)
    cfg, dataset = _dataset_choice(cfg, args.units, args.data_seed)
    ds = get_dataset(cfg, store, name=dataset, progress=not args.quiet)
    train_ds, test_ds = get_split(cfg, ds)
    name = f"train/{args.model}-{dqn.update}-s{args.seed}"
    if args.steps is not None:
        name += f"-m{args.steps}"
    if dataset != "dataset":
        name += f"-{dataset}"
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


def _evaluate(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from sfdqn.evaluate import SFDQNController, run_closed_loop
    from sfdqn.policy import SFDQNPolicy

    cfg, _ = _setup(args)
    policy = SFDQNPolicy.load(args.policy)
    surfaces = args.surfaces or list(cfg.closed_loop.surfaces)
    loop = cfg.closed_loop if args.steps is None else replace(cfg.closed_loop, steps=args.steps)
    rows = []
    for surface in surfaces:
        for seed in cfg.closed_loop_seeds:
            run = run_closed_loop(
                SFDQNController(policy), surface=surface, seed=seed, env_cfg=cfg.env, cfg=loop
            )
            rows.append({"surface": surface, "seed": seed} | run.metrics.as_dict())
    print(json.dumps(rows, indent=1))
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from sfdqn.reproduce import reproduce

    cfg, store = _setup(args)
    results = reproduce(cfg, store, progress=not args.quiet)
    print(f"results: {store.path('results.json')} ({results['total_seconds']:.0f} s)")
    for stage, seconds in results["timings"].items():
        print(f"  {stage:16s} {seconds:8.1f} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``sfdqn``."""
    parser = _Parser(
        prog="sfdqn",
        description="Surface following with deep RL and a (simulated) GelSight sensor.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser(
        "collect",
        help="collect the offline dataset with Algorithm 1",
        description="Collect the offline dataset with the behaviour policy "
        "(Algorithm 1) in the simulated world.",
    )
    _common(p)
    p.add_argument(
        "--units", type=_positive_int, default=None, help="N units (default: the preset's)"
    )
    p.add_argument("--seed", type=_seed, default=None, help="collection seed (default: 0)")
    p.set_defaults(func=_collect)

    p = sub.add_parser(
        "train",
        help="train SFDQN offline with Algorithm 2",
        description="Train an SFDQN Q-network offline (Algorithm 2) on the "
        "preset's dataset; resumes an interrupted run.",
    )
    _common(p)
    p.add_argument(
        "--model",
        choices=("shallow", "deep", "shallow_literal", "deep_literal"),
        default="shallow",
        help="Q-network of Fig. 5 (default: shallow)",
    )
    p.add_argument("--seed", type=_seed, default=0, help="training seed (default: 0)")
    p.add_argument(
        "--update",
        choices=("per_unit", "minibatch"),
        default=None,
        help="one gradient step per unit (the algorithm box) or per minibatch of T",
    )
    p.add_argument(
        "--steps",
        type=_positive_int,
        default=None,
        help="M timeSteps, at least one evaluation period E (default: the preset's)",
    )
    p.add_argument(
        "--units",
        type=_positive_int,
        default=None,
        help="train on the dataset of N units that `collect --units N` wrote "
        "(default: the preset's dataset)",
    )
    p.add_argument(
        "--data-seed",
        type=_seed,
        default=None,
        help="... collected with this seed (`collect --seed`; default: the preset's)",
    )
    p.set_defaults(func=_train)

    p = sub.add_parser(
        "evaluate",
        help="run a trained policy in closed loop",
        description="Let a trained policy follow the test surfaces in the "
        "simulator and print the closed-loop metrics.",
    )
    _common(p)
    p.add_argument("policy", type=Path, help="a policy file written by train")
    p.add_argument("--surfaces", nargs="*", default=None, help="surfaces (default: the test set)")
    p.add_argument(
        "--steps", type=_positive_int, default=None, help="actions per run (default: the preset's)"
    )
    p.set_defaults(func=_evaluate)

    p = sub.add_parser(
        "reproduce",
        help="regenerate every number and figure",
        description="Run every stage (dataset, training runs, closed loop, "
        "ablations); complete and valid stages are reused.",
    )
    _common(p)
    p.set_defaults(func=_reproduce)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``sfdqn`` command.

    Returns:
        0 on success; 2 after an error, printed on one line of stderr (with ``--debug``, the
        error propagates with its traceback); 130 when interrupted.
    """
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        if args.debug:
            raise
        print(f"sfdqn {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if args.debug:
            raise
        print(f"sfdqn {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2


def _one_line(exc: BaseException) -> str:
    """An exception as one line: its message (the type's name too, for unexpected kinds)."""
    text = " ".join(str(exc).split()) or "no message"
    if isinstance(exc, ValueError | FileNotFoundError | TypeError):
        return text
    return f"{type(exc).__name__}: {text} (--debug for the traceback)"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
