"""The tabular learner (sfdqn.experiments.tabular) on a chain whose Q* is known by hand."""

import numpy as np
import pytest

from sfdqn.dataset import synthetic_dataset
from sfdqn.experiments.tabular import (
    QTable,
    TabularConfig,
    fitted_q_iteration,
    probe_q_iteration,
    q_iteration,
    score_table,
)

UP, STAY, DOWN = 0, 1, 2


def chain(gamma):
    """ContactRates 5, 15, ..., 45 in bins of 10 (band [20, 40]: bins 2 and 3); each action
    moves one bin up, stays, or one bin down (not past the ends); Eq. 2 pays 10 in the band."""
    b, a, r, nb = [], [], [], []
    for state in range(5):
        for action, step in ((UP, 1), (STAY, 0), (DOWN, -1)):
            nxt = min(4, max(0, state + step))
            b.append(state)
            a.append(action)
            nb.append(nxt)
            r.append(10.0 if nxt in (2, 3) else 0.0)
    cfg = TabularConfig(bin_width=10.0, gamma=gamma)
    return q_iteration(b, a, r, nb, np.zeros(len(b), bool), 5, 3, cfg)


def test_chain_q_star_by_hand():
    q, sweeps, converged = chain(0.5)
    assert converged
    assert sweeps < 100
    # in the band, staying pays 10 forever: V = 10 / (1 - 0.5) = 20
    assert q[2, STAY] == pytest.approx(20.0)
    assert q[2, UP] == pytest.approx(20.0)  # 10 + 0.5 * V(bin 3) = 20: Eq. 2 is indifferent
    assert q[2, DOWN] == pytest.approx(10.0)  # 0 + 0.5 * V(bin 1), V(bin 1) = 10 + 0.5 * 20
    assert q[1, UP] == pytest.approx(20.0)
    assert q[0, UP] == pytest.approx(10.0)  # 0 + 0.5 * V(bin 1)
    assert q[0, DOWN] == pytest.approx(5.0)  # stays at the bottom: 0 + 0.5 * V(bin 0)
    assert q[4, DOWN] == pytest.approx(20.0)


def test_gamma_zero_is_the_one_step_reward():
    q, _, _ = chain(0.0)
    assert q[1, UP] == 10.0
    assert q[2, DOWN] == 0.0
    assert q[0, UP] == 0.0


def test_unseen_pairs_are_nan_and_never_chosen():
    q, _, _ = q_iteration([0, 0, 1], [0, 1, 2], [1.0, 0.0, 5.0], [1, 0, 1], [0, 0, 1], 3, 3)
    assert np.isnan(q[0, 2])
    assert np.isnan(q[2]).all()
    assert q[1, 2] == 5.0  # terminal: no future
    table = QTable(q, 10.0, 1, True)
    assert table.greedy([1.0, 12.0, 29.0]).tolist() == [0, 2, 2]  # bin 2 is empty: bin 1's
    assert table.bins([-3.0, 0.0, 9.99, 10.0, 500.0]).tolist() == [0, 0, 0, 1, 2]


def test_ties_take_the_lowest_action():
    table = QTable(np.array([[1.0, 1.0, 0.0]]), 1.0, 1, True)
    assert table.greedy([0.5]).tolist() == [0]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"bin_width": 0.0}, "bin_width"),
        ({"gamma": 1.0}, "gamma"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"tolerance": -1.0}, "tolerance"),
    ],
)
def test_config_refuses_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TabularConfig(**kwargs)


def test_bad_transitions_are_refused():
    with pytest.raises(ValueError, match="bins must lie"):
        q_iteration([0, 5], [0, 0], [0, 0], [0, 0], [0, 0], 3, 3)
    with pytest.raises(ValueError, match="actions must lie"):
        q_iteration([0], [3], [0], [0], [0], 3, 3)
    with pytest.raises(ValueError, match="same, non-zero number"):
        q_iteration([], [], [], [], [], 3, 3)


def test_both_tables_on_a_synthetic_dataset():
    ds = synthetic_dataset(400, np.random.default_rng(0))
    for table in (fitted_q_iteration(ds), probe_q_iteration(ds)):
        assert table.converged
        score = score_table(table, ds)
        assert 0.0 <= score["precision"] <= 1.0
        assert 0.0 <= score["true_precision"] <= 1.0
        assert sum(score["action_counts"]) == np.unique(ds.obs_index).size
    probe = probe_q_iteration(ds)
    assert not np.isnan(probe.q[probe.bins(ds.contact_rates[ds.obs_index])]).any()
