"""The deployable policy: raw GelSight frames in, actions out (real taxim frames)."""

import pickle
import warnings

import numpy as np
import pytest
import torch

from sfdqn.data import real_gelsight
from sfdqn.networks import NetworkConfig, build_q_net
from sfdqn.policy import SFDQNPolicy


@pytest.fixture(scope="module")
def real():
    return real_gelsight()


@pytest.fixture
def policy():
    torch.manual_seed(0)
    return SFDQNPolicy(build_q_net("shallow"))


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
    policy = SFDQNPolicy(build_q_net(NetworkConfig(model=model)))
    path = tmp_path / "policy.ts"
    policy.export_torchscript(path)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*jit.*deprecated", category=DeprecationWarning)
        scripted = torch.jit.load(str(path))
    from sfdqn.contact import preprocess

    images = preprocess(real.frames[:4])
    joints = np.random.default_rng(0).normal(size=(4, 10)).astype(np.float32)
    with torch.no_grad():
        q_ts = scripted(torch.as_tensor(images), torch.as_tensor(joints)).numpy()
    np.testing.assert_allclose(q_ts, policy.q_values(images, joints), rtol=1e-5, atol=1e-6)
