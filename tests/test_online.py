"""Stable-Baselines3's learners online in the same world (sfdqn.experiments.online)."""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from sfdqn.cli import main
from sfdqn.env import ENV_ID, EnvConfig
from sfdqn.experiments.online import (
    OnlineConfig,
    OnlineResult,
    _make_model,
    online_findings,
    online_study,
    online_task,
    stored_online_study,
)
from sfdqn.experiments.store import Store
from sfdqn.networks import build_q_net, count_parameters
from sfdqn.presets import ReproduceConfig

SMOKE = ReproduceConfig.smoke()
TINY = OnlineConfig(algorithms=("dqn",), seeds=(0,), budgets=(40,), dqn_target_update=16)


def test_config_is_checked():
    with pytest.raises(ValueError, match="algorithms"):
        OnlineConfig(algorithms=("a2c",))
    with pytest.raises(ValueError, match="budgets"):
        OnlineConfig(budgets=(200, 100))
    with pytest.raises(TypeError, match="seeds"):
        OnlineConfig(seeds=(0.5,))
    with pytest.raises(ValueError, match="dqn_learning_rate"):
        OnlineConfig(dqn_learning_rate=0.0)


def test_sb3_dqn_has_the_network_of_fig_5():
    """The feature extractor and SB3's head are the shallow Q-network, parameter for parameter."""
    env = gym.make(ENV_ID, cfg=EnvConfig.smoke())
    model = _make_model("dqn", env, OnlineConfig(), gamma=0.9, seed=0)
    ours = build_q_net("shallow")
    assert count_parameters(model.q_net) == count_parameters(ours)
    convs = [m for m in model.q_net.modules() if m.__class__.__name__ == "Conv2d"]
    assert [(c.out_channels, c.kernel_size, c.stride) for c in convs] == [
        (8, (4, 4), (4, 4)),
        (16, (3, 3), (2, 2)),
    ]


