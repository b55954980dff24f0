"""Checksums of every stored tensor file: policies, checkpoints, training records."""

import json
import zipfile

import numpy as np
import pytest
import torch

from sfdqn.checkpoint import CHECKPOINT_FORMAT, CheckpointError, load_checkpoint, save_checkpoint
from sfdqn.dataset import synthetic_dataset
from sfdqn.dqn import DQNConfig, train
from sfdqn.experiments.store import (
    RECORD_FORMAT_VERSION,
    Store,
    load_record,
    read_record,
    save_record,
)
from sfdqn.fileio import content_digest, nonfinite_entries, with_digest
from sfdqn.networks import NetworkConfig, build_q_net
from sfdqn.policy import POLICY_FORMAT, SFDQNPolicy


@pytest.fixture(scope="module")
def data():
    ds = synthetic_dataset(300, np.random.default_rng(0))
    return ds.split(0.25, np.random.default_rng(1), block_units=25)


@pytest.fixture(scope="module")
def history(data):
    train_ds, test_ds = data
    return train(train_ds, test_ds, DQNConfig.smoke(num_steps=20), seed=0, progress=False)


@pytest.fixture
def policy():
    torch.manual_seed(0)
    return SFDQNPolicy(build_q_net(NetworkConfig(image_input="raw")))


def flip_bit_in(path, tensor, index: int = 0, mask: int = 0x80, unique: bool = True) -> None:
    """Flip one bit (default: the sign) of element ``index`` of ``tensor``'s bytes in the file.

    The first copy of the bytes is changed; with ``unique`` there must be only one.
    """
    raw = bytearray(path.read_bytes())
    data = tensor.detach().contiguous().numpy().tobytes()
    at = raw.find(data)
    assert at >= 0, "the tensor's bytes are not in the file"
    assert not unique or raw.find(data, at + 1) < 0, "the tensor's bytes are not unique"
    raw[at + index * tensor.element_size() + tensor.element_size() - 1] ^= mask
    path.write_bytes(bytes(raw))


# ------------------------------------------------------------------------------- the digest
def test_content_digest_is_canonical_and_sensitive():
    a = {"x": torch.arange(3.0), "y": [1, 2.5, "s", None, True], "z": {"k": np.zeros(2)}}
    b = {"z": {"k": np.zeros(2)}, "y": (1, 2.5, "s", None, True), "x": torch.arange(3.0)}
    assert content_digest(a) == content_digest(b)  # key order, list or tuple: the same
    assert content_digest(a) != content_digest({**a, "x": torch.arange(3.0).double()})
    assert content_digest(a) != content_digest({**a, "x": torch.tensor([0.0, 1.0, -2.0])})
    assert content_digest(a) != content_digest({**a, "y": [1, 2.5, "s", None, 1]})
    with pytest.raises(TypeError, match="not plain data"):
        content_digest({"f": object()})


def test_nonfinite_entries_names_them():
    state = {"a": torch.zeros(2), "b": torch.tensor([1.0, float("nan")]), "c": torch.arange(2)}
    assert nonfinite_entries({"n": state, "x": float("inf")}) == ["n.b", "x"]


# ------------------------------------------------------------------------------- policies
def test_one_flipped_bit_in_a_policy_tensor_is_refused(policy, tmp_path):
    path = tmp_path / "p.policy.pt"
    policy.save(path)
    flip_bit_in(path, policy.q_net.state_dict()["head.2.bias"], index=3)
    with pytest.raises(ValueError, match=rf"{path}: policy file fails its checksum"):
        SFDQNPolicy.load(path)


def test_a_policy_of_the_older_format_is_refused_clearly(policy, tmp_path):
    path = tmp_path / "old.policy.pt"
    torch.save({"format": "sfdqn-policy-1", "network": {}, "state_dict": {}}, path)
    with pytest.raises(ValueError, match=rf"{path}: policy format sfdqn-policy-1, this code"):
        SFDQNPolicy.load(path)


def test_a_policy_of_an_unknown_model_names_its_file(policy, tmp_path):
    path = tmp_path / "odd.policy.pt"
    network = {"model": "resnet", "joint_units": 32, "hidden_units": 64}
    obj = with_digest({"format": POLICY_FORMAT, "network": network, "state_dict": {}})
    torch.save(obj, path)
    with pytest.raises(ValueError, match=rf"{path}: policy file is damaged: unknown model"):
        SFDQNPolicy.load(path)


def test_a_policy_without_a_checksum_is_refused(policy, tmp_path):
    path = tmp_path / "bare.policy.pt"
    torch.save({"format": POLICY_FORMAT, "network": {}, "state_dict": {}}, path)
    with pytest.raises(ValueError, match=rf"{path}: policy file without a checksum"):
        SFDQNPolicy.load(path)


