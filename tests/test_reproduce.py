"""The reproduce pipeline: caching, fingerprints, parallel runs, damaged files, its layout."""

import types
from dataclasses import replace

import numpy as np
import pytest

from sfdqn.experiments.learning_curves import (
    learning_curves,
    policy_precision,
    reference_precisions,
)
from sfdqn.experiments.stages import get_dataset, get_split
from sfdqn.experiments.store import Store, data_root, fingerprint
from sfdqn.presets import ReproduceConfig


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


def test_an_edited_cache_is_recomputed_and_said(tmp_path, capsys):
    """An entry's number changed by hand, its key kept: the checksum no longer holds."""
    import json

    store = Store(tmp_path)
    assert store.cached_json("x.json", "k", lambda: {"share_in_band": 0.5}) == {
        "share_in_band": 0.5
    }
    entry = json.loads((tmp_path / "x.json").read_text())
    entry["result"]["share_in_band"] = 0.999
    (tmp_path / "x.json").write_text(json.dumps(entry))
    assert store.stored_json("x.json", "k") is None
    again = store.cached_json("x.json", "k", lambda: {"share_in_band": 0.5})
    assert again == {"share_in_band": 0.5}
    err = capsys.readouterr().err
    assert f"{tmp_path / 'x.json'}: its content does not match its checksum: recomputing it" in err
    garbage = json.loads((tmp_path / "x.json").read_text()) | {"result": "garbage"}
    (tmp_path / "x.json").write_text(json.dumps(garbage))
    assert store.cached_json("x.json", "k", lambda: {"v": 1}) == {"v": 1}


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


def test_the_store_format_enters_every_key(cfg, tmp_path, monkeypatch):
    """A new store format recomputes every stage: dataset, training runs, cached studies."""
    from sfdqn.behaviour import CollectConfig
    from sfdqn.experiments import stages
    from sfdqn.experiments import store as store_mod

    ds = get_dataset(cfg, Store(tmp_path), progress=False)
    train, test = get_split(cfg, ds)

    def keys():
        return (
            stages.training_key(cfg.dqn, cfg.runtime, 0, train, test),
            store_mod.dataset_key(cfg.dataset.num_units, cfg.data_seed, cfg.env, CollectConfig()),
        )

    before = keys()
    assert before[1] == ds.meta["fingerprint"]
    Store(tmp_path).cached_json("x.json", "k", lambda: 1)
    monkeypatch.setattr(store_mod, "STORE_FORMAT_VERSION", store_mod.STORE_FORMAT_VERSION + 1)
    after = keys()
    assert before[0] != after[0]
    assert before[1] != after[1]
    assert Store(tmp_path).cached_json("x.json", "k", lambda: 2) == 2


def test_the_training_key_covers_runtime_and_engine(cfg, tmp_path, monkeypatch):
    from sfdqn import engines
    from sfdqn.experiments.stages import training_key
    from sfdqn.runtime import RuntimeConfig

    ds = get_dataset(cfg, Store(tmp_path), progress=False)
    train, test = get_split(cfg, ds)
    key = training_key(cfg.dqn, cfg.runtime, 0, train, test)
    assert key == training_key(cfg.dqn, cfg.runtime, 0, train, test)
    assert key != training_key(cfg.dqn, replace(cfg.runtime, eval_chunk=64), 0, train, test)
    assert key != training_key(cfg.dqn, RuntimeConfig(engine="torch"), 0, train, test)
    engine = engines.resolve_engine(cfg.dqn.update, cfg.runtime, "cpu")
    versions = {**engines.ENGINE_VERSIONS, engine: engines.ENGINE_VERSIONS[engine] + "-next"}
    monkeypatch.setattr(engines, "ENGINE_VERSIONS", versions)
    assert key != training_key(cfg.dqn, cfg.runtime, 0, train, test)


def test_run_cost_counts_the_networks_arithmetic():
    from sfdqn.dqn import DQNConfig
    from sfdqn.experiments.pool import forward_macs, run_cost
    from sfdqn.networks import NetworkConfig

    # by hand: conv 12x16x8 of 4x4x1, conv 6x8x16 of 3x3x8, joints 10x32, dense 800x64 and 64x9
    convs = 12 * 16 * 8 * 16 + 6 * 8 * 16 * 8 * 9
    assert forward_macs(NetworkConfig(model="shallow")) == convs + 320 + 800 * 64 + 64 * 9
    shallow, deep = DQNConfig.paper("shallow"), DQNConfig.paper("deep")
    assert run_cost(deep, 1000) > run_cost(shallow, 1000) > run_cost(shallow, 10)
    assert run_cost(DQNConfig.paper("shallow_literal"), 1000) > run_cost(deep, 1000)


def test_reproduce_is_orchestration_only():
    """``sfdqn.reproduce`` reads as the list of what the book runs: short, public imports only."""
    import ast
    from pathlib import Path

    import sfdqn.reproduce as rep

    source = Path(rep.__file__).read_text()
    assert len(source.splitlines()) < 300
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.module.startswith("sfdqn.experiments"):
            assert all(not alias.name.startswith("_") for alias in node.names), node.module
    assert set(rep.__all__) == {"PRESETS", "ReproduceConfig", "current_results", "reproduce"}


