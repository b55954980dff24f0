"""The deployable policy: raw GelSight frames in, actions out (real taxim frames)."""

import pickle
import warnings

import numpy as np
import pytest
import torch

from sfdqn.networks import NetworkConfig, build_q_net
from sfdqn.policy import SFDQNPolicy
from sfdqn.real_data import real_gelsight


@pytest.fixture(scope="module")
def real():
    return real_gelsight()


@pytest.fixture
def policy():
    torch.manual_seed(0)
    return SFDQNPolicy(build_q_net(NetworkConfig(image_input="raw")))


JOINTS = np.zeros(10, np.float32)


def test_acts_on_real_frames(policy, real):
    policy.capture_background(real.background)
    out = policy.decide(real.frames[0], JOINTS)
    assert 0 <= out.action < 9
    assert out.q_values.shape == (9,)
    assert out.action == int(np.argmax(out.q_values))
    assert out.contact_rate == pytest.approx(
        policy.background.contact_rate_of_frame(real.frames[0])
    )
    assert out.contact_rate > 10


def test_background_from_several_frames(policy, real):
    bg = policy.capture_background(np.stack([real.background] * 3))
    assert bg.contact_rate_of_frame(real.background) == 0.0


def test_no_background_gives_nan_contact_rate(policy, real):
    assert np.isnan(policy.decide(real.frames[0], JOINTS).contact_rate)


def test_bad_inputs(policy, real):
    with pytest.raises(ValueError, match="grayscale"):
        policy.act(real.frames[0][..., 0], JOINTS)
    with pytest.raises(ValueError, match="joints"):
        policy.act(real.frames[0], np.zeros(6))
    with pytest.raises(ValueError, match="joints"):
        policy.act(real.frames[0], np.full(10, np.nan))
    with pytest.raises(TypeError, match="QNetwork"):
        SFDQNPolicy(torch.nn.Linear(2, 2))


def test_save_load_round_trip(policy, real, tmp_path):
    path = tmp_path / "policy.pt"
    policy.save(path)
    again = SFDQNPolicy.load(path)
    np.testing.assert_array_equal(
        policy.decide(real.frames[1], JOINTS).q_values,
        again.decide(real.frames[1], JOINTS).q_values,
    )


class _Evil:
    def __reduce__(self):
        return (print, ("this ran while loading",))


def test_refuses_pickled_code(tmp_path):
    path = tmp_path / "evil.pt"
    torch.save({"format": "sfdqn-policy-1", "payload": _Evil()}, path)
    with pytest.raises(ValueError, match="refused"):
        SFDQNPolicy.load(path)
    path.write_bytes(pickle.dumps({"format": "sfdqn-policy-1", "payload": _Evil()}, protocol=2))
    with pytest.raises(ValueError, match="refused"):
        SFDQNPolicy.load(path)


def test_refuses_truncated_and_foreign_files(policy, tmp_path):
    path = tmp_path / "p.pt"
    policy.save(path)
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ValueError, match="refused"):
        SFDQNPolicy.load(path)
    torch.save({"format": "something-else"}, path)
    with pytest.raises(ValueError, match="not an sfdqn policy"):
        SFDQNPolicy.load(path)
    with pytest.raises(FileNotFoundError):
        SFDQNPolicy.load(tmp_path / "missing.pt")


@pytest.mark.parametrize("model", ["shallow", "deep"])
def test_torchscript_matches_python(model, real, tmp_path):
    torch.manual_seed(1)
    policy = SFDQNPolicy(build_q_net(NetworkConfig(model=model, image_input="raw")))
    path = tmp_path / "policy.ts"
    policy.export_torchscript(path, pipeline=False)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*jit.*deprecated", category=DeprecationWarning)
        scripted = torch.jit.load(str(path))
    from sfdqn.contact import preprocess

    images = preprocess(real.frames[:4])
    joints = np.random.default_rng(0).normal(size=(4, 10)).astype(np.float32)
    with torch.no_grad():
        q_ts = scripted(torch.as_tensor(images), torch.as_tensor(joints)).numpy()
    np.testing.assert_allclose(q_ts, policy.q_values(images, joints), rtol=1e-5, atol=1e-6)


