"""What the subcommands share: the flag aliases, the results folder, the dataset's name.

A field with two flags (``--steps`` and ``--dqn.num-steps``) takes either, and refuses two that
disagree; a dataset or training run made with a config other than the preset's is stored under
its own name (a fingerprint of that config), never over the preset's.
"""

from collections.abc import Iterator, Sequence
from dataclasses import asdict, fields, is_dataclass, replace
from typing import TYPE_CHECKING, Any

from sfdqn.commands.errors import UsageError

if TYPE_CHECKING:  # the heavy imports wait for a subcommand: `sfdqn --help` stays fast
    from sfdqn.experiments.store import Store
    from sfdqn.presets import ReproduceConfig


def positive(value: int | None, flag: str) -> None:
    """Refuse a flag's value below 1 (``None``, the flag not given, passes)."""
    if value is not None and value < 1:
        raise UsageError(f"argument {flag}: must be a positive integer, got {value}")


def non_negative(value: int | None, flag: str) -> None:
    """Refuse a flag's value below 0 (``None``, the flag not given, passes)."""
    if value is not None and value < 0:
        raise UsageError(f"argument {flag}: must be an integer >= 0, got {value}")


def given_flags(argv: Sequence[str]) -> frozenset[str]:
    """The long flags written on a command line (``--a.b=1`` as ``--a.b``; ``_`` as ``-``)."""
    return frozenset(
        t.split("=", 1)[0].replace("_", "-") for t in argv if t.startswith("--") and len(t) > 2
    )


def aliased(
    args: Any, alias: Any, alias_flag: str, value: Any, preset_value: Any, flag: str
) -> Any:
    """The value of a field that has two flags (``--steps`` and ``--dqn.num-steps``, say).

    Two flags given for one field must agree, whatever the preset's value: ``--model deep
    --network.model shallow`` is refused even though ``shallow`` is the preset's model.
    ``args.given_flags`` (:func:`given_flags`, set by :func:`sfdqn.cli.main`) says which flags
    were written; without it, a value other than the preset's counts as given.
    """
    if alias is None:
        return value
    given = flag.replace("_", "-") in getattr(args, "given_flags", frozenset())
    if (given or value != preset_value) and value != alias:
        raise UsageError(f"{alias_flag} {alias} and {flag} {value} disagree: give one of them")
    return alias


def parsed_config(args: Any) -> "ReproduceConfig":
    """The parsed config with ``--network.*`` in ``dqn.network`` (validated once more)."""
    cfg = args.config
    return replace(cfg, dqn=replace(cfg.dqn, network=args.network))


def checked_store(args: Any, preset: str) -> "Store":
    """The store of ``preset`` under ``--data-dir``, refused where a file stands in its way."""
    from sfdqn.experiments.store import Store

    store = Store.for_preset(preset, args.data_dir)
    for folder in (store.root.parent, store.root):
        if folder.exists() and not folder.is_dir():
            raise ValueError(f"{folder} is a file, not a folder: pass a folder as --data-dir")
    return store


def short_fingerprint(obj: Any) -> str:
    """An 8-hex fingerprint of a JSON-able description of a config."""
    from sfdqn.experiments.store import fingerprint

    return fingerprint(obj)[:8]


def dataset_name(cfg: "ReproduceConfig", preset: "ReproduceConfig") -> str:
    """The store name of the dataset ``cfg`` collects and splits.

    ``dataset``: the preset's. ``dataset-n<units>-s<seed>``: the preset's world and split with
    another N or data seed. ``dataset-<fingerprint>``: any other ``env`` or ``dataset``
    (the fingerprint covers both and the data seed). So no config overwrites another's file.
    """
    if (
        cfg.env == preset.env
        and cfg.dataset == preset.dataset
        and cfg.data_seed == preset.data_seed
    ):
        return "dataset"
    same_world = cfg.env == preset.env and (
        replace(cfg.dataset, num_units=preset.dataset.num_units) == preset.dataset
    )
    if same_world:
        return f"dataset-n{cfg.dataset.num_units}-s{cfg.data_seed}"
    key = {"env": asdict(cfg.env), "dataset": asdict(cfg.dataset), "data_seed": cfg.data_seed}
    return f"dataset-{short_fingerprint(key)}"


def _flag_values(obj: Any, path: tuple[str, ...], other: Any) -> Iterator[str]:
    """The flags that turn ``other`` into ``obj`` (both configs of one class)."""
    if is_dataclass(obj):
        for f in fields(obj):
            yield from _flag_values(getattr(obj, f.name), (*path, f.name), getattr(other, f.name))
        return
    if obj == other:
        return
    names = [p.replace("_", "-") for p in path]
    if isinstance(obj, bool):
        names[-1] = names[-1] if obj else f"no-{names[-1]}"
        yield "--" + ".".join(names)
        return
    flat = obj
    while isinstance(flat, tuple) and any(isinstance(x, tuple) for x in flat):
        flat = tuple(y for x in flat for y in (x if isinstance(x, tuple) else (x,)))
    text = " ".join(map(str, flat)) if isinstance(flat, tuple) else str(flat)
    yield f"--{'.'.join(names)} {text}"


def dataset_flags(cfg: "ReproduceConfig", preset: "ReproduceConfig", name: str) -> str:
    """The ``train`` flags that select the dataset ``name`` of ``cfg``."""
    if name.startswith("dataset-n"):
        return f"--units {cfg.dataset.num_units} --data-seed {cfg.data_seed}"
    flags = [*_flag_values(cfg.env, ("env",), preset.env)]
    flags += _flag_values(cfg.dataset, ("dataset",), preset.dataset)
    flags += _flag_values(cfg.data_seed, ("data_seed",), preset.data_seed)
    return " ".join(flags)
