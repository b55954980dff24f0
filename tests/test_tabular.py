"""The tabular learner (sfdqn.experiments.tabular) on a chain whose Q* is known by hand."""

import numpy as np
import pytest

from sfdqn.dataset import synthetic_dataset
from sfdqn.experiments.tabular import (
    FITTED,
    PROBES,
    QTable,
    TabularConfig,
    TabularResult,
    fitted_q_iteration,
    probe_q_iteration,
    q_iteration,
    score_table,
)
from sfdqn.experiments.tabular_reading import tabular_lines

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
        for edge in (score["lower_switch"], score["upper_switch"]):
            assert edge is None or 0.0 <= edge <= 1001.0
    probe = probe_q_iteration(ds)
    assert not np.isnan(probe.q[probe.bins(ds.contact_rates[ds.obs_index])]).any()


# ----------------------------------------------------------- the study typed, and its reading
def _tabular(fitted: float) -> dict:
    row = {
        "bin_width": 2.0,
        "sweeps": 12,
        "true_precision": 0.98,
        "class_precision": [1.0, 0.67, 0.96],
        "action_counts": [1, 0, 0, 0, 3, 0, 0, 0, 1],
        "lower_switch": 23.5,
        "upper_switch": 38.0,
    }
    return {
        "gamma": 0.9,
        "rows": [
            {**row, "learner": FITTED, "precision": fitted},
            {**row, "learner": PROBES, "precision": 0.83},
            {**row, "learner": FITTED, "bin_width": 4.0, "precision": 0.1},
        ],
    }


NETWORK = [[x] * 10 for x in (0.48, 0.50, 0.52, 0.49, 0.51)]  # final 50 % [49 %, 51 %]


def test_the_tabular_study_writes_the_layout_it_reads():
    stored = _tabular(0.82)
    typed = TabularResult.from_json(stored)
    assert typed.to_json() == stored
    assert typed.row(FITTED).precision == 0.82
    assert typed.row(FITTED, 4.0).precision == 0.1
    assert typed.row(PROBES, 1.0) is None
    bad = _tabular(0.82)
    bad["rows"][1]["sweeps"] = "twelve"
    with pytest.raises(ValueError, match="tabular row 1: 'sweeps' must be a whole number"):
        TabularResult.from_json(bad)
    with pytest.raises(ValueError, match="tabular: 'rows' must be a list"):
        TabularResult.from_json({"gamma": 0.9, "rows": None})


def test_tabular_reading_follows_the_numbers():
    text = " ".join(tabular_lines(TabularResult.from_json(_tabular(0.82)), NETWORK))
    assert "bins of 2 (fitted Q iteration on the networks' D_train units, gamma = 0.9)" in text
    assert "ends at 82 % paper precision (true 98 %)" in text
    assert "from the probes (every action of every state) 83 %" in text
    assert "the 2-conv network's final precision is 50 % [49 %, 51 %]" in text
    assert "the gap lies with the network" in text
    assert "for 67 % of the states" in text
    assert (
        "Its learned band edges: it increases the contact below ContactRate 23.5 (above the "
        'band\'s 20, so it calls light in-band presses "increase") and decreases it above 38.0 '
        '(below the band\'s 40, so it calls firm in-band presses "decrease").' in text
    )
    edges = _tabular(0.82)
    edges["rows"][0] |= {"lower_switch": 19.0, "upper_switch": None}
    text = " ".join(tabular_lines(TabularResult.from_json(edges), NETWORK))
    assert "below ContactRate 19.0 (at or below the band's 20)." in text
    edges["rows"][0] |= {"lower_switch": None}
    text = " ".join(tabular_lines(TabularResult.from_json(edges), NETWORK))
    assert "The table never increases nor decreases the contact on D_test." in text
    text = " ".join(tabular_lines(TabularResult.from_json(_tabular(0.50)), NETWORK))
    assert "the table and the network do not clearly differ" in text
    # 0.45 is 4 points below the interval's low end of 49 %: within CLEAR_GAP
    text = " ".join(tabular_lines(TabularResult.from_json(_tabular(0.45)), NETWORK))
    assert "do not clearly differ" in text
    text = " ".join(tabular_lines(TabularResult.from_json(_tabular(0.30)), NETWORK))
    assert "the network does better than a table" in text
    no_probes = _tabular(0.82)
    no_probes["rows"] = no_probes["rows"][::2]
    assert tabular_lines(TabularResult.from_json(no_probes), NETWORK) == []


def test_the_chapter_table_sets_the_network_beside_the_tables():
    from types import SimpleNamespace

    from sfdqn.experiments.tabular_reading import tabular_table

    def run(final: float) -> SimpleNamespace:  # 12 evaluations, the last 10 at ``final``
        curve = np.array([0.0, 0.0] + [final] * 10)
        per_class = np.tile([[0.9, final, 0.1]], (12, 1))
        return SimpleNamespace(precision=curve, true_precision=curve + 0.1,
                               class_precision=per_class)  # fmt: skip

    rows = tabular_table(TabularResult.from_json(_tabular(0.82)), [run(0.4), run(0.6)], "shallow")
    assert [r["learner"] for r in rows] == [FITTED, PROBES, FITTED, "SFDQN, the paper's DQN "
                                            "(shallow, 2 seeds)"]  # fmt: skip
    assert rows[0]["paper precision"] == 0.82
    assert rows[0]["learned band edges"] == (23.5, 38.0)
    assert rows[0]["in band"] == 0.67
    network = rows[-1]
    assert network["paper precision"] == pytest.approx(0.5)  # the mean of the two finals
    assert network["true precision"] == pytest.approx(0.6)
    assert (network["below"], network["in band"], network["above"]) == pytest.approx(
        (0.9, 0.5, 0.1)
    )
    with pytest.raises(ValueError, match="dqn must hold at least one training run"):
        tabular_table(TabularResult.from_json(_tabular(0.82)), [], "shallow")