def test_nonfinite_weights_are_refused(policy, tmp_path):
    from sfdqn.fileio import with_digest
    from sfdqn.policy import POLICY_FORMAT

    state = {k: v.clone() for k, v in policy.q_net.state_dict().items()}
    state["head.2.bias"][4] = float("nan")
    with pytest.raises(ValueError, match=r"NaN or infinite values: head\.2\.bias"):
        SFDQNPolicy.from_state_dict(state, policy.q_net.cfg)
    path = tmp_path / "nan.policy.pt"  # a well-formed file with NaN weights
    network = {"model": "shallow", "joint_units": 32, "hidden_units": 64}
    torch.save(
        with_digest(
            {"format": POLICY_FORMAT, "network": network, "contact": {}, "state_dict": state}
        ),
        path,
    )
    with pytest.raises(ValueError, match=rf"{path}: policy file is damaged: weights hold NaN"):
        SFDQNPolicy.load(path)
    with torch.no_grad():
        policy.q_net.head[2].bias[0] = float("inf")
    with pytest.raises(ValueError, match="NaN or infinite"):
        policy.save(tmp_path / "inf.policy.pt")
    assert not (tmp_path / "inf.policy.pt").exists()
    with pytest.raises(RuntimeError, match="NaN or infinite Q values"):
        policy.q_values(np.zeros((1, 48, 64), np.uint8), np.zeros((1, 10)))


@pytest.mark.parametrize(
    ("images", "joints", "match"),
    [
        (np.zeros((2, 48, 64), np.uint8), np.full((2, 10), np.nan), "NaN or infinite"),
        (np.zeros((2, 48, 64), np.uint8), np.full((2, 10), np.inf), "NaN or infinite"),
        (np.zeros((2, 48, 64), np.uint8), np.zeros((2, 9)), r"per row, \(n, 10\)"),
        (np.zeros((2, 48, 64), np.uint8), np.zeros((3, 10)), "2 images but 3 rows"),
        (np.zeros((2, 48, 64), np.uint8), np.zeros((2, 10), bool), "dtype bool"),
        (np.zeros((2, 48, 64), np.uint8), np.full((2, 10), "x"), "dtype <U1"),
        (np.zeros((2, 48, 64)), np.zeros((2, 10)), "uint8 grey levels"),
        (np.zeros((48, 64), np.uint8), np.zeros((1, 10)), r"a batch \(n, 48, 64\)"),
        (np.zeros((0, 48, 64), np.uint8), np.zeros((0, 10)), "n >= 1"),
    ],
)
def test_batch_decisions_validate_their_inputs(policy, images, joints, match):
    with pytest.raises(ValueError, match=match):
        policy.q_values(images, joints)
    with pytest.raises(ValueError, match=match):
        policy.greedy_actions(images, joints)


def test_decide_refuses_nonfinite_and_odd_joints(policy, real):
    for joints in (np.full(10, np.inf), np.zeros(10, bool), np.zeros((1, 10))):
        with pytest.raises(ValueError, match="joints must be 10 finite numbers"):
            policy.decide(real.frames[0], joints)


def test_the_policy_keeps_its_contact_config(real, tmp_path):
    """A mask policy trained at threshold 30 reads frames at 30 after a load, not at 10."""
    from dataclasses import replace

    from sfdqn.config import ContactConfig

    torch.manual_seed(0)
    at30 = replace(ContactConfig(), threshold=30)
    policy = SFDQNPolicy(build_q_net(NetworkConfig(image_input="mask")), contact_cfg=at30)
    path = tmp_path / "mask30.policy.pt"
    policy.save(path)
    back = SFDQNPolicy.load(path)
    assert back.contact_cfg == at30
    from sfdqn.contact import preprocess

    images = np.stack([preprocess(f) for f in real.frames[:6]])
    at10 = SFDQNPolicy(build_q_net(NetworkConfig(image_input="mask")))
    for p in (back, policy, at10):
        p.capture_background(real.background)
    np.testing.assert_array_equal(back.network_images(images), policy.network_images(images))
    assert not np.array_equal(back.network_images(images), at10.network_images(images))
    assert SFDQNPolicy.load(path, contact_cfg=at30).contact_cfg == at30
    with pytest.raises(ValueError, match=r"trained with contact threshold 30 \(given 10\)"):
        SFDQNPolicy.load(path, contact_cfg=ContactConfig())
    with pytest.raises(TypeError, match="contact_cfg must be a ContactConfig"):
        SFDQNPolicy.load(path, contact_cfg={"threshold": 30})


def test_a_policy_of_the_format_before_is_named(tmp_path):
    from sfdqn.fileio import with_digest

    path = tmp_path / "old.policy.pt"
    torch.save(with_digest({"format": "sfdqn-policy-2", "network": {}, "state_dict": {}}), path)
    with pytest.raises(ValueError, match="policy format sfdqn-policy-2, this code reads"):
        SFDQNPolicy.load(path)