def test_one_run_is_deterministic(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # where SB3's logger makes folders
    task = ("dqn", 0, TINY, SMOKE.env, SMOKE.closed_loop, ("flat",), (100,), 0.9)
    first, again = online_task(task), online_task(task)
    assert not list(tmp_path.glob("SB3-*"))  # no SB3-<time> folder left behind
    strip = [{k: v for k, v in p.items() if k != "seconds"} for p in first]
    assert strip == [{k: v for k, v in p.items() if k != "seconds"} for p in again]
    assert [p["steps"] for p in first] == [40]
    assert 0.0 <= first[0]["share_in_band"] <= 1.0


@pytest.fixture(scope="module")
def smoke_result(tmp_path_factory):
    store = Store(tmp_path_factory.mktemp("online") / "smoke")
    return store, online_study(SMOKE, store, OnlineConfig.smoke(), workers=1, progress=False)


def test_smoke_study_points_references_and_cache(smoke_result):
    store, result = smoke_result
    online = OnlineConfig.smoke()
    assert len(result.points) == len(online.algorithms) * len(online.seeds) * len(online.budgets)
    for p in result.points:
        assert 0.0 <= p.share_in_band <= 1.0
        assert set(p.by_surface) == set(SMOKE.closed_loop.surfaces)
        assert p.share_in_band == pytest.approx(np.mean(list(p.by_surface.values())))
    assert "proportional" in result.references
    assert sorted(result.constant_actions) == list(range(9))
    _action, share = result.best_constant()
    assert all(np.mean(list(v.values())) <= share for v in result.constant_actions.values())
    # the typed result reads its JSON back unchanged; the store holds it; a rerun reuses it
    assert OnlineResult.from_json(result.to_json()).to_json() == result.to_json()
    assert stored_online_study(SMOKE, store, online).to_json() == result.to_json()
    assert online_study(SMOKE, store, online, workers=1, progress=False).to_json() == (
        result.to_json()
    )
    assert stored_online_study(SMOKE, store, OnlineConfig(seeds=(5,))) is None  # another question
    text = online_findings(result)
    assert "DQN" in text
    assert "proportional" in text


def test_an_edited_result_is_not_believed(smoke_result, tmp_path):
    store, _result = smoke_result
    copy = Store(tmp_path / "smoke")
    copy.root.mkdir(parents=True)
    held = json.loads(store.path("online.json").read_text())
    held["result"]["points"][0]["share_in_band"] = 0.999
    copy.path("online.json").write_text(json.dumps(held))
    assert stored_online_study(SMOKE, copy, OnlineConfig.smoke()) is None


def test_command_prints_the_table(tmp_path: Path, capsys):
    argv = ["online-study", "--preset", "smoke", "--quiet", "--data-dir", str(tmp_path)]
    argv += ["--algorithms", "dqn", "--budgets", "40", "--dqn-target-update", "16"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "dqn" in out
    assert "online.json" in out
    assert main([*argv[:-2], "--dqn-target-update", "0"]) == 2
    assert "dqn_target_update" in capsys.readouterr().err


def test_constant_points_are_the_points_of_a_constant_action():
    from sfdqn.experiments.online import OnlinePoint
    from sfdqn.intervals import Interval

    constants = {0: {"flat": 0.5, "sine": 0.0}, 1: {"flat": 0.25, "sine": 0.75}}
    same = OnlinePoint("dqn", 0, 10, 0.5, {"flat": 0.25, "sine": 0.75}, 1.0)
    other = OnlinePoint("ppo", 0, 10, 0.5, {"flat": 0.5, "sine": 0.5}, 1.0)
    result = OnlineResult(
        config=OnlineConfig(seeds=(0,), budgets=(10,)),
        dataset_units=100,
        surfaces=("flat", "sine"),
        world_seeds=(1,),
        points=(same, other),
        references={"proportional": Interval(0.9, np.nan, np.nan, 1, 0.95)},
        constant_actions=constants,
    )
    assert result.constant_points() == [(same, 1)]
    assert result.best_constant() == (1, 0.5)  # mean shares 0.25 and 0.5
    assert "1 of the 2 online points" in online_findings(result)


def test_findings_say_what_the_offline_dataset_bought():
    from sfdqn.experiments.online import OnlinePoint
    from sfdqn.intervals import Interval

    point = OnlinePoint("dqn", 0, 10, 0.2, {"flat": 0.2}, 1.0)
    result = OnlineResult(
        config=OnlineConfig(algorithms=("dqn",), seeds=(0,), budgets=(10,)),
        dataset_units=100,
        surfaces=("flat",),
        world_seeds=(1,),
        points=(point,),
        references={"proportional": Interval(0.9, np.nan, np.nan, 1, 0.95)},
    )
    high = {"SFDQN (x)": Interval(0.6, 0.5, 0.7, 3, 0.95)}
    low = {"SFDQN (x)": Interval(0.15, 0.1, 0.3, 3, 0.95)}
    assert "above every online learner's interval" in online_findings(result, high)
    assert "not clearly above them" in online_findings(result, low)
    assert "What the offline dataset bought" not in online_findings(result)


def test_map_input_references_take_the_cell_that_differs_in_its_input_only():
    from sfdqn.experiments.map_results import MapClosedLoopResult, MapLoopCell
    from sfdqn.experiments.online import OnlinePoint, map_input_references

    point = OnlinePoint("dqn", 0, 10, 0.2, {"flat": 0.2}, 1.0)
    result = OnlineResult(
        config=OnlineConfig(algorithms=("dqn",), seeds=(0,), budgets=(10,)),
        dataset_units=100,
        surfaces=("flat", "sine"),
        world_seeds=(1, 2),
        points=(point,),
        references={},
    )
    book = ReproduceConfig.companion()
    delta = book.env.arm.delta
    fields = lambda kind, d: {"env.arm.delta": d, "dqn.network.image_input": kind}  # noqa: E731
    cells = (
        MapLoopCell(0, fields("disc", 2 * delta), (0, 1), 4, {}),  # another step: not the book's
        MapLoopCell(1, fields("disc", delta), (0, 1), 4, {}),
        MapLoopCell(2, fields("mask", delta), (0,), 4, {}),
    )
    rows = []
    for cell, share in ((0, 0.9), (1, None), (2, 0.3)):
        for seed in (0, 1):
            for surface in ("flat", "sine"):
                for world in (1, 2):
                    value = share if share is not None else 0.5 + 0.1 * seed
                    rows.append({"cell": cell, "policy_seed": seed, "surface": surface,
                                 "seed": world, "share_in_band": value})  # fmt: skip
            rows.append({"cell": cell, "policy_seed": None, "surface": "flat", "seed": 1,
                         "share_in_band": 1.0, "controller": "proportional"})  # fmt: skip
    rows = [r for r in rows if not (r["cell"] == 2 and r["policy_seed"] == 1)]
    rows.append({"cell": 2, "policy_seed": 1, "surface": "flat", "seed": 1, "share_in_band": 0.3})
    loop = MapClosedLoopResult(1, "conditions-map", ("flat", "sine"), (1, 2), cells, tuple(rows), 1)
    refs = map_input_references(result, loop, book, kinds=("disc", "mask", "difference"))
    assert list(refs) == ["SFDQN (shallow, disc input)", "SFDQN (shallow, mask input)"]
    disc = refs["SFDQN (shallow, disc input)"]
    assert disc.n == 2
    assert disc.estimate == pytest.approx(0.55)
    mask = refs["SFDQN (shallow, mask input)"]
    assert mask.n == 1
    assert mask.estimate == pytest.approx(0.3)


def one_learner_result() -> OnlineResult:
    """One DQN point at 20 % in band, the proportional controller at 90 %."""
    from sfdqn.experiments.online import OnlinePoint
    from sfdqn.intervals import Interval

    result = OnlineResult(
        config=OnlineConfig(algorithms=("dqn",), seeds=(0,), budgets=(10,)),
        dataset_units=100,
        surfaces=("flat",),
        world_seeds=(1,),
        points=(OnlinePoint("dqn", 0, 10, 0.2, {"flat": 0.2}, 1.0),),
        references={"proportional": Interval(0.9, np.nan, np.nan, 1, 0.95)},
    )
    return result


def test_findings_say_how_to_draw_the_disc_line():
    result = one_learner_result()
    assert "sfdqn map-closed-loop" in online_findings(result, map_loop_ran=False)
    assert "map-closed-loop" not in online_findings(result, map_loop_ran=True)
    assert "map-closed-loop" not in online_findings(result)


def test_findings_read_each_sfdqn_line_against_the_proportional_controller():
    from sfdqn.intervals import Interval

    result = one_learner_result()
    lines = {
        "SFDQN (a)": Interval(0.5, 0.4, 0.6, 3, 0.95),
        "SFDQN (b)": Interval(0.89, 0.85, 0.95, 3, 0.95),
    }
    text = online_findings(result, lines)
    assert "SFDQN (a) -40.0 points (below it)" in text
    assert "SFDQN (b) -1.0 points (its interval holding it)" in text
