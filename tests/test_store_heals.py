"""A damaged results store is recomputed, never a traceback: ``sfdqn reproduce`` as a subprocess.

One smoke run is made once (the session's, ``conftest.py``); each test damages a copy of it,
reruns ``reproduce`` and expects exit status 0, one line on stderr per damaged file, every
damaged file rewritten intact, and the same ``results.json`` (timings aside).
"""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch

pytestmark = pytest.mark.slow

RUN = "train/shallow-per_unit-s0"  # the first seed: its final policy enters the closed loop


def swap_action_subsets(dataset):
    """Rewrite a dataset file's meta in place: its 'increase' and 'decrease' subsets swapped."""
    with np.load(dataset) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta = json.loads(arrays["__meta__"].tobytes())
    meta["action_subsets"]["increase"], meta["action_subsets"]["decrease"] = (
        meta["action_subsets"]["decrease"],
        meta["action_subsets"]["increase"],
    )
    arrays["__meta__"] = np.frombuffer(json.dumps(meta, sort_keys=True).encode(), np.uint8)
    np.savez(dataset, **arrays)


def reproduce(data_dir, timeout=600):
    env = {**os.environ, "SFDQN_DATA_DIR": str(data_dir)}
    return subprocess.run(
        [sys.executable, "-m", "sfdqn.cli", "reproduce", "--preset", "smoke", "--quiet"],
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
        check=False,
    )


def scrub(obj):
    """``obj`` without its wall and CPU times (they differ between a run and its recomputation),
    nor the key of the stored files, which hold such times too."""
    if isinstance(obj, dict):
        return {
            k: scrub(v)
            for k, v in obj.items()
            if k not in ("timings", "results_key", "results_checksum") and "seconds" not in k
        }
    if isinstance(obj, list):
        return [scrub(v) for v in obj]
    return obj


def results_of(root):
    return json.dumps(scrub(json.loads((root / "results.json").read_text())), sort_keys=True)


@pytest.fixture(scope="module")
def base(smoke_reference):
    """The session's smoke reproduce (``conftest.py``); the tests damage copies of it."""
    return smoke_reference


@pytest.fixture
def work(base, tmp_path):
    shutil.copytree(base, tmp_path / "data", ignore=shutil.ignore_patterns(".complete"))
    return tmp_path / "data"


def flip_sign_of_largest(path, name: str) -> None:
    """Flip the sign bit of the largest element of tensor ``name`` in a stored policy file."""
    state = torch.load(path, weights_only=True)["state_dict"]
    tensor = state[name].contiguous()
    raw = bytearray(path.read_bytes())
    data = tensor.numpy().tobytes()
    at = raw.find(data)
    assert at >= 0
    assert raw.find(data, at + 1) < 0
    index = int(tensor.abs().argmax())
    raw[at + 4 * index + 3] ^= 0x80  # float32, little-endian: the sign bit
    path.write_bytes(bytes(raw))


def state_of(path):
    return torch.load(path, weights_only=True)["state_dict"]


def assert_healed(proc, base, work, damaged):
    assert proc.returncode == 0, f"reproduce failed ({proc.returncode}):\n{proc.stderr}"
    lines = [line for line in proc.stderr.splitlines() if line.startswith("sfdqn: ")]
    for path in damaged:
        said = [line for line in lines if str(path) in line]
        assert len(said) == 1, f"{path}: expected one line on stderr, got {said}\n{proc.stderr}"
        assert said[0].endswith("recomputing it")
    assert "Traceback" not in proc.stderr
    assert results_of(work / "smoke") == results_of(base / "smoke")


def test_a_flipped_bit_and_valid_policies_under_the_wrong_names_are_recomputed(base, work):
    """One rerun for two kinds of damage to the closed loop's policies: a flipped bit in the
    first seed's, and the next two seeds' files swapped (each loads, neither is the one its
    record names)."""
    smoke = work / "smoke"
    policy = smoke / f"{RUN}.policy.pt"
    flip_sign_of_largest(policy, "head.2.bias")
    s1 = smoke / "train/shallow-per_unit-s1.policy.pt"
    s2 = smoke / "train/shallow-per_unit-s2.policy.pt"
    a, b = s1.read_bytes(), s2.read_bytes()
    s1.write_bytes(b)
    s2.write_bytes(a)
    (smoke / "closed_loop.json").unlink()  # the closed loop reads these policies again
    proc = reproduce(work)
    assert_healed(proc, base, work, [policy, s1, s2])
    good = state_of(base / "smoke" / f"{RUN}.policy.pt")
    again = state_of(policy)
    assert all(torch.equal(good[k], again[k]) for k in good)
    assert s1.read_bytes() == a
    assert s2.read_bytes() == b