def test_presets_are_named_for_what_they_are():
    import sfdqn.cli
    from sfdqn.presets import PRESETS
    from sfdqn.sim.youbot import ArmConfig

    book, paper, smoke = (ReproduceConfig.named(p) for p in ("companion", "paper", "smoke"))
    assert (book.preset, paper.preset, smoke.preset) == ("companion", "paper", "smoke")
    assert ReproduceConfig() == book  # the defaults are the book's run
    assert paper.env.arm.delta == ArmConfig.paper().delta == 0.2  # Sec. III-B
    assert book.env.arm.delta == ArmConfig().delta < paper.env.arm.delta
    # the paper's protocol in both (Sec. IV-C)
    for cfg in (book, paper):
        assert (cfg.dataset.num_units, cfg.dqn.num_steps, cfg.dqn.units_per_step) == (
            12_000,
            20_000,
            10,
        )
        assert (cfg.dqn.target_sync_every, cfg.dqn.eval_every) == (500, 100)
    parser = sfdqn.cli.build_parser()
    reproduce_parser = parser._subparsers._group_actions[0].choices["reproduce"]
    preset = next(a for a in reproduce_parser._actions if a.dest == "preset")
    assert tuple(preset.choices) == PRESETS
    assert preset.default == "companion"


def test_validation_split_is_disjoint_by_episode(cfg, tmp_path):
    from sfdqn.experiments.stages import validation_split

    ds = get_dataset(cfg, Store(tmp_path), progress=False)
    train, test = get_split(cfg, ds)
    fit, val = validation_split(cfg, train)
    assert cfg.dataset.split_block_units == 20
    assert fit.num_units + val.num_units == train.num_units
    assert fit.num_units + val.num_units + test.num_units == ds.num_units
    assert val.num_units >= cfg.dataset.val_fraction * train.num_units
    assert val.checksum() == validation_split(cfg, train)[1].checksum()  # one D_val per D_train
    # whole episodes (cut into blocks of split_block_units) lie on one side only
    lengths = np.bincount(ds.episode)
    short = {int(e) for e in np.flatnonzero(lengths <= cfg.dataset.split_block_units)}
    sides = [set(map(int, part.episode)) & short for part in (fit, val, test)]
    assert not sides[0] & sides[1]
    assert not sides[0] & sides[2]
    assert not sides[1] & sides[2]
    # the grouped split of D_train/D_test (tested in test_dataset), from its own named stream
    from sfdqn.seeding import rng

    same = train.split(cfg.dataset.val_fraction, rng(cfg.data_seed, "validation"), block_units=20)
    assert [p.checksum() for p in same] == [fit.checksum(), val.checksum()]


def test_seeds_per_model():
    cfg = ReproduceConfig.companion()
    assert cfg.seeds_of("shallow") == tuple(range(10))
    assert cfg.seeds_of("deep") == tuple(range(5))
    assert cfg.ablation_seed_list == (0, 1, 2)
    with pytest.raises(ValueError, match="model_seeds"):
        replace(cfg, model_seeds=(("deep", 11),))
    with pytest.raises(ValueError, match="ablation_seeds"):
        replace(cfg, ablation_seeds=0)


def test_a_truncated_results_json_is_said_before_it_is_made_again(tmp_path, capsys):
    import sfdqn.reproduce as rp

    store = Store(tmp_path)
    (tmp_path / "results.json").write_text('{"total_seconds": 1.0, "resul')
    assert rp.current_results(ReproduceConfig.smoke(), store) is None
    err = capsys.readouterr().err
    assert err.strip() == f"sfdqn: {tmp_path / 'results.json'}: unreadable JSON: recomputing it"
    assert rp.current_results(ReproduceConfig.smoke(), store, report=False) is None
    assert capsys.readouterr().err == ""