# ------------------------------------------------------------------------------- checkpoints
def test_one_flipped_bit_in_a_checkpoint_is_refused(data, tmp_path):
    train_ds, test_ds = data
    path = tmp_path / "run.ckpt.pt"
    cfg = DQNConfig.smoke(num_steps=20)
    train(train_ds, test_ds, cfg, seed=0, progress=False, checkpoint_path=path)
    bias = load_checkpoint(path)["learner"]["q_net"]["head.2.bias"]  # also in target, best
    flip_bit_in(path, bias, index=2, unique=False)
    with pytest.raises(CheckpointError, match=rf"{path}: checkpoint fails its checksum"):
        load_checkpoint(path)
    with pytest.raises(CheckpointError, match="fails its checksum"):
        train(train_ds, test_ds, cfg, seed=0, progress=False, checkpoint_path=path)


def test_a_checkpoint_with_the_right_tag_but_missing_entries_is_refused(tmp_path):
    path = tmp_path / "run.ckpt.pt"
    save_checkpoint({"fingerprint": "x", "learner": {"q_net": {}}}, path)
    with pytest.raises(CheckpointError, match=r"incomplete: missing curves, .*learner\.losses"):
        load_checkpoint(path)
    torch.save({"format": CHECKPOINT_FORMAT, "fingerprint": "x"}, path)  # no checksum
    with pytest.raises(CheckpointError, match="checkpoint without a checksum"):
        load_checkpoint(path)


def test_an_older_checkpoint_format_is_refused(tmp_path):
    path = tmp_path / "run.ckpt.pt"
    torch.save({"format": "sfdqn-dqn-checkpoint-v2", "fingerprint": "x"}, path)
    with pytest.raises(CheckpointError, match=r"format .*v3 \(found sfdqn-dqn-checkpoint-v2\)"):
        load_checkpoint(path)


# ------------------------------------------------------------------------------- training records
def test_a_training_record_round_trips_and_is_checked(history, tmp_path):
    store = Store(tmp_path)
    rec = save_record(store, "train/run", history, "key")
    again = load_record(store, "train/run", "key")
    assert again is not None
    np.testing.assert_array_equal(again.precision, rec.precision)
    assert load_record(store, "train/run", "other key") is None
    path = tmp_path / "train" / "run.npz"
    with np.load(path) as npz:
        assert int(npz["__format_version__"]) == RECORD_FORMAT_VERSION
        arrays = {k: npz[k] for k in npz.files}
    arrays["precision"] = arrays["precision"].copy()
    arrays["precision"][0] += 0.25  # a consistent zip whose content changed
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match=rf"{path}: training record fails its checksum"):
        read_record(path)
    assert load_record(store, "train/run", "key") is None


def test_a_truncated_training_record_is_a_clear_error(history, tmp_path, capsys):
    store = Store(tmp_path)
    save_record(store, "run", history, "key")
    path = tmp_path / "run.npz"
    path.write_bytes(path.read_bytes()[:-200])
    with pytest.raises(ValueError, match=rf"{path}: not a readable training record"):
        read_record(path)
    assert load_record(store, "run", "key", report=True) is None
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"{path}: not a readable training record" in err


def test_a_training_record_of_the_older_format_is_refused(history, tmp_path):
    store = Store(tmp_path)
    save_record(store, "run", history, "key")
    path = tmp_path / "run.npz"
    with np.load(path) as npz:  # the older layout: the curves and the meta, nothing else
        arrays = {k: npz[k] for k in npz.files if k not in ("__checksum__", "__format_version__")}
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match="without a format version: an older format"):
        read_record(path)


def test_a_damaged_policy_file_makes_its_record_absent(history, tmp_path, capsys):
    store = Store(tmp_path)
    save_record(store, "run", history, "key")
    best = tmp_path / "run.best.policy.pt"
    flip_bit_in(best, history.best_state_dict["head.2.bias"])
    assert load_record(store, "run", "key", report=True) is None
    assert f"{best}: policy file fails its checksum" in capsys.readouterr().err


def test_record_files_are_plain_zips(history, tmp_path):
    store = Store(tmp_path)
    save_record(store, "run", history, "key")
    with zipfile.ZipFile(tmp_path / "run.npz") as zf:
        assert "__checksum__.npy" in zf.namelist()
    _, meta = read_record(tmp_path / "run.npz")
    assert meta["fingerprint"] == "key"
    assert json.loads(json.dumps(meta))["steps_done"] == 20