def test_damaged_files_of_every_kind_are_recomputed(base, work):
    from sfdqn.checkpoint import save_checkpoint

    smoke = work / "smoke"
    # a truncated training record
    record = smoke / "train/deep-per_unit-s1.npz"
    record.write_bytes(record.read_bytes()[:-300])
    # a checkpoint with the right tag but missing entries, for a run without its record
    (smoke / "train/shallow-per_unit-s1.npz").unlink()
    incomplete = smoke / "train/shallow-per_unit-s1.ckpt.pt"
    save_checkpoint({"learner": {}}, incomplete)
    # a corrupt checkpoint, for another run without its record
    (smoke / "train/shallow-minibatch-s1.npz").unlink()
    corrupt = smoke / "train/shallow-minibatch-s1.ckpt.pt"
    corrupt.write_bytes(np.random.default_rng(0).bytes(5000))
    # a truncated policy file
    best = smoke / "train/shallow-per_unit-s2.best.policy.pt"
    best.write_bytes(best.read_bytes()[:-100])
    # the dataset's meta rewritten (its action subsets): the checksum covers it
    dataset = smoke / "dataset.npz"
    swap_action_subsets(dataset)
    # a broken JSON cache
    speed = smoke / "speed_limit.json"
    speed.write_text(speed.read_text()[:50])

    proc = reproduce(work)
    assert_healed(proc, base, work, [record, incomplete, corrupt, best, dataset, speed])
    assert not incomplete.exists()  # the runs completed
    assert not corrupt.exists()

    from sfdqn.dataset import OfflineDataset
    from sfdqn.experiments.store import read_record
    from sfdqn.policy import SFDQNPolicy

    OfflineDataset.load(dataset)
    read_record(record)
    SFDQNPolicy.load(best)


def test_current_results_are_read_while_another_run_holds_the_store(smoke_reference, tmp_path):
    """The book's chapters call reproduce() side by side: with results current, none waits."""
    import fcntl
    import threading

    from sfdqn.experiments.store import Store
    from sfdqn.presets import ReproduceConfig
    from sfdqn.reproduce import reproduce

    shutil.copytree(smoke_reference / "smoke", tmp_path / "smoke")
    store = Store.for_preset("smoke", tmp_path)
    found = {}
    with store.path(".lock").open("a+") as held:
        fcntl.flock(held, fcntl.LOCK_EX)  # as a running reproduce holds it
        reader = threading.Thread(
            target=lambda: found.update(
                r=reproduce(ReproduceConfig.smoke(), store, progress=False)
            ),
            daemon=True,
        )
        reader.start()
        reader.join(timeout=60)
        waited = reader.is_alive()
    reader.join(timeout=60)  # the lock is released: a reader that waited ends now
    assert not waited, "reproduce waited for the lock although its results were current"
    stored = json.loads((tmp_path / "smoke" / "results.json").read_text())
    del stored["results_checksum"]
    assert json.dumps(found["r"].to_json(), sort_keys=True) == json.dumps(stored, sort_keys=True)


def test_a_results_file_whose_checksum_was_made_to_match_is_read_by_its_studies(base, work):
    """Content no study writes (a word for a share), its checksum recomputed to match: refused
    by the closed-loop study's reader, said once, and made again from the stored stages."""
    from sfdqn.experiments.store import content_checksum

    path = work / "smoke" / "results.json"
    results = json.loads(path.read_text())
    results.pop("results_checksum")
    results["closed_loop"][0]["share_in_band"] = "high"
    path.write_text(json.dumps({**results, "results_checksum": content_checksum(results)}))
    proc = reproduce(work)
    assert_healed(proc, base, work, [path])
    said = [line for line in proc.stderr.splitlines() if str(path) in line]
    assert "section 'closed_loop'" in said[0]
    assert "'share_in_band' must be a number" in said[0]