def test_current_results_follow_the_files_the_config_and_the_source(tmp_path, monkeypatch):
    """results.json is returned as it is only while nothing it was made from has changed."""
    import sfdqn.reproduce as rp
    from sfdqn.experiments import store as store_module
    from sfdqn.experiments.store import results_key

    cfg = ReproduceConfig.smoke()
    store = Store(tmp_path)
    # a results.json of two fields, returned as read: its sections' readers are tested in
    # test_results and test_store_heals
    monkeypatch.setattr(rp, "Results", types.SimpleNamespace(from_json=lambda results: results))
    (tmp_path / "train").mkdir()
    (tmp_path / "train" / "run.npz").write_bytes(b"weights")
    (tmp_path / "sweep").mkdir()
    from sfdqn.experiments.store import content_checksum

    results = {"total_seconds": 1.0, "results_key": results_key(cfg, store)}
    store.write_json("results.json", {**results, "results_checksum": content_checksum(results)})
    assert rp.current_results(cfg, store) == store.read_json("results.json")
    # a number edited by hand, the key kept: not current, and said
    edited = {**results, "total_seconds": 0.999}
    store.write_json("results.json", {**edited, "results_checksum": content_checksum(results)})
    assert rp.current_results(cfg, store) is None
    store.write_json("results.json", {**results, "results_checksum": content_checksum(results)})

    def no_stages(*args, **kwargs):
        raise AssertionError("a stage ran although results.json was current")

    monkeypatch.setattr(rp, "_stages", no_stages)
    assert rp.reproduce(cfg, store, progress=False)["total_seconds"] == 1.0
    # neither the sweeps' folder, the input study, chapter 7's animation, a lock or temporary
    # file, nor the workers count
    (tmp_path / "sweep" / "grid.csv").write_text("a,b\n")
    for name in (
        "inputs.json",
        "inputs-image-only.json",
        "inputs-seeds-0-9.json",
        "closed_loop.gif",
        "online.json",  # chapter 7 writes it while the other chapters read the results
        "d3rlpy.json",
        "lookahead.json",  # chapter 9's long study, beside the results
    ):
        (tmp_path / name).write_bytes(b"not read by any stage")
    (tmp_path / ".x.tmp").write_bytes(b"partial")
    assert rp.current_results(replace(cfg, workers=7), store) is not None
    # the runtime does (stored runs are keyed by it), and so does every other field
    assert (
        rp.current_results(replace(cfg, runtime=replace(cfg.runtime, eval_chunk=7)), store) is None
    )
    assert rp.current_results(replace(cfg, seeds=(0, 1)), store) is None
    # one changed byte of a stored file, a file added, a file removed
    (tmp_path / "train" / "run.npz").write_bytes(b"weightz")
    assert rp.current_results(cfg, store) is None
    (tmp_path / "train" / "run.npz").write_bytes(b"weights")
    assert rp.current_results(cfg, store) is not None
    (tmp_path / "extra.json").write_text("{}")
    assert rp.current_results(cfg, store) is None
    (tmp_path / "extra.json").unlink()
    (tmp_path / "train" / "run.npz").unlink()
    assert rp.current_results(cfg, store) is None
    (tmp_path / "train" / "run.npz").write_bytes(b"weights")
    # a change of the package's source
    monkeypatch.setattr(store_module, "source_digest", lambda: "another source")
    assert rp.current_results(cfg, store) is None
    with pytest.raises(AssertionError, match="a stage ran"):
        rp.reproduce(cfg, store, progress=False)


def test_a_path_and_its_bytes_enter_the_content_digest(tmp_path):
    store = Store(tmp_path)
    (tmp_path / "a").write_bytes(b"xy")
    first = store.content_digest()
    (tmp_path / "a").rename(tmp_path / "b")
    assert store.content_digest() != first  # same bytes, another name
    (tmp_path / "b").rename(tmp_path / "a")
    assert store.content_digest() == first
    assert Store(tmp_path / "missing").content_digest() != first


def test_a_training_run_is_split_and_keyed_once(cfg, tmp_path, monkeypatch):
    """Runs on one D_train share one D_val; each run's key is computed once, where it is made."""
    from sfdqn.experiments import stages
    from sfdqn.experiments.pool import train_many

    ds = get_dataset(cfg, Store(tmp_path), progress=False)
    train, test = get_split(cfg, ds)
    calls = {"split": 0, "key": 0}
    split, key = stages.validation_split, stages.training_key

    def counted_split(*args, **kwargs):
        calls["split"] += 1
        return split(*args, **kwargs)

    def counted_key(*args, **kwargs):
        calls["key"] += 1
        return key(*args, **kwargs)

    monkeypatch.setattr(stages, "validation_split", counted_split)
    monkeypatch.setattr(stages, "training_key", counted_key)
    monkeypatch.setattr(stages, "_PREPARED", {})
    specs = [(cfg.dqn, seed, f"run-{seed}") for seed in cfg.seeds]
    one = replace(cfg, workers=1)
    records = train_many(one, Store(tmp_path / "runs"), train, test, specs, progress=False)
    # once where each run is made, once in the task that trains it (one worker: this process),
    # which checks it against the client's
    assert calls == {"split": 1, "key": 2 * len(specs)}
    calls.update(split=0, key=0)
    again = train_many(one, Store(tmp_path / "runs"), train, test, specs, progress=False)
    assert calls == {"split": 0, "key": len(specs)}  # all stored: no task, the split kept
    assert [r.meta["fingerprint"] for r in again] == [r.meta["fingerprint"] for r in records]
    fit, val = split(cfg, train)
    for (dqn, seed, _), rec in zip(specs, records, strict=True):
        assert rec.meta["fingerprint"] == key(
            dqn, cfg.runtime, seed, fit, test, val, cfg.env.contact
        )
    run = stages.TrainingRun.of(cfg, train, test, cfg.dqn, seed=0, name="run-0")
    assert (run.fit_ds.checksum(), run.val_ds.checksum()) == (fit.checksum(), val.checksum())
    assert run.net_test_ds is test  # raw images: the network reads D_test as it is
