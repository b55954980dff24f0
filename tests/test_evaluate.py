"""Closed-loop metrics on hand-built traces."""

import numpy as np
import pytest

from sfdqn.following import closed_loop_metrics


def test_hand_built_trace():
    #        lost  band  band  over  lost  lost  band
    trace = [0.0, 25.0, 40.0, 60.0, 1.0, 0.0, 30.0]
    unsafe = np.array([False, False, False, True, False, False, False])
    m = closed_loop_metrics(trace, unsafe)
    assert m.steps == 7
    assert m.share_in_band == pytest.approx(3 / 7)
    # |cr - 30|: 30, 5, 10, 30, 29, 30, 0 -> 134 / 7
    assert m.mean_abs_error == pytest.approx(134 / 7)
    assert m.contact_losses == 2  # starts off the surface, then leaves it once more
    assert m.share_no_contact == pytest.approx(3 / 7)
    assert m.unsafe_contacts == 1
    assert m.max_contact_rate == 60.0


def test_perfect_run():
    m = closed_loop_metrics(np.full(10, 30.0))
    assert m.share_in_band == 1.0
    assert m.mean_abs_error == 0.0
    assert m.contact_losses == 0
    assert m.unsafe_contacts == 0


@pytest.mark.parametrize("bad", [[], [[1.0]], [np.nan], [-1.0], [1001.0]])
def test_bad_trace(bad):
    with pytest.raises(ValueError, match="contact_rates"):
        closed_loop_metrics(bad)


def test_bad_unsafe():
    with pytest.raises(ValueError, match="unsafe"):
        closed_loop_metrics([1.0, 2.0], [0, 1])


@pytest.mark.parametrize("bad", [["1", "2"], [True, False]])
def test_text_and_truth_values_are_not_contact_rates(bad):
    with pytest.raises(TypeError, match="contact_rates must be numbers"):
        closed_loop_metrics(bad)


@pytest.mark.parametrize("planned", [-5, 0, 2.5, True, "4"])
def test_planned_steps_is_a_positive_integer(planned):
    with pytest.raises(ValueError, match="planned_steps must be a positive integer"):
        closed_loop_metrics([30.0, 30.0], planned_steps=planned)


def test_early_stop_counts_missing_steps_out_of_band():
    m = closed_loop_metrics([30.0, 30.0], planned_steps=4)
    assert m.share_in_band == 0.5
    assert m.steps == 2


# --- controllers and runs ------------------------------------------------------------------


def _info(rate: float) -> dict:
    return {"contact_rate": rate}


def test_proportional_controller_quantises_the_command():
    from sfdqn.following import ProportionalController

    c = ProportionalController(increase_action=7, decrease_action=1, delta=0.001)  # 1 step per 5
    assert c({}, _info(0.0)) == 7
    assert c({}, _info(27.6)) == 4  # error 2.4 < half a step
    assert c({}, _info(27.4)) == 7  # error 2.6 > half a step
    assert c({}, _info(33.0)) == 1
    assert c({}, _info(30.0)) == 4


class _FakeEnv:
    def __init__(self, probe):
        self.unwrapped = self
        self._probe = np.asarray(probe, dtype=float)

    def probe_actions(self):
        return self._probe


def test_oracle_picks_closest_to_ideal_and_breaks_ties_by_analysis():
    from sfdqn.following import OracleController

    effects = np.array([-3, -2, -1, 0.1, 0, -0.1, 1, 2, 3], dtype=float)
    c = OracleController(effects)
    c.reset(_FakeEnv([0, 10, 20, 28, 25, 33, 40, 50, 60]))
    assert c({}, _info(25.0)) == 3  # 28 is closest to 30
    c.reset(_FakeEnv(np.zeros(9)))
    assert c({}, _info(0.0)) == 8  # out of contact: the strongest push in
    c.reset(_FakeEnv(np.full(9, 80.0)))
    assert c({}, _info(80.0)) == 0  # pressed too hard, all equal: the strongest pull out


def test_random_and_behaviour_controllers_are_seeded():
    from sfdqn.behaviour import default_subsets
    from sfdqn.following import BehaviourController, RandomController

    r1 = [RandomController(np.random.default_rng(0))({}, _info(0)) for _ in range(5)]
    r2 = [RandomController(np.random.default_rng(0))({}, _info(0)) for _ in range(5)]
    assert r1 == r2
    b = BehaviourController(default_subsets(), np.random.default_rng(0))
    acts = [b({}, _info(100.0)) for _ in range(4)]  # partial rule, above cr_ideal
    assert not set(acts) & set(default_subsets().increase)


def test_closed_loop_run_is_deterministic_and_measured():
    from sfdqn.env import EnvConfig
    from sfdqn.following import ClosedLoopConfig, ProportionalController, run_closed_loop

    delta = EnvConfig().arm.delta
    cfg = ClosedLoopConfig(steps=15)
    runs = [
        run_closed_loop(ProportionalController(7, 1, delta), surface="sine", seed=5, cfg=cfg)
        for _ in range(2)
    ]
    np.testing.assert_array_equal(runs[0].contact_rates, runs[1].contact_rates)
    assert runs[0].metrics == runs[1].metrics
    assert runs[0].metrics.steps == 15
    assert runs[0].metrics == closed_loop_metrics(
        runs[0].contact_rates, runs[0].unsafe, planned_steps=15
    )


def test_sfdqn_controller_uses_the_network(tmp_path):
    import torch

    from sfdqn.following import ClosedLoopConfig, SFDQNController, run_closed_loop
    from sfdqn.networks import NetworkConfig, build_q_net
    from sfdqn.policy import SFDQNPolicy

    torch.manual_seed(0)
    policy = SFDQNPolicy(build_q_net(NetworkConfig(image_input="raw")))
    run = run_closed_loop(
        SFDQNController(policy), surface="plank", seed=0, cfg=ClosedLoopConfig(steps=5)
    )
    assert run.actions.shape == (5,)
    assert np.all((run.actions >= 0) & (run.actions < 9))
