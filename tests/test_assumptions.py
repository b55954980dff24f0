"""The assumption table is read from the configs' docstrings."""

from dataclasses import dataclass

import pytest

from sfdqn.assumptions import assumptions_of, field_docs
from sfdqn.config import ContactConfig, RewardConfig, ThresholdSelection


@dataclass(frozen=True)
class _Demo:
    """Demo.

    Attributes:
        a: From the paper, Sec. I.
        b: Assumption: 2, because
            reasons span lines.
    """

    a: int = 1
    b: int = 2


def test_field_docs_joins_continuation_lines():
    assert field_docs(_Demo) == {
        "a": "From the paper, Sec. I.",
        "b": "Assumption: 2, because reasons span lines.",
    }


def test_only_assumptions():
    rows = assumptions_of(_Demo)
    assert [(r.field, r.value) for r in rows] == [("b", "2")]
    assert len(assumptions_of(_Demo, only_assumptions=False)) == 2


def test_real_configs_document_every_field():
    for cls in (ContactConfig, RewardConfig, ThresholdSelection):
        docs = field_docs(cls)
        assert set(docs) == set(cls.__dataclass_fields__), cls
    names = {r.field for r in assumptions_of(ContactConfig, ThresholdSelection)}
    assert {"threshold", "max_false_rate", "exclusion_factor"} <= names


def test_not_a_dataclass():
    with pytest.raises(TypeError):
        assumptions_of(int)


def test_every_config_documents_every_field():
    from sfdqn.assumptions import all_configs

    for cls in all_configs():
        docs = field_docs(cls)
        missing = set(cls.__dataclass_fields__) - set(docs)
        assert not missing, f"{cls.__name__} does not document {sorted(missing)}"


def test_every_config_class_is_listed():
    import dataclasses
    import importlib
    import pkgutil

    import sfdqn
    from sfdqn.assumptions import all_configs, runtime_configs

    listed = set(all_configs()) | set(runtime_configs())
    found = set()
    for info in pkgutil.walk_packages(sfdqn.__path__, "sfdqn."):
        if ".plotting" in info.name or info.name.endswith(".cli"):
            continue
        module = importlib.import_module(info.name)
        for obj in vars(module).values():
            if (
                isinstance(obj, type)
                and dataclasses.is_dataclass(obj)
                and obj.__module__ == info.name
                and obj.__name__.endswith(("Config", "Rules", "Selection"))
            ):
                found.add(obj)
    extra = {c.__name__ for c in found - listed}
    # benchmark settings, and the arguments of the subcommands that run one study on its own
    # (which study runs, not what it assumes: its science is in the configs listed)
    allowed = {"SyntheticConfig", "RealismConfig", "SpeedConfig"}
    allowed |= {"InputStudyConfig", "MapClosedLoopConfig"}
    assert extra <= allowed, extra


def test_runtime_knobs_are_not_science():
    from sfdqn.assumptions import all_configs, runtime_configs

    assert not set(runtime_configs()) & set(all_configs())
    for cls in runtime_configs():
        docs = field_docs(cls)
        assert set(docs) == set(cls.__dataclass_fields__), cls
        assert not assumptions_of(cls), "runtime knobs are not assumptions of the method"
    science = {r.field for r in assumptions_of(*all_configs())}
    runtime = {"num_threads", "engine", "conv_backend", "eval_chunk", "flush_denormal"}
    assert not science & runtime


