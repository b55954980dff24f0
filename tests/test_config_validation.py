"""Every config refuses nonsense in every field: type, finiteness, range, relations."""

import dataclasses
import math

import numpy as np
import pytest

from sfdqn.assumptions import all_configs, runtime_configs

CONFIGS = [*all_configs(), *runtime_configs()]

NEGATIVE_IS_MEANINGFUL = {
    # a penalty outside the band is a meaningful reward of Eq. 2
    ("RewardConfig", "reward_outside"),
    # joint angles: -1 rad lies within the youBot's limits of every joint
    ("ArmConfig", "q1"),
    ("ArmConfig", "q2"),
    ("ArmConfig", "q3_nominal"),
    ("ArmConfig", "q4_nominal"),
    ("ArmConfig", "q5"),
}
"""(config, field) pairs where a value of -1 is valid."""


def numeric_fields():
    for cls in CONFIGS:
        default = cls()
        for f in dataclasses.fields(cls):
            value = getattr(default, f.name)
            if isinstance(value, int | float) and not isinstance(value, bool):
                yield cls, f.name


def fields_of_kind(kind):
    for cls in CONFIGS:
        default = cls()
        for f in dataclasses.fields(cls):
            if isinstance(getattr(default, f.name), kind):
                yield cls, f.name


def make(cls, **changes):
    return cls(**changes)


def ident(case):
    return f"{case[0].__name__}.{case[1]}"


BAD_NUMBERS = {
    "nan": math.nan,
    "inf": math.inf,
    "-inf": -math.inf,
    "negative": -1,
    "string": "1",
    "bool": True,
    "none": None,
}


@pytest.mark.parametrize("bad", list(BAD_NUMBERS))
@pytest.mark.parametrize("case", list(numeric_fields()), ids=ident)
def test_every_numeric_field_refuses_nonsense(case, bad):
    cls, name = case
    if bad == "none" and (cls.__name__, name) == ("RuntimeConfig", "num_threads"):
        return  # None keeps the process's thread count (documented)
    if bad == "negative" and (cls.__name__, name) in NEGATIVE_IS_MEANINGFUL:
        make(cls, **{name: BAD_NUMBERS[bad]})
        return
    with pytest.raises((ValueError, TypeError)) as err:
        make(cls, **{name: BAD_NUMBERS[bad]})
    assert f"{cls.__name__}.{name}" in str(err.value), str(err.value)


def integer_fields():
    for cls, name in numeric_fields():
        kind = {f.name: f.type for f in dataclasses.fields(cls)}[name]
        if kind in ("int", "int | None"):
            yield cls, name


@pytest.mark.parametrize("case", list(integer_fields()), ids=ident)
def test_integer_fields_refuse_fractions(case):
    cls, name = case
    value = getattr(cls(), name)
    with pytest.raises((TypeError, ValueError), match=rf"{cls.__name__}\.{name}"):
        make(cls, **{name: value + 0.5})
    assert getattr(make(cls, **{name: np.int64(value)}), name) == value  # NumPy integers do


@pytest.mark.parametrize("case", list(fields_of_kind(bool)), ids=ident)
def test_bool_fields_refuse_other_types(case):
    cls, name = case
    for bad in ("yes", 1, None):
        with pytest.raises(TypeError, match=rf"{cls.__name__}\.{name}"):
            make(cls, **{name: bad})


@pytest.mark.parametrize("case", list(fields_of_kind(tuple)), ids=ident)
def test_tuple_fields_refuse_bad_items(case):
    cls, name = case
    value = getattr(cls(), name)
    first = value[0]
    if isinstance(first, str):
        bads = [("nope", *value[1:]), (), "flat"]
    elif isinstance(first, tuple):  # ReproduceConfig.model_seeds: (model, n) pairs
        bads = [((first[0], 0),), ((first[0], 1.5),), ("deep",)]
    else:
        bads = [(math.nan, *value[1:]), ("x", *value[1:]), "x"]
        if len(value) == 2:
            bads.append((value[1] + 1, value[0]))  # a range the wrong way round
    for bad in bads:
        with pytest.raises((ValueError, TypeError), match=rf"{cls.__name__}\.{name}"):
            make(cls, **{name: bad})


@pytest.mark.parametrize("case", list(fields_of_kind(tuple)), ids=ident)
def test_tuple_fields_take_lists(case):
    cls, name = case
    value = getattr(cls(), name)
    again = make(cls, **{name: list(value)})
    assert getattr(again, name) == value
    assert dataclasses.asdict(again) == dataclasses.asdict(cls())


def test_nested_configs_refuse_other_types():
    for cls in CONFIGS:
        default = cls()
        for f in dataclasses.fields(cls):
            if dataclasses.is_dataclass(getattr(default, f.name)):
                with pytest.raises(TypeError, match=rf"{cls.__name__}\.{f.name}"):
                    make(cls, **{f.name: "x"})


