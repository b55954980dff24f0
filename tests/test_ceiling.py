"""The optimal-Q ceiling (sfdqn.experiments.ceiling) on a chain whose Q* is known by hand."""

import copy
import json
import math
from dataclasses import dataclass, replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from hand_results import ceiling_json, results, typed
from sfdqn.behaviour import collect
from sfdqn.dataset import DatasetConfig
from sfdqn.experiments.ceiling import (
    LOOKAHEAD_FILE,
    CeilingConfig,
    CeilingResult,
    LookaheadConfig,
    ceiling_findings,
    ceiling_study,
    class_summary,
    horizon_for_bound,
    in_band_gaps,
    lookahead_interval,
    lookahead_study,
    more_states_findings,
    open_tie_bracket,
    open_tie_span,
    open_tie_words,
    q_table_for_states,
    recollect_snapshots,
    rollout_q,
    rollout_rng_states,
    select_states,
    share_for_precision,
    stored_lookahead,
    strict_good,
    tie_break_hits,
    truncation_bound,
)
from sfdqn.experiments.stages import get_dataset, get_split
from sfdqn.experiments.store import Store
from sfdqn.presets import ReproduceConfig

DOWN, STAY, UP = 0, 4, 8  # the chain moves by the first joint's step: a // 3 -> -1, 0, +1


@dataclass(frozen=True)
class ChainSnapshot:
    cr: float
    rng_state: dict


