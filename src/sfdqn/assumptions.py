"""Every value the paper does not give, gathered from the configs' own docstrings. Appendices A, B.

Each config dataclass documents its fields in a Google-style ``Attributes:`` section, and every
field whose value the paper does not give says ``Assumption`` there, with the reason. This module
reads those sections, so the tables of appendices A and B are made from the code and cannot
drift from it. The two appendices split the configs in :data:`PARTS`: appendix A the world, its
sensor and the data collected in it; appendix B the learning, the studies and the rules.

Values that are module constants rather than config fields (a limit, the intervals' coverage,
the threshold shifts of the input study) say ``Assumption`` in the docstring under them;
:func:`module_assumptions` reads those from the package's source.

The table lists the science only: what the runs compute. How they execute (threads, engine,
convolution kernels, chunk sizes, checkpoint period, worker processes) is
:class:`sfdqn.runtime.RuntimeConfig` and ``ReproduceConfig.workers``, which change speed (and at
most the low digits of the weights), not the method; :func:`runtime_configs` names them.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path

__all__ = [
    "PARTS",
    "Assumption",
    "all_configs",
    "assumptions_of",
    "field_docs",
    "module_assumptions",
    "runtime_configs",
]

_FIELD = re.compile(r"^(\w+):\s*(.*)$")

PARTS: tuple[str, ...] = ("world", "learning")
"""The two parts of the register, one appendix each: ``"world"``, the configs of the simulated
robot, surface and sensor, the reward, the behaviour policy and the dataset (chapters 1-4,
appendix A); ``"learning"``, those of the network, Algorithm 2 and every later study and rule
(chapters 5-12, appendix B). A module constant belongs to the part of the configs defined in
its module (``"learning"`` where its module defines none)."""


def _check_part(part: str | None) -> None:
    if part is not None and part not in PARTS:
        raise ValueError(f"part must be one of {PARTS} or None, got {part!r}")


@dataclass(frozen=True)
class Assumption:
    """One documented field of a config.

    Attributes:
        config: Name of the config class.
        field: Name of the field.
        value: Its default value, as text.
        text: The field's documentation.
    """

    config: str
    field: str
    value: str
    text: str


def field_docs(cls: type) -> dict[str, str]:
    """The ``Attributes:`` entries of a dataclass's docstring, one joined line per field."""
    doc = inspect.getdoc(cls) or ""
    lines = doc.splitlines()
    try:
        start = next(i for i, line in enumerate(lines) if line.strip() == "Attributes:")
    except StopIteration:
        return {}
    out: dict[str, list[str]] = {}
    current: str | None = None
    indent: int | None = None
    for line in lines[start + 1 :]:
        if not line.strip():
            continue
        lead = len(line) - len(line.lstrip())
        if indent is None:
            indent = lead
        if lead < indent:
            break
        m = _FIELD.match(line.strip())
        if lead == indent and m:
            current = m.group(1)
            out[current] = [m.group(2)]
        elif current is not None:
            out[current].append(line.strip())
    return {k: " ".join(v) for k, v in out.items()}


def assumptions_of(*configs: type, only_assumptions: bool = True) -> list[Assumption]:
    """The documented fields of the given config dataclasses.

    Args:
        *configs: Dataclass types (not instances).
        only_assumptions: Keep only fields whose documentation says "Assumption".

    Returns:
        One :class:`Assumption` per field, in declaration order.
    """
    rows = []
    for cls in configs:
        if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
            raise TypeError(f"expected a dataclass type, got {cls!r}")
        docs = field_docs(cls)
        default = cls()
        for f in dataclasses.fields(cls):
            text = docs.get(f.name, "")
            if only_assumptions and "assumption" not in text.lower():
                continue
            value = getattr(default, f.name)
            rows.append(Assumption(cls.__name__, f.name, repr(value), text))
    return rows