def test_a_network_given_as_a_dict_still_works():
    from sfdqn.dqn import DQNConfig
    from sfdqn.networks import NetworkConfig

    cfg = DQNConfig(network={"model": "deep", "hidden_units": 16})
    # a dict is read as a stored config: a field it lacks takes the value it had before the
    # field existed (the raw image), not today's default (the disc)
    assert cfg.network == NetworkConfig(model="deep", hidden_units=16, image_input="raw")
    with pytest.raises(TypeError, match=r"NetworkConfig\.hidden_units"):
        DQNConfig(network={"model": "deep", "hidden_units": "16"})


@pytest.mark.parametrize(
    ("make_bad", "match"),
    [
        (lambda: _dqn(num_steps=50, eval_every=100), r"eval_every must not exceed num_steps"),
        (lambda: _gel(unsafe_penetration=4.0), r"unsafe_penetration must not exceed"),
        (lambda: _contact(image_width=700), r"image_width must not exceed frame_width"),
        (lambda: _reward(reward_in_band=0.0), r"reward_in_band must exceed reward_outside"),
        (lambda: _reward(cr_min=50.0), r"cr_min <= cr_max"),
        (lambda: _behaviour(random_from=11), r"random_from <= period"),
        (lambda: _env(start_penetration=(0.2, 2.0)), r"below the unsafe penetration"),
        (lambda: _reproduce(literal_steps=5), r"literal_steps must be >= 10"),
        (lambda: _reproduce(seeds=(0, 0)), r"seeds must not repeat"),
        (lambda: _reproduce(ablation_seeds=9), r"ablation_seeds must be in \[1, 3\]"),
    ],
)
def test_relations_between_fields(make_bad, match):
    with pytest.raises(ValueError, match=match):
        make_bad()


def _dqn(**kw):
    from sfdqn.dqn import DQNConfig

    return DQNConfig(**kw)


def _gel(**kw):
    from sfdqn.sim.gelsight import GelSightConfig

    return GelSightConfig(**kw)


def _contact(**kw):
    from sfdqn.config import ContactConfig

    return ContactConfig(**kw)


def _reward(**kw):
    from sfdqn.config import RewardConfig

    return RewardConfig(**kw)


def _behaviour(**kw):
    from sfdqn.behaviour import BehaviourConfig

    return BehaviourConfig(**kw)


def _env(**kw):
    from sfdqn.env import EnvConfig

    return EnvConfig(**kw)


def _reproduce(**kw):
    from sfdqn.presets import ReproduceConfig

    return dataclasses.replace(ReproduceConfig.smoke(), **kw)


def test_presets_stay_valid():
    from sfdqn.dataset import DatasetConfig
    from sfdqn.dqn import DQNConfig
    from sfdqn.env import EnvConfig
    from sfdqn.experiments.band_probe import BandProbeConfig
    from sfdqn.presets import PRESETS, ReproduceConfig
    from sfdqn.sim.youbot import ArmConfig

    for preset in PRESETS:
        ReproduceConfig.named(preset)
    for model in ("shallow", "deep", "shallow_literal", "deep_literal"):
        DQNConfig.paper(model)
        DQNConfig.smoke(model)
    EnvConfig.paper(), EnvConfig.smoke(), EnvConfig.companion(), ArmConfig.paper()
    DatasetConfig.paper(), DatasetConfig.smoke(), BandProbeConfig.smoke()


def test_checks_keep_every_valid_value_as_it_was():
    # the checks store NumPy numbers as Python ones and nothing else: fingerprints hold
    for cls in CONFIGS:
        assert dataclasses.asdict(cls()) == dataclasses.asdict(cls())
    from sfdqn.dqn import DQNConfig

    cfg = DQNConfig(lr=np.float64(1e-4), num_steps=np.int64(100))
    assert type(cfg.lr) is float
    assert type(cfg.num_steps) is int
    assert cfg == DQNConfig(lr=1e-4, num_steps=100)


def test_a_number_beyond_float_range_names_its_field():
    from sfdqn.config import ContactConfig

    with pytest.raises(ValueError, match=r"ContactConfig.scale must be finite \(within float"):
        ContactConfig(scale=10**400)
    with pytest.raises(ValueError, match="a number of 401 digits"):
        ContactConfig(scale=10**400)


def test_m_has_an_upper_bound():
    from sfdqn.dqn import MAX_NUM_STEPS, DQNConfig

    assert DQNConfig(num_steps=MAX_NUM_STEPS).num_steps == MAX_NUM_STEPS
    for huge in (MAX_NUM_STEPS + 1, 10**12, 10**30):
        with pytest.raises(ValueError, match=r"DQNConfig\.num_steps"):
            DQNConfig(num_steps=huge)