class ChainEnv:
    """A 1-D ContactRate chain: each action moves ContactRate by -k, 0 or +k (actions 0-2, 3-5,
    6-8; not below 0), plus +-noise drawn from its own generator; Eq. 2 pays 10 when the new
    ContactRate is in [20, 40]; beyond ``unsafe`` the episode terminates."""

    def __init__(self, k=10.0, unsafe=70.0, noise=0.0, seed=0):
        self.k, self.unsafe, self.noise = k, unsafe, noise
        self.rng = np.random.default_rng(seed)
        self.cr = 0.0
        self.steps = 0

    def get_state(self):
        return ChainSnapshot(self.cr, copy.deepcopy(self.rng.bit_generator.state))

    def set_state(self, snap):
        self.cr = snap.cr
        self.rng.bit_generator.state = copy.deepcopy(snap.rng_state)

    def step(self, action):
        self.steps += 1
        move = (-1, 0, 1)[int(action) // 3] * self.k
        jitter = self.noise * (2 * int(self.rng.integers(2)) - 1) if self.noise else 0.0
        self.cr = max(0.0, self.cr + move + jitter)
        reward = 10.0 if 20.0 <= self.cr <= 40.0 else 0.0
        info = {"contact_rate": self.cr}
        return self.cr, reward, self.cr > self.unsafe, False, info


class TowardsBand:
    """Optimal on the chain when k <= the band's width: up below it, still in it, down above."""

    def __init__(self):
        self.resets = 0

    def reset(self, env):
        self.resets += 1

    def __call__(self, obs, info):
        cr = info["contact_rate"]
        return UP if cr < 20 else DOWN if cr > 40 else STAY


def q_star(x, action, gamma, k=10.0, unsafe=70.0):
    """Closed form: r(x') + gamma V(x'), V(y) = gamma^(j-1) 10 / (1 - gamma) with j the step of
    the first reward, max(1, ceil(distance to the band / k)); 0 after a terminal x'."""
    y = max(0.0, x + (-1, 0, 1)[action // 3] * k)
    r = 10.0 if 20 <= y <= 40 else 0.0
    if y > unsafe:
        return r
    j = max(1, math.ceil(max(20 - y, y - 40, 0) / k))
    return r + gamma * gamma ** (j - 1) * 10 / (1 - gamma)


def snapshot_at(env, cr):
    env.cr = cr
    return env.get_state()


# ------------------------------------------------------------------------- rollouts
def test_truncation_bound_by_hand():
    assert truncation_bound(0.5, 3, 10) == pytest.approx(2.5)  # 0.125 x 10 / 0.5
    assert truncation_bound(0.9, 59, 10) == pytest.approx(0.19967, abs=1e-5)
    assert horizon_for_bound(0.9, 10, 0.2) == 59
    assert truncation_bound(0.9, 58, 10) > 0.2
    assert CeilingConfig().horizon == horizon_for_bound(0.9, 10, 0.2)
    assert CeilingConfig().truncation_bound() <= 0.2


def test_rollout_in_band_by_hand():
    """gamma = 0.5, in the band, staying: 10 + 5 + 2.5 = 17.5 after 3 rewards; Q* = 20 and the
    bound 2.5 is reached exactly."""
    env = ChainEnv()
    snap = snapshot_at(env, 30.0)
    out = rollout_q(env, snap, STAY, TowardsBand(), 0.5, 3, [None])
    assert out.q == 17.5
    assert q_star(30.0, STAY, 0.5) - out.q == pytest.approx(truncation_bound(0.5, 3, 10))
    assert out.steps.tolist() == [3]
    assert math.isnan(out.se)  # one rollout: no standard error
    assert env.cr == 30.0  # left in the snapshot's state


@pytest.mark.parametrize("x", [0.0, 5.0, 15.0, 20.0, 30.0, 40.0, 45.0, 55.0, 62.0])
@pytest.mark.parametrize("action", range(9))
def test_rollout_matches_closed_form_within_the_bound(x, action):
    gamma, horizon = 0.9, 30
    env = ChainEnv()
    out = rollout_q(env, snapshot_at(env, x), action, TowardsBand(), gamma, horizon, [None, None])
    gap = q_star(x, action, gamma) - out.q
    assert -1e-9 <= gap <= truncation_bound(gamma, horizon, 10) + 1e-9
    assert out.se == 0.0  # deterministic chain: both rollouts agree


def test_long_horizon_converges_to_q_star():
    env = ChainEnv()
    out = rollout_q(env, snapshot_at(env, 5.0), UP, TowardsBand(), 0.9, 400, [None])
    assert out.q == pytest.approx(q_star(5.0, UP, 0.9), abs=1e-12)
    assert out.steps.tolist() == [400]
    assert out.q == pytest.approx(90.0)  # 15: one empty step, then 10 forever from step 2


def test_a_terminating_step_ends_the_rollout():
    env = ChainEnv()
    out = rollout_q(env, snapshot_at(env, 65.0), UP, TowardsBand(), 0.9, 50, [None])
    assert out.q == 0.0
    assert out.terminated.tolist() == [True]
    assert out.steps.tolist() == [1]
    # its own reward counts, nothing after it: unsafe from 36 on, 30 -> 40 pays 10 and ends
    env = ChainEnv(unsafe=35.0)
    out = rollout_q(env, snapshot_at(env, 30.0), UP, TowardsBand(), 0.9, 50, [None])
    assert out.q == 10.0
    assert out.steps.tolist() == [1]
    assert env.steps == 1


def test_the_controller_is_reset_per_rollout_and_not_asked_after_the_last_step():
    env, ctrl = ChainEnv(), TowardsBand()
    calls = []

    def spy(obs, info):
        calls.append(obs)
        return ctrl(obs, info)

    spy.reset = ctrl.reset
    rollout_q(env, snapshot_at(env, 30.0), STAY, spy, 0.9, 4, [None, None, None])
    assert ctrl.resets == 3
    assert len(calls) == 3 * 3  # H - 1 decisions per rollout


def test_noise_rollouts_common_random_numbers_and_determinism():
    env = ChainEnv(noise=1.0)
    snap = snapshot_at(env, 19.5)  # the noise decides whether staying pays at once
    gens = rollout_rng_states(7, 3, 6)
    assert gens == rollout_rng_states(7, 3, 6)  # seeded: the same states again
    assert gens != rollout_rng_states(7, 4, 6)  # another state's
    a = q_table_for_states(env, [snap], TowardsBand(), 0.9, 10, [gens], progress=False)
    b = q_table_for_states(env, [snap], TowardsBand(), 0.9, 10, [gens], progress=False)
    assert a.q.tobytes() == b.q.tobytes()
    assert a.returns.tobytes() == b.returns.tobytes()
    assert a.q.shape == (1, 9)
    assert a.returns.shape == (1, 9, 6)
    stay = a.returns[0, STAY]
    assert len(set(stay.tolist())) > 1  # the generators differ between rollouts
    assert a.se[0, STAY] == pytest.approx(stay.std(ddof=1) / math.sqrt(6))
    # the same generator for every action: actions 3, 4 and 5 move alike, so they agree
    assert a.returns[0, 3].tobytes() == a.returns[0, 4].tobytes()
    assert a.returns[0, 4].tobytes() == a.returns[0, 5].tobytes()
    other = rollout_rng_states(8, 3, 6)
    c = q_table_for_states(env, [snap], TowardsBand(), 0.9, 10, [other], progress=False)
    assert c.returns.tobytes() != a.returns.tobytes()


def test_rollout_refuses_bad_input():
    env = ChainEnv()
    snap = snapshot_at(env, 30.0)
    with pytest.raises(ValueError, match="gamma"):
        rollout_q(env, snap, STAY, TowardsBand(), 1.0, 5, [None])
    with pytest.raises(ValueError, match="horizon"):
        rollout_q(env, snap, STAY, TowardsBand(), 0.9, 0, [None])
    with pytest.raises(ValueError, match="at least one rollout"):
        rollout_q(env, snap, STAY, TowardsBand(), 0.9, 5, [])
    with pytest.raises(TypeError, match="get_state"):
        rollout_q(object(), snap, STAY, TowardsBand(), 0.9, 5, [None])
    with pytest.raises(TypeError, match="rng_state field"):
        rollout_q(env, (30.0,), STAY, TowardsBand(), 0.9, 5, [snap.rng_state])
    with pytest.raises(TypeError, match="first_action"):
        rollout_q(env, snap, True, TowardsBand(), 0.9, 5, [None])
    with pytest.raises(ValueError, match="same number of rollouts"):
        q_table_for_states(env, [snap, snap], TowardsBand(), 0.9, 5, [[None], [None, None]])


def test_the_simulator_rollout_is_deterministic_and_restores_the_state():
    from sfdqn.env import EnvConfig, SurfaceFollowEnv

    env = SurfaceFollowEnv(replace(EnvConfig.smoke(), fast_observation=True))
    env.reset(seed=5)
    snap = env.get_state()
    traces = ([], [])

    def recorder(trace):
        def still(obs, info):  # keeps still, noting the ContactRate (its camera noise too)
            trace.append(info["contact_rate"])
            return 4

        return still

    a = rollout_q(env, snap, 4, recorder(traces[0]), 0.9, 6, rollout_rng_states(0, 1, 2))
    b = rollout_q(env, snap, 4, recorder(traces[1]), 0.9, 6, rollout_rng_states(0, 1, 2))
    assert a.returns.tobytes() == b.returns.tobytes()
    assert len(traces[0]) == 10
    assert np.asarray(traces[0]).tobytes() == np.asarray(traces[1]).tobytes()
    assert env.get_state().world is snap.world
    assert env.get_state().rng_state == snap.rng_state


# ------------------------------------------------------------------- greedy sets
def test_strict_good_by_hand():
    q = np.array([[1.0, 2.0, 3.0], [5.0, 5.0, 0.0]])
    assert strict_good(q, 0.0).tolist() == [[False, False, True], [True, True, False]]
    assert strict_good(q, 1.0).tolist() == [[False, True, True], [True, True, False]]
    assert strict_good(q, 5.0).tolist() == [[True, True, True], [True, True, True]]
    with pytest.raises(ValueError, match="eps"):
        strict_good(q, -1.0)
    with pytest.raises(ValueError, match="NaN"):
        strict_good(np.array([[np.nan, 1.0]]), 1.0)


def test_tie_breaking_by_hand():
    chosen = np.array([[1, 1, 0], [1, 0, 0], [1, 1, 1]], dtype=bool)
    good = np.array([[1, 0, 0], [0, 1, 1], [1, 1, 1]], dtype=bool)
    hits = tie_break_hits(chosen, good)
    assert hits.expected.tolist() == [0.5, 0.0, 1.0]
    assert hits.best.tolist() == [1.0, 0.0, 1.0]
    assert hits.worst.tolist() == [0.0, 0.0, 1.0]
    # per class, weighted by the test set's shares: 0.2 x 0 + 0.5 x 0.5 + 0.3 x 1
    out = class_summary(hits.expected, np.array([1, 0, 2]), np.array([0.2, 0.5, 0.3]))
    assert out["class_precision"] == {"below": 0.0, "in": 0.5, "above": 1.0}
    assert out["precision"] == pytest.approx(0.55)
    assert out["subset_mean"] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="at least one chosen"):
        tie_break_hits(np.zeros((1, 3), bool), np.ones((1, 3), bool))


def test_random_is_a_uniform_tie_over_every_action():
    from sfdqn.metrics import random_precision

    good = np.array([[1, 0, 0, 1, 1, 0, 0, 0, 0], [0] * 8 + [1]], dtype=bool)
    hits = tie_break_hits(np.ones_like(good), good)
    assert hits.expected.mean() == pytest.approx(random_precision(good))


def test_in_band_gaps_by_hand():
    q = np.array([[1.0, 5.0, 3.0], [4.0, 2.0, 4.0]])
    assert in_band_gaps(q, np.array([False, False, True])).tolist() == [2.0, 0.0]
    assert in_band_gaps(q, np.array([True, False, True])).tolist() == [2.0, 0.0]
    assert in_band_gaps(q, np.array([False, True, False])).tolist() == [0.0, 2.0]


def test_share_for_precision_by_hand():
    s = share_for_precision(0.5, 0.8)  # w 0.5 + (1 - w) 1 = 0.8 at w = 0.4
    assert s.share == pytest.approx(0.4)
    assert 0.4 * 0.5 + 0.6 * 1.0 == pytest.approx(0.8)
    assert share_for_precision(0.8, 0.8).share == pytest.approx(1.0)
    assert share_for_precision(0.0, 0.8).share == pytest.approx(0.2)
    above = share_for_precision(0.9, 0.8)  # never falls to 0.8
    assert above.share is None
    assert "no share works" in above.note
    assert "above" in above.note
    assert share_for_precision(1.0, 0.8).share is None
    below = share_for_precision(0.5, 0.8, p_out=0.7)
    assert below.share is None
    assert "below" in below.note
    assert share_for_precision(0.8, 0.8, p_out=0.8).share == 1.0
    with pytest.raises(ValueError, match="p_in"):
        share_for_precision(1.5)


q_tables = arrays(
    np.float64,
    st.tuples(st.integers(1, 6), st.integers(1, 9)),
    elements=st.floats(-100, 100, allow_nan=False),
)


@settings(max_examples=200, deadline=None)
@given(q=q_tables, eps=st.floats(0, 50), good_bits=st.integers(0, 2**54 - 1))
def test_strict_good_and_tie_breaking_properties(q, eps, good_bits):
    strict = strict_good(q, eps)
    rows = np.arange(q.shape[0])
    assert strict[rows, q.argmax(axis=1)].all()  # the argmax is always good
    assert (strict_good(q, 0.0) == (q == q.max(axis=1, keepdims=True))).all()
    assert (strict_good(q, 0.0) <= strict).all()  # a larger eps only adds actions
    below = q.max(axis=1, keepdims=True) - q
    assert (below[strict] <= eps).all()
    assert (below[~strict] > eps).all()
    bits = (good_bits >> np.arange(q.size)) & 1
    good = bits.reshape(q.shape).astype(bool)
    hits = tie_break_hits(strict, good)
    for values in (hits.expected, hits.best, hits.worst):
        assert ((values >= 0) & (values <= 1)).all()
    assert (hits.worst <= hits.expected + 1e-12).all()
    assert (hits.expected <= hits.best + 1e-12).all()


def test_select_states_is_stratified_and_seeded():
    classes = np.array([0, 0, 1, 1, 1, 2, 1, 0])
    a = select_states(classes, (1, 2, 5), np.random.default_rng(3))
    b = select_states(classes, (1, 2, 5), np.random.default_rng(3))
    assert a.tolist() == b.tolist()
    assert a.tolist() == sorted(a.tolist())
    assert np.bincount(classes[a], minlength=3).tolist() == [1, 2, 1]  # all of a small class
    with pytest.raises(TypeError, match="Generator"):
        select_states(classes, (1, 1, 1), 3)
    with pytest.raises(ValueError, match="3 counts"):
        select_states(classes, (1, 1), np.random.default_rng(0))


def test_config_validation():
    with pytest.raises(ValueError, match="gamma"):
        CeilingConfig(gamma=1.0)
    with pytest.raises(ValueError, match="rollouts"):
        CeilingConfig(rollouts=1)
    with pytest.raises(ValueError, match="at least one state"):
        CeilingConfig(states_per_class=(0, 0, 0))
    with pytest.raises(ValueError, match="increase strictly"):
        CeilingConfig(gap_edges=(0.0, 1.0, 1.0))


# ------------------------------------------------------------- the dataset's states
SMOKE = replace(ReproduceConfig.smoke(), dataset=replace(DatasetConfig.smoke(), num_units=120))


@pytest.fixture(scope="module")
def smoke_store(tmp_path_factory):
    store = Store(tmp_path_factory.mktemp("ceiling"))
    ds = get_dataset(SMOKE, store, progress=False, workers=1)
    return store, ds


def test_the_hook_off_and_on_gives_the_same_dataset():
    seen = []
    plain = collect(60, seed=2, env_cfg=SMOKE.env, progress=False, workers=1)
    hooked = collect(
        60, seed=2, env_cfg=SMOKE.env, progress=False, on_frame=lambda f, env: seen.append(f)
    )
    assert hooked.checksum() == plain.checksum()
    assert seen == list(range(plain.num_frames))  # every frame once, in the merged order
    with pytest.raises(ValueError, match="workers must be 1"):
        collect(10, seed=2, env_cfg=SMOKE.env, progress=False, workers=2, on_frame=print)
    with pytest.raises(TypeError, match="callable"):
        collect(10, seed=2, env_cfg=SMOKE.env, progress=False, on_frame=3)


def test_recollected_snapshots_show_the_dataset(smoke_store):
    from sfdqn.env import SurfaceFollowEnv

    _, ds = smoke_store
    units = [0, 37, ds.num_units - 1]
    frames = ds.obs_index[units]
    snaps, seconds = recollect_snapshots(SMOKE, ds, frames)
    assert seconds > 0
    assert set(snaps) == set(frames.tolist())
    env = SurfaceFollowEnv(replace(SMOKE.env, fast_observation=True))
    for u, f in zip(units, frames, strict=True):
        assert np.array_equal(snaps[f].obs["tactile"], ds.images[f])
        env.set_state(snaps[f])
        obs, reward, *_ = env.step(int(ds.action[u]))
        assert np.array_equal(obs["tactile"], ds.images[ds.next_obs_index[u]])
        assert reward == ds.reward[u]


def test_ceiling_study_on_the_smoke_preset(smoke_store):
    store, ds = smoke_store
    train_ds, test_ds = get_split(SMOKE, ds)
    cc = CeilingConfig.smoke()
    typed = ceiling_study(SMOKE, store, test_ds, cc, ds=ds, progress=False)
    assert isinstance(typed, CeilingResult)
    out = typed.to_json()
    json.dumps(out)
    assert store.path("ceiling.json").is_file()
    assert store.read_json("ceiling.json")["result"] == out  # the typed result is what is stored
    n = out["num_states"]
    assert 1 <= n <= 3
    assert len(out["states"]) == n
    # the interval's estimate, from the stored states, is the study's own expected precision
    look = lookahead_interval(typed)
    expected = typed.paper.expected.precision
    assert look.estimate == pytest.approx(expected)
    for name in ("expected", "best", "worst"):
        value = out["eq2_greedy"]["paper"][name]["precision"]
        assert 0.0 <= value <= 1.0
    greedy = out["eq2_greedy"]["paper"]
    assert greedy["worst"]["subset_mean"] <= greedy["expected"]["subset_mean"]
    assert greedy["expected"]["subset_mean"] <= greedy["best"]["subset_mean"]
    expected = []
    for state in out["states"]:
        q = np.array(state["q"])
        assert int(np.argmax(q)) in state["strict"]
        near = set(np.flatnonzero(q >= q.max() - cc.eps - 1e-3).tolist())
        sure = set(np.flatnonzero(q >= q.max() - cc.eps + 1e-3).tolist())
        assert sure <= set(state["strict"]) <= near
        both = set(state["strict"]) & set(state["paper"])
        expected.append(len(both) / len(state["strict"]))
        assert (q >= -1e-12).all()
        assert (q <= 10 / (1 - cc.gamma) + 1e-9).all()
    assert greedy["expected"]["subset_mean"] == pytest.approx(np.mean(expected))
    assert set(out["references"]) >= {"random", "constant 4", "one-step oracle"}
    assert out["cost"]["rollouts"] == n * 9 * cc.rollouts
    again = ceiling_study(SMOKE, store, test_ds, cc, ds=ds, progress=False).to_json()
    assert again == json.loads(json.dumps(out))  # read back from ceiling.json
    with pytest.raises(ValueError, match="not the D_test"):
        ceiling_study(SMOKE, store, train_ds, replace(cc, subset_seed=1), ds=ds, progress=False)
    with pytest.raises(TypeError, match="CeilingConfig"):
        ceiling_study(SMOKE, store, test_ds, {"horizon": 3}, ds=ds, progress=False)


def test_the_q_table_is_the_same_in_one_process_or_two(smoke_store, tmp_path):
    """The rollouts of each state go to a worker process; the table does not depend on them."""
    _, ds = smoke_store
    _, test_ds = get_split(SMOKE, ds)
    cc = CeilingConfig.smoke()
    tables = []
    for workers in (1, 2):
        store = Store(tmp_path / f"w{workers}")
        out = ceiling_study(
            replace(SMOKE, workers=workers), store, test_ds, cc, ds=ds, progress=False
        )
        tables.append(np.array([s["q"] for s in out.to_json()["states"]]))
    assert tables[0].tobytes() == tables[1].tobytes()


def test_ceiling_reading_by_hand():
    text = ceiling_findings(CeilingResult.from_json(ceiling_json()), typed(results()))
    assert "16 exact D_test states (3 below, 10 in, 3 above the band" in text
    iv = lookahead_interval(CeilingResult.from_json(ceiling_json()))
    assert iv.estimate == pytest.approx(0.75)  # 0.2 * 1 + 0.5 * 0.5 + 0.3 * 1, by hand
    # only the 10 in-band states vary (5 hits): their resampled mean's 2.5 % and 97.5 %
    # quantiles are those of Binomial(10, 0.5) / 10, 0.2 and 0.8; weighted: 0.5 + 0.5 * them
    assert iv.low == pytest.approx(0.6)
    assert iv.high == pytest.approx(0.9)
    assert (
        f"scores 75 % [{100 * iv.low:.0f} %, {100 * iv.high:.0f} %] on the paper's metric (a "
        "stratified bootstrap over the 16 states; best tie-breaking 100 %, worst 55 %)" in text
    )
    assert "100 % below the band, 100 % above it, 50 % in it" in text
    assert "(6.0 actions tie on average)" in text
    assert "reaches 80 % only if at most 43 % of the test states are in the band" in text
    assert "D_test has 51 %" in text
    assert "this estimate." in text
    assert "coarse estimate" in text
    many = ceiling_findings(
        CeilingResult.from_json(ceiling_json(in_states=40, share=None)), typed(results())
    )
    assert "coarse estimate" not in many
    assert "only if at most" not in many
    assert ceiling_findings(None) == ""
    from sfdqn.experiments.why_reading import why_findings

    line = why_findings(typed({"ceiling": ceiling_json()}))
    assert "scores 75 % [60 %, 90 %] on the paper's metric with ties broken at random, 50 %" in line


def test_ceiling_result_reads_and_writes_its_json():
    d = ceiling_json()
    r = CeilingResult.from_json(d)
    assert r.to_json() == d
    assert r.paper.expected.precision == 0.75
    assert r.config.states_per_class == (3, 10, 3)
    assert r.states[0].band_class == "below"
    assert r.states[3].band_class == "in"
    bad = ceiling_json()
    bad["share_for_target"]["solves"]["expected"]["share"] = "most"
    with pytest.raises(ValueError, match=r"ceiling.share_for_target.solves.expected.share"):
        CeilingResult.from_json(bad)
    del bad["in_band_gaps"]
    with pytest.raises(ValueError, match=r"ceiling.in_band_gaps is missing"):
        CeilingResult.from_json(bad)
    with pytest.raises(TypeError, match="CeilingResult"):
        ceiling_findings(d)


def test_ceiling_tables_by_hand():
    from sfdqn.experiments.ceiling import ceiling_cost, ceiling_tables

    ceiling = CeilingResult.from_json(ceiling_json())
    greedy, references = ceiling_tables(ceiling)
    assert len(greedy) == 6
    assert greedy[1] == {
        "judged by": "paper",
        "ties broken": "best",
        "precision": 1.0,
        "below": 1.0,
        "in": 0.5,
        "above": 1.0,
    }
    assert references == [{"policy": "random", "paper precision": 1 / 3}]
    assert ceiling_cost(ceiling).startswith("16 states, 54 rollouts: ")


# ------------------------------------------------------ the lookahead on more states (ch. 9)
def test_lookahead_config_validation():
    base = CeilingConfig()
    wide = LookaheadConfig().ceiling(base)
    assert wide.states_per_class == (100, 300, 100)
    assert wide == replace(base, states_per_class=(100, 300, 100))  # the sample only
    assert LookaheadConfig(rollouts=4).ceiling(base).rollouts == 4
    with pytest.raises(ValueError, match="at least one state"):
        LookaheadConfig(states_per_class=(0, 0, 0))
    with pytest.raises(ValueError, match="states_per_class"):
        LookaheadConfig(states_per_class=(1, 2))
    with pytest.raises(ValueError, match="states_per_class"):
        LookaheadConfig(states_per_class=(1, -2, 1))
    with pytest.raises(ValueError, match="rollouts"):
        LookaheadConfig(rollouts=1)
    with pytest.raises(ValueError, match="tie_rollouts must be 0 or more than rollouts"):
        LookaheadConfig(tie_rollouts=2)
    with pytest.raises(ValueError, match="tie_rollouts"):
        LookaheadConfig(tie_rollouts=-1)
    assert LookaheadConfig(tie_rollouts=0).tie_rollouts == 0


def _estimate(returns):
    from sfdqn.experiments.ceiling.rollouts import QEstimate

    r = np.asarray(returns, dtype=np.float64)
    shape = r.shape
    se = r.std(axis=2, ddof=1) / math.sqrt(shape[2])
    zeros = np.zeros(shape, dtype=np.int64)
    return QEstimate(r.mean(axis=2), se, r, zeros + 5, zeros.astype(bool), 1.0, 2.0)


def test_near_ties_and_their_further_rollouts_by_hand():
    from sfdqn.experiments.ceiling.study import near_ties, refine_near_ties, rollout_counts

    # state 0: action 0 best by far (Q 10 against 0 and 1); state 1: action 1 (Q 9.75) lies
    # 0.25 below the best (Q 10), eps = 0.2 puts the line at 9.8, 0.05 away; the pair's
    # returns differ by 0 and 0.5: standard error 0.25, so 0.05 < 2 x 0.25 is a near-tie
    est = _estimate(
        [
            [[10.0, 10.0], [0.0, 0.0], [1.0, 1.0]],
            [[10.0, 10.0], [10.0, 9.5], [0.0, 0.0]],
        ]
    )
    assert near_ties(est.returns, 0.2).tolist() == [[False, False, False], [False, True, False]]
    asked = []

    def more(states, first):
        asked.append((states.tolist(), first))
        return _estimate([[[10.0, 10.0], [9.0, 9.0], [0.0, 0.0]]])

    out, tied = refine_near_ties(est, more, 0.2, 4)
    assert tied.tolist() == [1]
    assert asked == [([1], 2)]
    assert rollout_counts(out.returns).tolist() == [2, 4]
    assert np.isnan(out.returns[0, :, 2:]).all()  # state 0 kept its two rollouts
    assert out.q[0].tolist() == est.q[0].tolist()
    assert out.q[1].tolist() == [10.0, pytest.approx(9.375), 0.0]  # (10 + 9.5 + 9 + 9) / 4
    assert out.se[1, 1] == pytest.approx(np.std([10.0, 9.5, 9.0, 9.0], ddof=1) / 2)
    assert (out.seconds, out.cpu_seconds) == (2.0, 4.0)
    assert out.steps.sum() == est.steps.sum() + 5 * 3 * 2
    # now 9.375 against the line 9.8: 0.425 away, two errors of the pair 2 x 0.24 = 0.48
    assert near_ties(out.returns, 0.2)[1, 1]
    with pytest.raises(ValueError, match="total must exceed the 2 rollouts"):
        refine_near_ties(est, more, 0.2, 2)
    with pytest.raises(ValueError, match="more rollouts of shape"):
        refine_near_ties(est, lambda states, first: est, 0.2, 4)
    calm = _estimate([[[10.0, 10.0], [0.0, 0.0], [1.0, 1.0]]])
    same, none = refine_near_ties(calm, more, 0.2, 4)  # nothing close: no further rollout
    assert none.size == 0
    assert len(asked) == 1
    assert same.q.tolist() == calm.q.tolist()


def test_the_book_reads_the_presets_own_sample():
    assert LookaheadConfig.for_preset("smoke") == LookaheadConfig.smoke()
    assert LookaheadConfig.for_preset("companion") == LookaheadConfig()
    assert LookaheadConfig.for_preset("paper") == LookaheadConfig()


def test_the_lookahead_on_more_states_is_stored_apart(smoke_store):
    store, ds = smoke_store
    _, test_ds = get_split(SMOKE, ds)
    book = ceiling_study(SMOKE, store, test_ds, SMOKE.ceiling, ds=ds, progress=False)
    book_bytes = store.path("ceiling.json").read_bytes()
    study = LookaheadConfig(states_per_class=(2, 3, 2))
    store.path(LOOKAHEAD_FILE).unlink(missing_ok=True)
    assert stored_lookahead(SMOKE, store, study) is None  # not run
    wide = lookahead_study(SMOKE, store, study, progress=False)
    assert wide.config == study.ceiling(SMOKE.ceiling)
    # the states that held a near-tie got six rollouts, the others kept two and their Q
    assert wide.ties is not None
    assert wide.ties.rollouts == study.tie_rollouts == 6
    assert [s.rollouts for s in wide.states].count(6) == wide.ties.states
    assert {s.rollouts for s in wide.states} <= {2, 6}
    assert wide.cost.rollouts == 9 * sum(s.rollouts for s in wide.states)
    # the decisions left open, state by state: the monte-carlo count, never the best action
    open_ties = [s.open_ties for s in wide.states]
    assert sum(len(o) for o in open_ties) == wide.monte_carlo.decisions_within_2se_of_eps
    assert all(int(np.argmax(s.q)) not in s.open_ties for s in wide.states)
    plain = ceiling_study(
        SMOKE, store, test_ds, study.ceiling(SMOKE.ceiling), ds=ds, progress=False,
        file="plain.json",
    )  # fmt: skip
    assert plain.ties is None
    assert all(s.rollouts is None and s.open_ties is None for s in plain.states)
    assert plain.monte_carlo.decisions_within_2se_of_eps == wide.ties.decisions_before
    for a, b in zip(plain.states, wide.states, strict=True):
        assert a.frame == b.frame
        if b.rollouts == 2:
            assert a.q == b.q
    assert wide.num_states == sum(wide.subset_class_counts.values()) > book.num_states
    assert store.path("ceiling.json").read_bytes() == book_bytes  # the book's own stays
    found = stored_lookahead(SMOKE, store, study)
    assert json.dumps(found.to_json(), sort_keys=True) == json.dumps(wide.to_json(), sort_keys=True)
    assert stored_lookahead(SMOKE, store, LookaheadConfig(states_per_class=(1, 1, 1))) is None
    # read back, not recomputed, whatever the number of processes
    again = lookahead_study(SMOKE, store, study, workers=1, progress=False)
    assert again.cost.total_seconds == wide.cost.total_seconds
    with pytest.raises(ValueError, match="workers must be a positive integer"):
        lookahead_study(SMOKE, store, study, workers=0, progress=False)
    with pytest.raises(TypeError, match="LookaheadConfig"):
        lookahead_study(SMOKE, store, SMOKE.ceiling, progress=False)


def test_more_states_read_against_the_book_by_hand():
    book = CeilingResult.from_json(ceiling_json())  # 16 states: 75 % [60 %, 90 %]
    # 46 states, none of the 40 in-band ones hit: 0.2 + 0.5 * 0 + 0.3 = 0.5, every resample too
    wide = CeilingResult.from_json(ceiling_json(p_in_expected=0.0, in_states=40))
    text = more_states_findings(wide, book)
    assert text.startswith(
        "On 46 of D_test's 80 distinct states (3 below, 40 in and 3 above the band, weighted "
        "back by D_test's class shares), the lookahead estimate of Eq. 2's greedy policy "
        "scores 50.0 % [50.0 %, 50.0 %] on the paper's metric"
    )
    assert "against 75.0 % [60.0 %, 90.0 %] on the book's 16 states" in text
    assert "the interval is 0 points wide instead of 30" in text
    assert "the two do not agree (their intervals are apart)" in text  # [50, 50] vs [60, 90]
    assert "Its interval lies below the paper's 80 %" in text
    assert "would it score 100 %" in text  # every tie to 'unchanged': ceiling_json's best
    assert "near-tie" not in text  # ceiling_json: no decision within 2 SE of eps
    every = CeilingResult.from_json(ceiling_json(p_in_expected=1.0, in_states=40))
    assert "Its interval lies above the paper's 80 %." in more_states_findings(every, book)
    same = more_states_findings(book, book)
    assert "the two agree (their intervals overlap)" in same
    assert "Its interval reaches the paper's 80 %: the states cannot settle it." in same
    more = ceiling_json(p_in_expected=0.0, in_states=40)
    more["config"]["rollouts"] = 4
    assert (
        "the book's 16 states are not a fair sample of D_test, or their 2 rollouts against 4"
        in (more_states_findings(CeilingResult.from_json(more), book))
    )
    lone = ceiling_json(in_states=1)
    lone["states"] = lone["states"][3:4]  # one in-band state and nothing else: no interval
    lone["num_states"], lone["subset_class_counts"] = 1, {"below": 0, "in": 1, "above": 0}
    lone["test_class_shares"] = {"below": 0.0, "in": 1.0, "above": 0.0}
    text = more_states_findings(CeilingResult.from_json(lone), book)
    assert "It has no interval (too few states), so it cannot be read against" in text
    assert "reaches the paper's" not in text
    close = ceiling_json()
    close["monte_carlo"]["decisions_within_2se_of_eps"] = 3
    assert (
        "3 decisions (a state and an action) on the 16 states lie within two standard errors "
        "of eps (2 rollouts each): more rollouts would settle them, which this study did not run."
    ) in more_states_findings(CeilingResult.from_json(close), book)
    refined = copy.deepcopy(close)
    refined["tie_refinement"] = {
        "rollouts": 6,
        "first_rollouts": 2,
        "states": 5,
        "decisions_before": 9,
        "states_changed": 2,
        "paper_expected_before": 0.7,
        "seconds": 10.0,
        "cpu_seconds": 19.0,
    }
    assert CeilingResult.from_json(refined).to_json() == refined  # read and written back
    text = more_states_findings(CeilingResult.from_json(refined), book)
    assert (
        "After 2 rollouts, 5 of the 16 states held a near-tie within two standard errors of eps "
        "(9 decisions); they got 6 rollouts each, which settled 6 of those decisions and changed "
        "the Eq. 2-greedy set of 2 states; the estimate was 70.0 % before them and is 75.0 % "
        "after. 3 decisions (a state and an action) remain within two standard errors of eps "
        "after them: still more rollouts could move those."
    ) in text
    assert "did not run" not in text
    refined["monte_carlo"]["decisions_within_2se_of_eps"] = 0
    refined["tie_refinement"]["paper_expected_before"] = None
    text = more_states_findings(CeilingResult.from_json(refined), book)
    assert "settled 9 of those decisions and changed the Eq. 2-greedy set of 2 states. No" in text
    refined["tie_refinement"]["states"] = 0  # no near-tie to refine: nothing said
    assert "near-tie" not in more_states_findings(CeilingResult.from_json(refined), book)
    with pytest.raises(TypeError, match="wide must be a CeilingResult"):
        more_states_findings(ceiling_json(), book)


def test_the_answers_read_the_longer_lookahead_where_it_ran():
    from hand_results import typed
    from sfdqn.experiments.summary import bottom_line
    from sfdqn.experiments.why_reading import gap_answer, why_findings

    r = typed(results())
    wide = CeilingResult.from_json(ceiling_json(p_in_expected=0.1, in_states=40))
    for read in (
        lambda la: gap_answer(r, lookahead=la),
        lambda la: why_findings(r, lookahead=la),
        lambda la: bottom_line(r, [], lookahead=la),
    ):
        assert "16 exact D_test states" in read(None)
        assert "46 exact D_test states" in read(wide)
        assert "16 exact D_test states" not in read(wide)


def test_open_near_ties_decided_either_way_bound_the_estimate_by_hand():
    """Each open near-tie against the paper's rule, then for it (Eq. 2-greedy set |G|)."""
    book = CeilingResult.from_json(ceiling_json())
    refined = ceiling_json()
    refined["monte_carlo"]["decisions_within_2se_of_eps"] = 10
    refined["tie_refinement"] = {
        "rollouts": 6,
        "first_rollouts": 2,
        "states": 10,
        "decisions_before": 12,
        "states_changed": 0,
        "paper_expected_before": 0.75,
        "seconds": 10.0,
        "cpu_seconds": 19.0,
    }
    for state in refined["states"]:
        state["rollouts"] = 6
        # in the band: a hit {3} may also hold the wrong 0, a miss {0} may also hold the right 4
        state["open"] = {(3,): [0], (0,): [4]}.get(tuple(state["strict"]), [])
        if state["class"] != "in":
            state["open"] = []
    wide = CeilingResult.from_json(refined)
    assert wide.to_json() == refined  # "open" read and written back
    against, for_ = open_tie_bracket(wide)
    # against: hits {3, 0} score 1/2, misses {0} 0 -> in 0.25; 0.2 + 0.5 * 0.25 + 0.3 = 0.625
    # for: hits {3} score 1, misses {0, 4} 1/2 -> in 0.75; 0.2 + 0.5 * 0.75 + 0.3 = 0.875
    assert against.estimate == pytest.approx(0.625)
    assert for_.estimate == pytest.approx(0.875)
    assert lookahead_interval(wide).estimate == pytest.approx(0.75)  # as the means put them
    assert against.low < against.estimate < against.high
    text = more_states_findings(wide, book)
    assert (
        "Were every one of them decided against the paper's rule, the estimate would be "
        f"62.5 % [{100 * against.low:.1f} %, {100 * against.high:.1f} %]; were every one decided "
        f"for it, 87.5 % [{100 * for_.low:.1f} %, {100 * for_.high:.1f} %]. Over the states and "
        f"these open decisions together, it lies in [{100 * against.low:.1f} %, "
        f"{100 * for_.high:.1f} %], which reaches the paper's 80 %."
    ) in text
    low = copy.deepcopy(refined)
    for state in low["states"]:
        if state["class"] == "in":
            state["strict"], state["open"] = [0], []
    low["states"][3] = low["states"][3] | {"open": [4]}  # one open decision, far below 80 %
    text = more_states_findings(CeilingResult.from_json(low), book)
    assert "together, it lies in [" in text
    assert text.endswith(", below the paper's 80 %.")
    for state in refined["states"]:
        state["open"] = []  # nothing open: no bracket
    assert open_tie_bracket(CeilingResult.from_json(refined)) is None
    assert open_tie_bracket(book) is None  # the book's 16 states store no open near-ties
    with pytest.raises(ValueError, match="needs each state's open near-ties"):
        lookahead_interval(book, open_ties="against")
    with pytest.raises(ValueError, match="open_ties must be one of"):
        lookahead_interval(wide, open_ties="worst")
    with pytest.raises(TypeError, match="CeilingResult"):
        open_tie_bracket(refined)


def test_the_answers_carry_the_open_near_ties():
    from hand_results import typed
    from sfdqn.experiments.summary import bottom_line
    from sfdqn.experiments.why_reading import gap_answer, why_findings

    r = typed(results())
    # 40 in-band states, 12 hits {3}; every miss {0} may also hold the right 4: as the means
    # put them 0.2 + 0.5 * 0.3 + 0.3 = 0.65, every open one for the rule 0.2 + 0.5 * 0.65 + 0.3
    d = ceiling_json(p_in_expected=0.3, in_states=40)
    d["tie_refinement"] = {
        "rollouts": 6,
        "first_rollouts": 2,
        "states": 28,
        "decisions_before": 30,
        "states_changed": 0,
        "paper_expected_before": 0.65,
        "seconds": 10.0,
        "cpu_seconds": 19.0,
    }
    d["states"] = [
        s | {"rollouts": 6, "open": [4] if s["class"] == "in" and s["strict"] == [0] else []}
        for s in d["states"]
    ]
    wide = CeilingResult.from_json(d)
    look, (low, high) = lookahead_interval(wide), open_tie_span(wide)
    assert look.high < 0.8 <= high
    words = (
        f" (with its 28 open near-tie decisions all against or all for the paper's rule, "
        f"{100 * low:.1f} % to {100 * high:.1f} % over the states)"
    )
    assert open_tie_words(wide) == words
    for read in (gap_answer(r, lookahead=wide), why_findings(r, lookahead=wide)):
        assert words in read
    assert words in bottom_line(r, [], lookahead=wide)
    assert (
        "its interval over the 46 states and its open near-ties reaches the paper's ~80 %"
        in gap_answer(r, lookahead=wide)
    )
    assert open_tie_words(CeilingResult.from_json(ceiling_json())) == ""