def _stamped(name: str, weights: str = "final", seed: int = 0, key: str = "k") -> SFDQNPolicy:
    from sfdqn.policy import PolicyRun

    torch.manual_seed(seed)
    run = PolicyRun(name=name, weights=weights, seed=seed, key=key)
    return SFDQNPolicy(build_q_net(NetworkConfig(image_input="raw")), run=run)


def test_a_policy_states_its_run_and_is_refused_under_another_runs_name(tmp_path):
    """Two seeds swapped, the final weights over the best: each file still says whose it is."""
    import shutil

    from sfdqn.policy import PolicyRun

    s0, s1 = tmp_path / "net-s0.policy.pt", tmp_path / "net-s1.policy.pt"
    _stamped("net-s0").save(s0)
    _stamped("net-s1", seed=1).save(s1)
    assert SFDQNPolicy.load(s0).run == PolicyRun("net-s0", "final", 0, "k")
    shutil.copy(s1, s0)  # s1's weights under s0's name
    with pytest.raises(ValueError, match=r"states run net-s1 \(seed 1, final weights\), whose"):
        SFDQNPolicy.load(s0)
    best = tmp_path / "net-s1.best.policy.pt"
    shutil.copy(s1, best)  # the final weights over the best
    with pytest.raises(ValueError, match=r"final weights.*not the policy its name stands for"):
        SFDQNPolicy.load(best)
    with pytest.raises(ValueError, match=r"named net-s1\.policy\.pt"):  # save refuses it too
        _stamped("net-s1", seed=1).save(best)
    keep = tmp_path / "robot.pt"  # a copy under a name of its own keeps its run
    shutil.copy(s1, keep)
    assert SFDQNPolicy.load(keep).run.describe() == "run net-s1 (seed 1, final weights)"
    expected = PolicyRun("net-s1", "final", 1, "other-key")  # what a store expects
    with pytest.raises(ValueError, match=r"key 'k' \(expected 'other-key'\)"):
        SFDQNPolicy.load(keep, run=expected)
    with pytest.raises(TypeError, match="run must be a PolicyRun"):
        SFDQNPolicy.load(keep, run={"name": "net-s1"})


def test_a_policy_without_a_run_loads_under_any_name(policy, tmp_path):
    """Weights not made by a training run (and format-3 files) state no run: no name to check."""
    from sfdqn.fileio import with_digest

    path = tmp_path / "anything-s9.policy.pt"
    policy.save(path)
    assert SFDQNPolicy.load(path).run is None
    old = tmp_path / "old3.policy.pt"
    state = {k: v.clone() for k, v in policy.q_net.state_dict().items()}
    from dataclasses import asdict

    obj = {"format": "sfdqn-policy-3", "network": asdict(policy.q_net.cfg), "contact": {}}
    torch.save(with_digest({**obj, "state_dict": state}), old)
    back = SFDQNPolicy.load(old)
    assert back.run is None
    for k, v in back.q_net.state_dict().items():
        assert torch.equal(v, state[k])


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("name", "", "PolicyRun.name must be a non-empty file name"),
        ("name", "a/b", "PolicyRun.name must be a non-empty file name"),
        ("weights", "last", "PolicyRun.weights must be 'final' or 'best'"),
        ("seed", -1, "PolicyRun.seed must be an int >= 0"),
        ("seed", True, "PolicyRun.seed must be an int >= 0"),
        ("key", None, "PolicyRun.key must be a non-empty file name"),
    ],
)
def test_a_policy_run_checks_its_fields(field, value, match):
    from sfdqn.policy import PolicyRun

    values = {"name": "net-s0", "weights": "final", "seed": 0, "key": "k"} | {field: value}
    with pytest.raises(ValueError, match=match):
        PolicyRun(**values)


def test_a_policy_file_with_a_damaged_run_is_refused(policy, tmp_path):
    from dataclasses import asdict

    from sfdqn.fileio import with_digest
    from sfdqn.policy import POLICY_FORMAT

    state = policy.q_net.state_dict()
    base = {"format": POLICY_FORMAT, "network": asdict(policy.q_net.cfg), "contact": {}}
    for label, extra in (("oddrun", {"run": [1, 2]}), ("part", {"run": {"seed": 0}})):
        path = tmp_path / f"{label}.pt"
        torch.save(with_digest({**base, **extra, "state_dict": state}), path)
        with pytest.raises(ValueError, match="policy file is damaged"):
            SFDQNPolicy.load(path)