def module_assumptions(package: str = "sfdqn", part: str | None = None) -> list[Assumption]:
    """The module constants of ``package`` whose docstring says "Assumption", in module order.

    With ``part`` (one of :data:`PARTS`), only the constants of that part: ``"world"`` those of
    a module that defines a config of :func:`all_configs` ``("world")``, ``"learning"`` the rest.

    A constant's docstring is the string statement right after its assignment at module level
    (as Sphinx reads it); Python keeps no such string at run time, so each module's source is
    parsed (:mod:`ast`, nothing of it runs but the import that gives the value). ``config`` of
    each row is the module's name, ``field`` the constant's, ``value`` its ``repr``.
    """
    import ast
    import importlib
    import importlib.util
    import pkgutil

    _check_part(part)
    root = importlib.import_module(package)
    found = pkgutil.walk_packages(root.__path__, prefix=f"{package}.")
    names = [package, *sorted(m.name for m in found)]
    rows = []
    for name in names:
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None or not spec.origin.endswith(".py"):
            continue
        body = ast.parse(Path(spec.origin).read_text(encoding="utf-8")).body
        for stmt, after in pairwise(body):
            if not isinstance(stmt, ast.Assign | ast.AnnAssign):
                continue
            target = stmt.targets[0] if isinstance(stmt, ast.Assign) else stmt.target
            doc = after.value.value if isinstance(after, ast.Expr) else None
            if not isinstance(target, ast.Name) or not isinstance(doc, str):
                continue
            if "assumption" not in doc.lower():
                continue
            value = getattr(importlib.import_module(name), target.id)
            rows.append(Assumption(name, target.id, repr(value), " ".join(doc.split())))
    if part is None:
        return rows
    world = {cls.__module__ for cls in all_configs("world")}
    return [r for r in rows if (r.config in world) == (part == "world")]


def all_configs(part: str | None = None) -> list[type]:
    """Every config dataclass of the package, in the order of the pipeline (chapters 1-12).

    With ``part`` (one of :data:`PARTS`), only that part's: ``"world"`` up to and including
    :class:`~sfdqn.dataset.DatasetConfig`, ``"learning"`` the rest.
    """
    _check_part(part)
    from sfdqn.behaviour import BehaviourConfig, CollectConfig, SubsetConfig
    from sfdqn.claims import ClaimRules
    from sfdqn.config import ContactConfig, RewardConfig, ThresholdSelection
    from sfdqn.dataset import DatasetConfig
    from sfdqn.dqn import DQNConfig
    from sfdqn.env import EnvConfig
    from sfdqn.experiments.band_probe import BandProbeConfig
    from sfdqn.experiments.ceiling import CeilingConfig, LookaheadConfig
    from sfdqn.experiments.interval_coverage import CoverageConfig
    from sfdqn.experiments.online import OnlineConfig
    from sfdqn.experiments.real_frames import RealBenchmarkConfig
    from sfdqn.experiments.tabular import TabularConfig
    from sfdqn.experiments.transfer import TransferRules
    from sfdqn.following import ClosedLoopConfig
    from sfdqn.networks import NetworkConfig
    from sfdqn.presets import ReproduceConfig
    from sfdqn.sim.gelsight import GelSightConfig
    from sfdqn.sim.surface import SurfaceConfig
    from sfdqn.sim.youbot import ArmConfig

    configs = [
        ContactConfig,
        ThresholdSelection,
        RewardConfig,
        ArmConfig,
        SurfaceConfig,
        GelSightConfig,
        EnvConfig,
        BehaviourConfig,
        SubsetConfig,
        CollectConfig,
        DatasetConfig,
        NetworkConfig,
        DQNConfig,
        ClosedLoopConfig,
        OnlineConfig,
        BandProbeConfig,
        TabularConfig,
        CeilingConfig,
        LookaheadConfig,
        RealBenchmarkConfig,
        ReproduceConfig,
        ClaimRules,
        TransferRules,
        CoverageConfig,
    ]
    if part is None:
        return configs
    split = configs.index(DatasetConfig) + 1
    return configs[:split] if part == "world" else configs[split:]


def runtime_configs() -> list[type]:
    """The config dataclasses of runtime knobs (speed only), kept out of the assumptions table."""
    from sfdqn.runtime import RuntimeConfig

    return [RuntimeConfig]
