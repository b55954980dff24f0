"""The real-frame benchmark (sfdqn.experiments.real_frames): scores, semi-real frames, matching.

Hand-computed scores on tiny hand-built states, the semi-real construction on hand-built and on
the real taxim frames, a property test, bad inputs, and one end-to-end run on a synthetic
dataset with an untrained policy (no data/companion needed).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from hand_results import real_json
from sfdqn.actions import ActionSubsets
from sfdqn.config import ContactConfig, RewardConfig
from sfdqn.contact import Background, preprocess
from sfdqn.dataset import synthetic_dataset
from sfdqn.experiments import real_frames as rf
from sfdqn.experiments.real_frames import (
    SETS,
    RealBenchmarkConfig,
    RealFrameResult,
    constant_scores,
    matched_set,
    mean_joints,
    nearest_rate_indices,
    random_scores,
    real_frame_answer,
    real_frame_benchmark,
    real_frame_findings,
    real_frame_table,
    real_reference_table,
    real_set,
    reference_scores,
    scale_toward_background,
    score_actions,
    semi_real_set,
)
from sfdqn.networks import NetworkConfig, build_q_net
from sfdqn.policy import SFDQNPolicy
from sfdqn.real_data import RealGelSight, real_gelsight

# the companion's subsets: A_dc = {0, 1, 2}, A_uc = {3, 4, 5}, A_ic = {6, 7, 8}
PAPER = ActionSubsets(
    increase=frozenset({6, 7, 8}), decrease=frozenset({0, 1, 2}), unchanged=frozenset({3, 4, 5})
)
# unequal subsets, so that the random reference differs between classes
SKEWED = ActionSubsets(
    increase=frozenset({8}), decrease=frozenset({0, 1}), unchanged=frozenset(range(2, 8))
)


@pytest.fixture(scope="module")
def real() -> RealGelSight:
    return real_gelsight()


@pytest.fixture(scope="module")
def few_real(real: RealGelSight) -> RealGelSight:
    """Four real presses: enough for the semi-real checks at a twelfth of the cost."""
    return RealGelSight(
        background=real.background,
        frames=real.frames[:4],
        touch_center=real.touch_center[:4],
        touch_radius=real.touch_radius[:4],
        mm_per_pixel=real.mm_per_pixel,
    )


# ----------------------------------------------------------------------------- scoring
def test_score_actions_by_hand() -> None:
    # below (10, 10): 7 good (A_ic), 4 bad; in (30 x 3): 4 good, 4 good, 0 bad; above (50): 0 good
    rates = np.array([10.0, 10.0, 30.0, 30.0, 30.0, 50.0])
    actions = np.array([7, 4, 4, 4, 0, 0])
    s = score_actions(actions, rates, PAPER)
    assert s.n == 6
    assert s.precision == pytest.approx(4 / 6)
    np.testing.assert_allclose(s.class_precision, [1 / 2, 2 / 3, 1.0])
    assert s.balanced_precision == pytest.approx((1 / 2 + 2 / 3 + 1) / 3)  # 13/18
    np.testing.assert_array_equal(s.class_counts, [2, 3, 1])
    np.testing.assert_array_equal(s.action_counts, [2, 0, 0, 0, 3, 0, 0, 1, 0])
    row = s.row()
    assert row["precision_below"] == pytest.approx(0.5)
    assert row["n_in"] == 3
    assert row["a4"] == 3


def test_balanced_precision_skips_empty_classes_and_band_ends_are_inside() -> None:
    # 20 and 40 are inside the band (Eq. 2, ends included): A_uc is good there
    s = score_actions(np.array([4, 4, 0, 8]), np.array([20.0, 40.0, 30.0, 30.0]), PAPER)
    assert np.isnan(s.class_precision[0])
    assert np.isnan(s.class_precision[2])
    assert s.class_precision[1] == pytest.approx(0.5)
    assert s.balanced_precision == pytest.approx(0.5)
    np.testing.assert_array_equal(s.class_counts, [0, 4, 0])


def test_balanced_differs_from_precision_when_classes_are_unbalanced() -> None:
    # 9 in-band states all right, 1 below-band state wrong: precision 0.9, balanced 0.5
    rates = np.array([5.0] + [30.0] * 9)
    actions = np.array([0] + [4] * 9)
    s = score_actions(actions, rates, PAPER)
    assert s.precision == pytest.approx(0.9)
    assert s.balanced_precision == pytest.approx(0.5)


def test_reward_band_is_respected() -> None:
    band = RewardConfig(cr_min=50.0, cr_max=60.0)
    s = score_actions(np.array([7, 4, 1]), np.array([30.0, 55.0, 70.0]), PAPER, band)
    assert s.precision == 1.0
    np.testing.assert_array_equal(s.class_counts, [1, 1, 1])
    assert score_actions(np.array([7]), np.array([30.0]), PAPER).precision == 0.0  # in [20, 40]


def test_random_reference_by_hand() -> None:
    # |A_ic| = 1, |A_uc| = 6, |A_dc| = 2: below 1/9, in 6/9, above 2/9
    rates = np.array([0.0, 30.0, 30.0, 100.0])
    s = random_scores(rates, SKEWED)
    assert s.precision == pytest.approx((1 + 6 + 6 + 2) / 36)
    np.testing.assert_allclose(s.class_precision, [1 / 9, 6 / 9, 2 / 9])
    assert s.balanced_precision == pytest.approx(9 / 27)
    np.testing.assert_allclose(s.action_counts, np.full(9, 4 / 9))


def test_contact_rate_rule_by_hand() -> None:
    # A_ic = {6, 7, 8}, A_uc = {3, 4, 5}, A_dc = {0, 1, 2}: the lowest of each; band ends inside
    rates = np.array([10.0, 19.99, 20.0, 30.0, 40.0, 40.01, 50.0])
    np.testing.assert_array_equal(rf.contact_rate_rule(rates, PAPER), [6, 6, 3, 3, 3, 0, 0])
    rule = reference_scores(rates, PAPER)[rf.CONTACT_RATE_RULE]
    assert rule.precision == 1.0  # by construction
    assert rule.balanced_precision == 1.0
    with pytest.raises(TypeError, match="ActionSubsets"):
        rf.contact_rate_rule(rates, "A_ic")
    with pytest.raises(ValueError, match="1-D"):
        rf.contact_rate_rule(rates[None], PAPER)


def test_presses_near_edges_by_hand() -> None:
    from sfdqn.experiments.real_frames.study import presses_near_edges
    from sfdqn.presets import ReproduceConfig

    cfg = ReproduceConfig.smoke()  # band [20, 40], 1000 x pixels / 3072: one pixel = 0.3255
    px = 1000 / 3072
    rates = np.array([20 - px, 20 - 1.01 * px, 30.0, 40 + 0.5 * px, 40 + 2 * px, 20.0])
    assert presses_near_edges(rates, 3072, cfg) == 3  # 20 - 1 px, 40 + 0.5 px, 20
    assert presses_near_edges(rates, 3072, cfg, within=0) == 1
    assert presses_near_edges(rates, 3072, cfg, within=3) == 5
    with pytest.raises(ValueError, match="within"):
        presses_near_edges(rates, 3072, cfg, within=-1)


def test_constant_and_best_constant_by_hand() -> None:
    rates = np.array([10.0, 10.0, 30.0, 30.0, 30.0, 50.0])  # 2 below, 3 in, 1 above
    const = constant_scores(rates, PAPER)
    assert [c.precision for c in const] == pytest.approx([1 / 6] * 3 + [3 / 6] * 3 + [2 / 6] * 3)
    assert all(c.balanced_precision == pytest.approx(1 / 3) for c in const)
    refs = reference_scores(rates, PAPER)
    assert set(refs) == {
        "random",
        "best-constant",
        "best-constant-balanced",
        rf.CONTACT_RATE_RULE,
    } | {f"constant-{a}" for a in range(9)}
    assert refs["best-constant"] is refs["constant-3"]  # 0.5, the lowest action on ties
    assert refs["best-constant-balanced"] is refs["constant-0"]  # all tie at 1/3
    np.testing.assert_array_equal(refs["constant-5"].action_counts, [0, 0, 0, 0, 0, 6, 0, 0, 0])


subsets_strategy = st.lists(st.integers(0, 2), min_size=9, max_size=9).map(
    lambda labels: ActionSubsets(
        increase=frozenset(a for a, k in enumerate(labels) if k == 0),
        decrease=frozenset(a for a, k in enumerate(labels) if k == 1),
        unchanged=frozenset(a for a, k in enumerate(labels) if k == 2),
    )
)


@settings(max_examples=60, deadline=None)
@given(
    rates=st.lists(st.floats(0.0, 1000.0, allow_nan=False), min_size=1, max_size=30),
    subsets=subsets_strategy,
    data=st.data(),
)
def test_scores_properties(rates: list[float], subsets: ActionSubsets, data) -> None:
    r = np.array(rates)
    actions = np.array(data.draw(st.lists(st.integers(0, 8), min_size=len(r), max_size=len(r))))
    s = score_actions(actions, r, subsets)
    assert 0.0 <= s.precision <= 1.0
    assert 0.0 <= s.balanced_precision <= 1.0
    assert s.class_counts.sum() == len(r)
    assert s.action_counts.sum() == len(r)
    shares = s.class_counts / len(r)
    assert s.precision == pytest.approx(np.nansum(shares * s.class_precision))
    # the uniform random policy is the mean of the 9 constant policies, in every score
    rnd = random_scores(r, subsets)
    const = constant_scores(r, subsets)
    assert rnd.precision == pytest.approx(np.mean([c.precision for c in const]))
    assert rnd.balanced_precision == pytest.approx(np.mean([c.balanced_precision for c in const]))
    np.testing.assert_allclose(
        rnd.class_precision, np.mean([c.class_precision for c in const], axis=0)
    )
    refs = reference_scores(r, subsets)
    best = refs["best-constant"]
    assert best.precision == max(c.precision for c in const) >= rnd.precision - 1e-12
    # the ContactRate rule is right on every state whose class has a good action at all
    rule = refs[rf.CONTACT_RATE_RULE]
    assert rule.precision >= best.precision - 1e-12
    if all((subsets.increase, subsets.unchanged, subsets.decrease)):
        assert rule.precision == 1.0


@pytest.mark.parametrize(
    ("actions", "rates", "error"),
    [
        (np.array([0.0, 1.0]), np.array([1.0, 2.0]), TypeError),  # float actions
        (np.array([True, False]), np.array([1.0, 2.0]), TypeError),  # bool actions
        (np.array([0, 1, 2]), np.array([1.0, 2.0]), ValueError),  # length mismatch
        (np.array([0, 9]), np.array([1.0, 2.0]), ValueError),  # action out of range
        (np.array([0, -1]), np.array([1.0, 2.0]), ValueError),
        (np.array([0, 1]), np.array([1.0, np.nan]), ValueError),  # NaN rate
        (np.array([0, 1]), np.array([1.0, -2.0]), ValueError),  # negative rate
        (np.array([0, 1]), np.array([1.0, 1001.0]), ValueError),  # above Eq. 1's 1000
        (np.array([0, 1]), np.array(["a", "b"]), TypeError),  # not numbers
        (np.array([], dtype=np.int64), np.array([]), ValueError),  # empty
        (np.array([[0, 1]]), np.array([[1.0, 2.0]]), ValueError),  # 2-D
    ],
)
def test_score_actions_bad_input(actions, rates, error) -> None:
    with pytest.raises(error):
        score_actions(actions, rates, PAPER)


def test_bad_subsets_and_reward_cfg() -> None:
    with pytest.raises(TypeError, match="ActionSubsets"):
        score_actions(np.array([0]), np.array([1.0]), {"increase": [6, 7, 8]})
    with pytest.raises(TypeError, match="RewardConfig"):
        score_actions(np.array([0]), np.array([1.0]), PAPER, (20, 40))
    with pytest.raises(TypeError, match="ActionSubsets"):
        random_scores(np.array([1.0]), None)


# ------------------------------------------------------------------------ semi-real
def test_scale_toward_background_by_hand() -> None:
    bg = np.array([[100, 200], [100, 0]], dtype=np.uint8)
    frame = np.array([[104, 100], [250, 7]], dtype=np.uint8)
    np.testing.assert_array_equal(scale_toward_background(frame, bg, 1.0), frame)
    np.testing.assert_array_equal(scale_toward_background(frame, bg, 0.0), bg)
    # 100 + 0.5 * 4 = 102; 200 - 50 = 150; 100 + 75 = 175; 3.5 rounds half to even: 4
    np.testing.assert_array_equal(
        scale_toward_background(frame, bg, 0.5), np.array([[102, 150], [175, 4]], np.uint8)
    )
    # alpha 3: 112; 200 - 300 -> clipped to 0; 100 + 450 -> clipped to 255; 21
    out = scale_toward_background(frame, bg, 3)
    np.testing.assert_array_equal(out, np.array([[112, 0], [255, 21]], np.uint8))
    assert out.dtype == np.uint8


def test_scale_toward_background_broadcasts_over_a_stack() -> None:
    bg = np.full((2, 3), 50, dtype=np.uint8)
    frames = np.stack([np.full((2, 3), v, dtype=np.uint8) for v in (40, 60, 90)])
    out = scale_toward_background(frames, bg, 2.0)
    np.testing.assert_array_equal(out[:, 0, 0], [30, 70, 130])


@pytest.mark.parametrize(
    ("frames", "bg", "alpha", "error"),
    [
        (np.zeros((2, 2)), np.zeros((2, 2), np.uint8), 1.0, TypeError),  # float frames
        (np.zeros((2, 2), np.uint8), [[0, 0], [0, 0]], 1.0, TypeError),  # a list
        (np.zeros((2, 2), np.uint8), np.zeros((3, 2), np.uint8), 1.0, ValueError),  # shapes
        (np.zeros((2, 2), np.uint8), np.zeros((2, 2), np.uint8), -0.5, ValueError),
        (np.zeros((2, 2), np.uint8), np.zeros((2, 2), np.uint8), math.nan, ValueError),
        (np.zeros((2, 2), np.uint8), np.zeros((2, 2), np.uint8), math.inf, ValueError),
        (np.zeros((2, 2), np.uint8), np.zeros((2, 2), np.uint8), True, TypeError),
        (np.zeros((2, 2), np.uint8), np.zeros((2, 2), np.uint8), "1", TypeError),
    ],
)
def test_scale_toward_background_bad_input(frames, bg, alpha, error) -> None:
    with pytest.raises(error):
        scale_toward_background(frames, bg, alpha)


def test_real_frame_byte_for_byte(real: RealGelSight) -> None:
    frames = real.frames[:3]
    np.testing.assert_array_equal(scale_toward_background(frames, real.background, 1.0), frames)
    back = scale_toward_background(frames, real.background, 0.0)
    np.testing.assert_array_equal(back, np.broadcast_to(real.background, frames.shape))


def test_semi_real_set_on_real_frames(few_real: RealGelSight) -> None:
    joints = np.arange(10, dtype=np.float32)
    alphas = (0.0, 0.5, 1.0, 3.0)
    fs = semi_real_set(few_real, joints, alphas)
    n = len(few_real.frames)
    assert fs.images.shape == (len(alphas) * n, 48, 64)
    np.testing.assert_array_equal(fs.alpha, np.repeat(alphas, n))
    np.testing.assert_array_equal(fs.source, np.tile(np.arange(n), len(alphas)))
    bg = Background.from_frame(few_real.background)
    # alpha 0: the background itself; alpha 1: the real presses, as the real set has them
    np.testing.assert_array_equal(fs.images[:n], np.broadcast_to(bg.image, (n, 48, 64)))
    np.testing.assert_array_equal(fs.contact_rates[:n], 0.0)
    real_fs = real_set(few_real, joints)
    np.testing.assert_array_equal(fs.images[2 * n : 3 * n], real_fs.images)
    np.testing.assert_array_equal(fs.images[2 * n : 3 * n], preprocess(few_real.frames))
    np.testing.assert_allclose(fs.contact_rates[2 * n : 3 * n], real_fs.contact_rates)
    # more contrast, more changed pixels: ContactRate never falls as alpha grows
    by_alpha = fs.contact_rates.reshape(len(alphas), n)
    assert np.all(np.diff(by_alpha, axis=0) >= 0)
    assert by_alpha[-1].min() > 40  # alpha 3 is above the band for every press
    tripled = scale_toward_background(few_real.frames, few_real.background, 3.0)
    np.testing.assert_array_equal(fs.images[3 * n :], preprocess(tripled))
    np.testing.assert_array_equal(fs.joints, np.broadcast_to(joints, (len(fs.images), 10)))
    assert fs.joints_from == "D_train mean"


def test_real_set_rates_match_chapter_one(real: RealGelSight) -> None:
    fs = real_set(real, np.zeros(10), ContactConfig())
    assert fs.images.shape == (48, 48, 64)
    # chapter 1: at threshold 10 the real presses read ContactRate 16-42
    assert 15 <= fs.contact_rates.min()
    assert fs.contact_rates.max() <= 42


def test_semi_real_bad_alphas(few_real: RealGelSight) -> None:
    with pytest.raises(ValueError, match="empty"):
        semi_real_set(few_real, np.zeros(10), ())
    with pytest.raises(ValueError, match="alpha"):
        semi_real_set(few_real, np.zeros(10), (1.0, -1.0))
    with pytest.raises(ValueError, match="joints"):
        semi_real_set(few_real, np.zeros(9), (1.0,))


# ------------------------------------------------------------------------ matching
def test_nearest_rate_indices_by_hand() -> None:
    pool = np.array([0.0, 10.0, 20.0, 30.0])
    # 15 is as near 10 as 20: the lower index wins; 100 goes to the largest
    got = nearest_rate_indices(np.array([12.0, 15.0, 29.0, 100.0, 0.0]), pool)
    np.testing.assert_array_equal(got, [1, 1, 3, 3, 0])
    assert nearest_rate_indices(np.array([4.0, 5.0]), np.array([7.0, 3.0])).tolist() == [1, 0]
    with pytest.raises(ValueError, match="empty"):
        nearest_rate_indices(np.array([1.0]), np.array([]))


def test_matched_set_uses_distinct_test_states_and_own_joints() -> None:
    ds = synthetic_dataset(120, np.random.default_rng(3))
    frames = np.unique(ds.obs_index)
    targets = ds.contact_rates[frames[[5, 0, 9]]].astype(np.float64)
    fs = matched_set(ds, targets, "simulated")
    np.testing.assert_allclose(fs.contact_rates, targets)
    assert fs.rate_gap == 0.0
    assert fs.mean_rate_gap == 0.0
    assert set(fs.source.tolist()) <= set(frames.tolist())
    np.testing.assert_array_equal(fs.images, ds.images[fs.source])
    np.testing.assert_array_equal(fs.joints, ds.joints[fs.source])
    assert fs.joints_from == "own (D_test)"
    top = float(ds.contact_rates[frames].max())
    far = matched_set(ds, np.array([1000.0, top]), joints=np.ones(10))
    assert far.rate_gap == pytest.approx(1000.0 - top)
    assert far.mean_rate_gap == pytest.approx((1000.0 - top) / 2)
    np.testing.assert_array_equal(far.joints, np.ones((2, 10), np.float32))
    assert far.joints_from == "D_train mean"


# ------------------------------------------------------------------------ the study
def test_config_validation() -> None:
    with pytest.raises(ValueError, match=r"RealBenchmarkConfig\.alphas must hold at least 1"):
        RealBenchmarkConfig(alphas=())
    with pytest.raises(ValueError, match=r"RealBenchmarkConfig.alphas\[1\] must be >= 0"):
        RealBenchmarkConfig(alphas=(1.0, -0.1))
    assert RealBenchmarkConfig(alphas=[1.0]).alphas == (1.0,)  # a list is kept as a tuple
    with pytest.raises(TypeError):
        RealBenchmarkConfig(contact="threshold 10")
    with pytest.raises(ValueError, match="joint_samples"):
        RealBenchmarkConfig(joint_samples=-1)
    with pytest.raises(TypeError):
        RealBenchmarkConfig(joint_samples=2.0)


def test_real_frame_benchmark_end_to_end(few_real: RealGelSight) -> None:
    rng = np.random.default_rng(0)
    ds = synthetic_dataset(200, rng)
    train, test = ds.split(0.3, np.random.default_rng(1), block_units=20)
    torch.manual_seed(0)  # the same network whatever ran before in this worker
    policy = SFDQNPolicy(build_q_net(NetworkConfig(image_input="raw")))
    cfg = RealBenchmarkConfig(alphas=(0.0, 1.0, 2.0), joint_samples=3)
    out = real_frame_benchmark(
        {"net": policy}, train, test, real=few_real, cfg=cfg, rng=np.random.default_rng(5)
    )
    table = out.table
    assert list(dict.fromkeys(table["set"])) == list(SETS)
    assert len(table) == len(SETS) * (13 + 1)  # 13 references and the policy per set
    assert table.loc[table.policy == "net", "role"].eq("policy").all()
    # the real rows are the policy's greedy actions scored by score_actions
    joints = mean_joints(train)
    np.testing.assert_allclose(out.joints, train.joints.mean(axis=0), rtol=1e-6)
    fs = out.sets["real"]
    acts = policy.greedy_actions(fs.images, fs.joints)
    np.testing.assert_array_equal(out.actions[("net", "real")], acts)
    want = score_actions(acts, fs.contact_rates, _subsets(test))
    row = table[(table.policy == "net") & (table.set == "real")].iloc[0]
    assert row["precision"] == pytest.approx(want.precision)
    assert row["joints"] == "D_train mean"
    assert row["n"] == len(few_real.frames)
    # the policy's own entry point on a raw frame agrees with the benchmark's pipeline
    policy.capture_background(few_real.background)
    decision = policy.decide(few_real.frames[1], joints)
    assert decision.action == acts[1]
    assert decision.contact_rate == pytest.approx(fs.contact_rates[1])
    # float32: a batch and a single frame may round differently (3e-8 seen on a Q near 0)
    np.testing.assert_allclose(out.q_values["net"][1], decision.q_values, rtol=1e-5, atol=1e-6)
    assert out.q_values["net"].shape == (len(few_real.frames), 9)
    # the simulated set mirrors the semi-real set's ContactRates, state by state
    assert len(out.sets["simulated"].images) == len(out.sets["semi-real"].images)
    np.testing.assert_array_equal(
        out.sets["simulated-mean-joints"].images, out.sets["simulated"].images
    )
    assert out.joint_table is not None
    assert 0.0 <= out.joint_table["mean_agreement"].iloc[0] <= 1


def _subsets(ds) -> ActionSubsets:
    return ActionSubsets(**ds.meta["action_subsets"])


def test_real_frame_benchmark_bad_input(few_real: RealGelSight) -> None:
    ds = synthetic_dataset(60, np.random.default_rng(0))
    policy = SFDQNPolicy(build_q_net(NetworkConfig(image_input="raw")))
    with pytest.raises(ValueError, match="non-empty"):
        real_frame_benchmark({}, ds, ds, real=few_real)
    with pytest.raises(TypeError, match="SFDQNPolicy"):
        real_frame_benchmark({"x": object()}, ds, ds, real=few_real)
    with pytest.raises(TypeError, match="Generator"):
        real_frame_benchmark(
            {"p": policy}, ds, ds, real=few_real, cfg=RealBenchmarkConfig(joint_samples=2)
        )
    with pytest.raises(TypeError, match="RealBenchmarkConfig"):
        real_frame_benchmark({"p": policy}, ds, ds, real=few_real, cfg={"alphas": (1.0,)})


def test_real_frame_study_summarises_the_seeds_and_caches(tmp_path, monkeypatch) -> None:
    import json
    from types import SimpleNamespace

    import torch

    from sfdqn.experiments import real_frames as rf
    from sfdqn.experiments.store import Store
    from sfdqn.presets import ReproduceConfig

    ds = synthetic_dataset(200, np.random.default_rng(0))
    train, test = ds.split(0.3, np.random.default_rng(1), block_units=20)
    recs = []
    for seed in (0, 1, 2):
        torch.manual_seed(seed)
        paths = []
        for kind in ("final", "best"):
            path = tmp_path / f"s{seed}-{kind}.policy.pt"
            SFDQNPolicy(build_q_net(NetworkConfig(image_input="raw"))).save(path)
            paths.append(path)
        recs.append(
            SimpleNamespace(policy_path=paths[0], best_policy_path=paths[1], meta={"seed": seed})
        )
    store = Store(tmp_path / "store")
    cfg = ReproduceConfig.smoke()
    typed = rf.real_frame_study(cfg, store, {"shallow": recs}, train, test, key="k")
    assert isinstance(typed, rf.RealFrameResult)
    out = typed.to_json()
    json.dumps(out)
    assert store.read_json("real_frames.json")["result"] == out  # the typed result is stored
    assert len(out["summary"]) == 2 * len(rf.STUDY_SETS)
    row = next(r for r in out["summary"] if r["weights"] == "final" and r["set"] == "real")
    assert row["seeds"] == 3
    est = row["precision"]
    assert est["low"] <= est["estimate"] <= est["high"]
    # the estimate is the mean over the seeds of each policy's own score on the real set
    bench = rf.real_frame_benchmark(
        {f"s{s}": SFDQNPolicy.load(recs[s].policy_path) for s in range(3)},
        train,
        test,
        cfg=rf.RealBenchmarkConfig(contact=cfg.env.contact),
    )
    mine = bench.table[(bench.table.set == "real") & (bench.table.role == "policy")]
    assert est["estimate"] == pytest.approx(mine["precision"].mean())
    assert sum(out["real_actions"]["shallow/final"]) == 3 * 48
    assert set(out["joint_offsets"]["shallow/best"]) == {f"{o:g}" for o in rf.JOINT_OFFSETS}
    assert out["references"]["real"]["random"]["precision"] == pytest.approx(1 / 3)
    # reused while the key holds; recomputed when it changes
    from sfdqn.experiments.real_frames import study as rf_study

    monkeypatch.setattr(rf_study, "real_frame_benchmark", lambda *a, **k: 1 / 0)
    again = rf.real_frame_study(cfg, store, {"shallow": recs}, train, test, key="k")
    assert again.to_json() == out
    assert again.to_json() == json.loads(json.dumps(out))
    with pytest.raises(ZeroDivisionError):
        rf.real_frame_study(cfg, store, {"shallow": recs}, train, test, key="other")


class _JointPolicy:
    """Proper actions (by ContactRate) while joint 3 reads below 0.03; action 0 above it."""

    def __init__(self, rates: np.ndarray) -> None:
        self.rates = rates

    def greedy_actions(self, images, joints, backgrounds=None):
        proper = np.where(self.rates < 20, 7, np.where(self.rates > 40, 1, 4))
        return np.where(np.asarray(joints)[:, 2] < 0.03, proper, 0)


def test_joint_sensitivity_by_hand() -> None:
    from sfdqn.experiments.real_frames import joint_sensitivity

    rates = np.array([10.0, 30.0, 30.0, 50.0])
    images = np.zeros((4, 48, 64), np.uint8)
    policy = _JointPolicy(rates)
    out = joint_sensitivity(policy, images, rates, np.zeros(10), PAPER, offsets=(0.01, 0.05))  # type: ignore[arg-type]
    assert [r["offset"] for r in out] == [0.0, 0.01, 0.05]
    # at the reference and 0.01 away every action is the proper one
    assert out[0] == {"offset": 0.0, "agreement": 1.0, "balanced_precision": 1.0}
    assert out[1]["agreement"] == 1.0
    # 0.05 away: joint 3 up changes every action (to 0, proper only above the band), the other
    # three readings none: agreement 3/4; the class-balanced precision (1 + 1 + 1 + 1/3) / 4
    assert out[2]["agreement"] == pytest.approx(0.75)
    assert out[2]["balanced_precision"] == pytest.approx((3 + 1 / 3) / 4)


def test_real_frame_reading_by_hand():
    text = real_frame_findings(RealFrameResult.from_json(real_json()))
    assert "48 presses, 3 below, 40 in and 5 above the band (ContactRate 16-42)" in text
    assert "a random policy scores 33 %" in text
    assert "the best constant action (action 4) 83 %" in text
    assert "2-conv, final weights (3 seeds): on the real presses precision 7 % [6 %, 8 %]" in text
    assert "on simulated states of the same ContactRate 23 % [22 %, 24 %]" in text
    assert (
        "Above the band, semi-real 16 % (3 seeds, no interval) against simulated 95 % "
        "(3 seeds, no interval)" in text
    )
    assert "none reaches the 0.8 class-balanced precision" in text
    # simulated in-band 0.1 (below half), semi-real above the band 0.16 against simulated 0.95
    assert (
        "in the band 2-conv fails in simulation too, so the failure is the learner's; above the "
        "band 2-conv fails only on real-textured frames, so the gap is the simulated sensor's."
    ) in text
    assert "below the band 2-conv" not in text  # 0.99 simulated, 1.0 semi-real: served
    assert "- 3 of the 48 presses lie within one changed pixel of a band edge" in text
    assert "The rule that picks the action from each press's own ContactRate scores 100 %" in text
    assert "changes the action on 10 % at 0.01 rad, 75 % at 0.2 rad of the real presses" in text
    assert "(the training spread of those joints is 0.011 and 0.009 rad)" in text
    high = RealFrameResult.from_json(real_json(balanced=0.85))
    assert "at least one reaches" in real_frame_findings(high)
    assert real_frame_findings(None) == ""


def test_real_frame_answer_by_hand():
    text = real_frame_answer(RealFrameResult.from_json(real_json()))
    assert text == (
        "- **The paper's networks** (the raw frame, final weights) on the 48 real presses: "
        "2-conv 40 % (3 seeds, no interval) class-balanced (7 % [6 %, 8 %] plain, 3 seeds). On "
        "the same presses the ContactRate rule scores 100 % class-balanced, a constant action "
        "33 % (the best one 83 % plain) and random 33 %."
    )
    assert real_frame_answer(None) == ""
    with pytest.raises(TypeError, match="RealFrameResult"):
        real_frame_answer({"summary": []})


def test_real_frame_result_reads_and_writes_its_json():
    d = real_json()
    r = RealFrameResult.from_json(d)
    assert r.to_json() == d
    assert r.row("shallow", "final", "real").scores["precision"].estimate == 0.07
    assert r.row("deep", "final", "real") is None
    assert r.real_balanced() == [0.4]
    table = real_frame_table(r)
    assert table[0]["precision"] == "0.07 [0.06, 0.08]"
    assert table[0]["class-balanced"] == "0.40 (3 seeds, no interval)"
    assert real_reference_table(r)[2] == {
        "set": "real",
        "reference": "ContactRate rule",
        "precision": 1.0,
        "class-balanced": 1.0,
    }
    assert real_reference_table(r)[1] == {
        "set": "real",
        "reference": "best constant action",
        "precision": 0.833,
        "class-balanced": 0.333,
    }
    bad = real_json()
    bad["summary"][2]["precision_in"]["low"] = "low"
    with pytest.raises(ValueError, match=r"real_frames.summary\[2\].precision_in.low"):
        RealFrameResult.from_json(bad)
    with pytest.raises(TypeError, match="RealFrameResult"):
        real_frame_findings(d)
