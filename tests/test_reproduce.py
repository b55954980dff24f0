"""The reproduce pipeline: caching, fingerprints, parallel runs, damaged files."""

from dataclasses import replace

import numpy as np
import pytest

from sfdqn.reproduce import (
    ReproduceConfig,
    Store,
    data_root,
    fingerprint,
    get_dataset,
    get_split,
    learning_curves,
    policy_precision,
    reference_precisions,
)


@pytest.fixture(scope="module")
def cfg():
    base = ReproduceConfig.smoke()
    return replace(
        base, dataset=replace(base.dataset, num_units=120), seeds=(0, 1), models=("shallow",)
    )


def test_data_root_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("SFDQN_DATA_DIR", str(tmp_path))
    assert data_root() == tmp_path
    assert Store.for_preset("smoke").root == tmp_path / "smoke"


def test_fingerprint_is_stable_and_sensitive():
    assert fingerprint({"a": 1, "b": [1, 2]}) == fingerprint({"b": [1, 2], "a": 1})
    assert fingerprint({"a": 1}) != fingerprint({"a": 2})


def test_cached_json_reuses_and_recomputes(tmp_path):
    store = Store(tmp_path)
    calls = []
    assert store.cached_json("x.json", "k1", lambda: calls.append(1) or {"v": 1}) == {"v": 1}
    assert store.cached_json("x.json", "k1", lambda: calls.append(1) or {"v": 2}) == {"v": 1}
    assert store.cached_json("x.json", "k2", lambda: calls.append(1) or {"v": 3}) == {"v": 3}
    assert len(calls) == 2
    (tmp_path / "x.json").write_text("{broken")
    assert store.cached_json("x.json", "k2", lambda: {"v": 4}) == {"v": 4}


def test_dataset_stage_reuses_and_replaces_damaged_files(cfg, tmp_path):
    store = Store(tmp_path)
    ds = get_dataset(cfg, store, progress=False)
    path = tmp_path / "dataset.npz"
    stamp = path.stat().st_mtime_ns
    assert get_dataset(cfg, store, progress=False).checksum() == ds.checksum()
    assert path.stat().st_mtime_ns == stamp
    path.write_bytes(path.read_bytes()[:1000])  # truncated: collected again, same bytes
    assert get_dataset(cfg, store, progress=False).checksum() == ds.checksum()


def test_a_dataset_of_another_collection_is_collected_again(cfg, tmp_path, monkeypatch):
    """The stored dataset's key covers the collection settings (streams change the data)."""
    from sfdqn import behaviour

    store = Store(tmp_path)
    two = get_dataset(cfg, store, progress=False)
    assert two.meta["collect_cfg"]["streams"] == 2
    original = behaviour.CollectConfig
    monkeypatch.setattr(behaviour, "CollectConfig", lambda: original(streams=1))
    one = get_dataset(cfg, store, progress=False)
    assert one.meta["collect_cfg"]["streams"] == 1
    assert one.checksum() != two.checksum()


def test_parallel_runs_equal_serial_runs(cfg, tmp_path):
    ds = get_dataset(cfg, Store(tmp_path / "d"), progress=False)
    train, test = get_split(cfg, ds)
    par = learning_curves(
        replace(cfg, workers=2), Store(tmp_path / "a"), train, test, progress=False
    )
    ser = learning_curves(
        replace(cfg, workers=1), Store(tmp_path / "b"), train, test, progress=False
    )
    for x, y in zip(par["shallow"], ser["shallow"], strict=True):
        np.testing.assert_array_equal(x.loss, y.loss)
        np.testing.assert_array_equal(x.precision, y.precision)
    prec = policy_precision(par["shallow"][0].policy(), test)
    assert 0.0 <= prec["precision"] <= 1.0
    refs = reference_precisions(test)
    assert refs["random"] == pytest.approx(1 / 3, abs=0.2)
    assert 0.0 <= refs["oracle"] <= 1.0


def test_unknown_preset():
    with pytest.raises(ValueError, match="unknown preset"):
        ReproduceConfig.named("huge")