def test_module_constants_that_say_assumption_are_listed(tmp_path, monkeypatch):
    """A module constant whose docstring says "Assumption" joins the register; others do not."""
    import sys

    from sfdqn.assumptions import module_assumptions

    pkg = tmp_path / "fakepkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text('LIMIT = 3\n"""The largest. Assumption: three is enough."""\n')
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "mod.py").write_text(
        'X: int = 7\n"""Assumption: seven,\n    for a reason."""\n'
        'Y = 1\n"""Given by the paper."""\n'
        "Z = 2\n"
        'def f():\n    """Assumption in a function: not a constant."""\n'
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    rows = module_assumptions("fakepkg")
    assert [(r.config, r.field, r.value) for r in rows] == [
        ("fakepkg", "LIMIT", "3"),
        ("fakepkg.sub.mod", "X", "7"),
    ]
    assert rows[1].text == "Assumption: seven, for a reason."
    for name in [m for m in sys.modules if m.startswith("fakepkg")]:
        del sys.modules[name]
    found = {(r.config, r.field) for r in module_assumptions()}
    assert ("sfdqn.experiments.input_study.config", "THRESHOLD_SHIFTS") in found
    assert ("sfdqn.intervals", "CONFIDENCE") in found


def test_the_two_parts_split_the_register():
    """Appendix A's part and appendix B's: disjoint, together every config and constant."""
    from sfdqn.assumptions import PARTS, all_configs, module_assumptions
    from sfdqn.dataset import DatasetConfig
    from sfdqn.networks import NetworkConfig
    from sfdqn.sim.gelsight import GelSightConfig

    world, learning = (all_configs(p) for p in PARTS)
    assert world + learning == all_configs()
    assert GelSightConfig in world
    assert world[-1] is DatasetConfig
    assert NetworkConfig in learning
    constants = [{(r.config, r.field) for r in module_assumptions(part=p)} for p in PARTS]
    assert not constants[0] & constants[1]
    assert constants[0] | constants[1] == {(r.config, r.field) for r in module_assumptions()}
    assert ("sfdqn.env", "MAX_EPISODE_STEPS") in constants[0]  # EnvConfig's module
    assert ("sfdqn.intervals", "CONFIDENCE") in constants[1]  # a module with no config
    for bad in ("World", "rules", 1):
        with pytest.raises(ValueError, match="part must be one of"):
            all_configs(bad)
        with pytest.raises(ValueError, match="part must be one of"):
            module_assumptions(part=bad)


def test_long_dotted_names_get_break_opportunities():
    from sfdqn.plotting.book import breakable

    zw = "\u200b"
    assert breakable("see sfdqn.experiments.ceiling.horizon_for_bound now") == (
        f"see sfdqn.{zw}experiments.{zw}ceiling.{zw}horizon_{zw}for_{zw}bound now"
    )
    assert breakable("sfdqn.intervals and ContactConfig") == "sfdqn.intervals and ContactConfig"
    assert breakable("config/youbot-manipulator.cfg)") == f"config/{zw}youbot-manipulator.{zw}cfg)"
    with pytest.raises(TypeError, match="text must be a string"):
        breakable(None)


def test_each_appendix_table_fits_the_page_word_by_word():
    """No cell of a register holds a run of more than 28 characters a browser cannot break."""
    import re

    from sfdqn.plotting.book import assumption_table

    for part in ("world", "learning"):
        table = assumption_table(part).reset_index()
        words = [
            w for v in table.astype(str).to_numpy().ravel() for w in re.split(r"[\s\u200b]", v)
        ]
        assert max(map(len, words)) <= 28, max(words, key=len)


def test_each_appendix_table_holds_its_part_in_plain_words():
    from sfdqn.assumptions import all_configs, assumptions_of, module_assumptions
    from sfdqn.plotting.book import assumption_table

    world, learning = assumption_table("world"), assumption_table("learning")
    assert len(world) + len(learning) == len(assumptions_of(*all_configs())) + len(
        module_assumptions()
    )
    assert list(world.columns) == ["value", "reason"]
    assert world.loc[("ContactConfig", "threshold"), "value"] == "10"
    assert learning.loc[("sfdqn.intervals", "CONFIDENCE"), "value"] == "0.95"
    assert not world.index.intersection(learning.index).size
    assert not any("``" in r or ":class:" in r for r in [*world["reason"], *learning["reason"]])
    with pytest.raises(ValueError, match="part must"):
        assumption_table(None)
    with pytest.raises(ValueError, match="part must be one of"):
        assumption_table("rules")
