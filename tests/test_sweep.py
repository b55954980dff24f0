"""sfdqn sweep: the spec's checks, the table, reuse and resume, failures, executors agree."""

import hashlib
import shutil
from pathlib import Path

import numpy as np
import pytest

from sfdqn.dataset import OfflineDataset
from sfdqn.executors import DaskExecutor, LocalExecutor
from sfdqn.experiments.sweep import (
    METRICS,
    SweepSpecError,
    field_paths,
    load_spec,
    read_sweep,
    run_sweep,
    set_field,
)
from sfdqn.presets import ReproduceConfig
from unit_helpers import sweep_table_science

SMOKE_2X2 = Path(__file__).parents[1] / "sweeps" / "smoke-2x2.toml"


def spec_file(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


GRID = 'preset = "smoke"\nseeds = [0]\n[grid]\n'


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('preset = "smoke"\nseeds = [0]\n', "give either a \\[grid\\]"),
        (GRID, "\\[grid\\] is empty"),
        (GRID + '"dqn.gamma" = []\n', "needs a non-empty list"),
        (GRID + '"dqn.gamma" = 0.5\n', "needs a non-empty list"),
        (GRID + '"dqn.gama" = [0.5]\n', "DQNConfig has no field 'gama'"),
        (GRID + '"dqn.gamma" = ["high"]\n', "dqn.gamma must be a number"),
        (GRID + '"dqn.num_steps" = [2.5]\n', "dqn.num_steps must be an integer"),
        (GRID + '"dqn.gamma" = [1.5]\n', "dqn.gamma = 1.5: .*gamma"),
        (GRID + '"dqn.network.model" = ["nope"]\n', "dqn.network.model"),
        (GRID + '"env.arm" = [1]\n', "env.arm is a config of its own"),
        (GRID + '"closed_loop.steps" = [5]\n', "not a field a sweep may vary"),
        (GRID + '"dqn.gamma" = [0.5, 0.5]\n', "point 1 repeats point 0"),
        ('preset = "fast"\nseeds = [0]\n[grid]\n"dqn.gamma" = [0.5]\n', "preset must be one of"),
        ('preset = "smoke"\nseeds = []\n[grid]\n"dqn.gamma" = [0.5]\n', "seeds must be"),
        ('preset = "smoke"\nseeds = [0, 0]\n[grid]\n"dqn.gamma" = [0.5]\n', "distinct"),
        ('preset = "smoke"\nseeds = [0]\ncolour = 1\n[grid]\n"dqn.gamma" = [0.5]\n', "unknown key"),
        ('preset = "smoke"\nseeds = [0]\nname = "a/b"\n[grid]\n"dqn.gamma" = [0.5]\n', "name"),
        (
            'preset = "smoke"\nseeds = [0]\nname = "a\\u0000b"\n[grid]\n"dqn.gamma" = [0.5]\n',
            "name must be a file name",
        ),
        (
            f'preset = "smoke"\nseeds = [0]\nname = "{"n" * 300}"\n[grid]\n"dqn.gamma" = [0.5]\n',
            "name must be a file name of at most 100",
        ),
        (GRID + '"dqn.gamma" = [0.5]\n[[points]]\n"dqn.lr" = 1\n', "not both"),
        ('preset = "smoke"\nseeds = [0]\npoints = [1]\n', "non-empty list of tables"),
        ("preset = = 1\n", "not a TOML file"),
    ],
)
def test_spec_errors_are_one_clear_message(tmp_path, text, match):
    path = spec_file(tmp_path, text)
    with pytest.raises(SweepSpecError, match=match) as info:
        load_spec(path)
    assert str(path) in str(info.value)
    assert "\n" not in str(info.value)


def test_missing_spec_file(tmp_path):
    with pytest.raises(SweepSpecError, match="no such sweep spec"):
        load_spec(tmp_path / "absent.toml")


def test_grid_is_crossed_and_points_listed(tmp_path):
    spec = load_spec(SMOKE_2X2)
    assert spec.num_runs == 8
    assert spec.varying == ["dqn.gamma", "env.arm.delta"]
    assert [(c.dqn.gamma, c.env.arm.delta) for c in spec.configs] == [
        (0.0, 0.0003),
        (0.0, 0.002),
        (0.9, 0.0003),
        (0.9, 0.002),
    ]
    path = spec_file(
        tmp_path,
        'preset = "smoke"\nseeds = [3]\n[[points]]\n"dqn.gamma" = 0\n'
        '[[points]]\n"dqn.gamma" = 0.5\n"dqn.lr" = 1e-3\n',
    )
    spec = load_spec(path)
    assert spec.name == "s"
    assert spec.seeds == (3,)
    assert spec.configs[0].dqn.gamma == 0.0
    assert isinstance(spec.configs[0].dqn.gamma, float)  # an integer where a float is asked
    assert (spec.configs[1].dqn.gamma, spec.configs[1].dqn.lr) == (0.5, 1e-3)
    assert spec.varying == ["dqn.gamma", "dqn.lr"]


def test_the_command_lines_spelling_works_too(tmp_path):
    path = spec_file(
        tmp_path,
        'preset = "smoke"\nseeds = [0]\n[grid]\n"network.model" = ["deep"]\n'
        '"dqn.eval-every" = [20]\n',
    )
    (cfg,) = load_spec(path).configs
    assert cfg.dqn.network.model == "deep"
    assert cfg.dqn.eval_every == 20


def test_set_field_and_field_paths():
    base = ReproduceConfig.smoke()
    cfg = set_field(base, "env.arm.delta", 0.002)
    assert cfg.env.arm.delta == 0.002
    assert base.env.arm.delta != 0.002  # a copy
    paths = field_paths(base)
    assert "dqn.network.model" in paths
    assert "env.arm.delta" in paths
    assert paths["dqn.gamma"] == base.dqn.gamma
    with pytest.raises(SweepSpecError, match="has no field 'nope'"):
        set_field(base, "env.nope", 1)
    with pytest.raises(TypeError, match="must be true or false"):
        set_field(base, "dqn.double_q", 1)
    # a fixed-length tuple field from a TOML list, element by element
    pair = set_field(base, "env.surface.finish_depth", [0.03, 0.06])
    assert pair.env.surface.finish_depth == (0.03, 0.06)
    with pytest.raises(TypeError, match=r"finish_depth\[1\] must be a number"):
        set_field(base, "env.surface.finish_depth", [0.03, "deep"])
    with pytest.raises(TypeError, match="must be a list of 2 values"):
        set_field(base, "env.surface.finish_depth", [0.03])


def tree_bytes(root: Path, pattern: str) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob(pattern))
    }


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("local")
    result = run_sweep(SMOKE_2X2, data_dir=root, executor=LocalExecutor(2), progress=False)
    return root, result


@pytest.mark.slow
def test_sweep_table_is_tidy_and_read_back(local_sweep):
    root, result = local_sweep
    table = result.table
    assert len(table) == 8
    assert list(table.columns[:4]) == ["point", "dqn.gamma", "env.arm.delta", "seed"]
    assert [*METRICS, "run", "record_sha256", "error"] == list(table.columns[4:])
    for run, named in zip(table["run"], table["record_sha256"], strict=True):  # its record
        record = root / "smoke" / "sweep" / f"{run}.npz"
        assert named == hashlib.sha256(record.read_bytes()).hexdigest()
    assert (table["error"] == "").all()
    assert table["final_precision"].between(0, 1).all()
    assert result.trained == 8
    assert result.failures == []
    assert result.table_path == root / "smoke" / "sweep" / "smoke-2x2.csv"
    back = read_sweep(SMOKE_2X2, data_dir=root)
    assert back.equals(table)


@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_table_and_bytes(local_sweep, tmp_path):
    root, result = local_sweep
    with DaskExecutor("local", workers=2) as ex:
        other = run_sweep(SMOKE_2X2, data_dir=tmp_path, executor=ex, progress=False)
    assert sweep_table_science(other.table_path) == sweep_table_science(result.table_path)
    assert tree_bytes(tmp_path, "*.pt") == tree_bytes(root, "*.pt")  # every policy's weights
    assert len(tree_bytes(root, "*.pt")) == 16
    for name in tree_bytes(root, "datasets/*.npz"):
        a = OfflineDataset.load(root / name).checksum()
        b = OfflineDataset.load(tmp_path / name).checksum()
        assert a == b  # the arrays (the meta holds the collection's wall time)


@pytest.mark.slow
def test_one_worker_in_this_process_gives_the_same_bytes(local_sweep, tmp_path):
    root, result = local_sweep
    serial = run_sweep(SMOKE_2X2, data_dir=tmp_path, executor=LocalExecutor(1), progress=False)
    assert sweep_table_science(serial.table_path) == sweep_table_science(result.table_path)
    assert tree_bytes(tmp_path, "*.pt") == tree_bytes(root, "*.pt")


@pytest.mark.slow
def test_rerun_reuses_and_resumes(local_sweep, tmp_path):
    root, result = local_sweep
    shutil.copytree(root, tmp_path / "copy")
    sweep = tmp_path / "copy" / "smoke" / "sweep"
    again = run_sweep(
        SMOKE_2X2, data_dir=tmp_path / "copy", executor=LocalExecutor(1), progress=False
    )
    assert again.trained == 0
    kept = {p: p.stat().st_mtime_ns for p in sweep.glob("runs/*-s0.npz")}
    for path in sweep.glob("runs/*-s1*"):  # as if killed before the seed-1 runs finished
        path.unlink()
    resumed = run_sweep(
        SMOKE_2X2, data_dir=tmp_path / "copy", executor=LocalExecutor(2), progress=False
    )
    assert resumed.trained == 4
    assert {p: p.stat().st_mtime_ns for p in kept} == kept  # the finished runs untouched
    assert sweep_table_science(resumed.table_path) == sweep_table_science(result.table_path)


@pytest.mark.slow
def test_a_failing_run_is_reported_and_the_others_complete(tmp_path, capfd):
    path = spec_file(
        tmp_path,
        'preset = "smoke"\nseeds = [0]\n[[points]]\n"dqn.lr" = 1e-4\n'
        '[[points]]\n"dqn.lr" = 1e30\n',  # diverges at the first timeStep
    )
    result = run_sweep(path, data_dir=tmp_path, executor=LocalExecutor(2), progress=False)
    assert len(result.failures) == 1
    failure = result.failures[0]
    assert failure.attempts == 2  # retried once
    assert "NonFiniteTrainingError" in failure.error
    table = result.table
    assert table.loc[0, "error"] == ""
    assert np.isfinite(table.loc[0, "final_precision"])
    assert "NonFiniteTrainingError" in table.loc[1, "error"]
    assert np.isnan(table.loc[1, "final_precision"])
    err = capfd.readouterr().err
    assert "failed after 2 attempts" in err
    assert '"dqn.lr": 1e+30' in err  # its config
    assert "Traceback" in err


@pytest.mark.slow
def test_a_table_that_fails_its_checks_is_refused_until_the_sweep_writes_it_again(
    local_sweep, tmp_path
):
    """An edited cell, a missing .sha256, a record swapped under a row: refused, then healed."""
    from sfdqn.experiments.conditions_map.tables import load_summary
    from sfdqn.experiments.sweep import SweepTableError

    root, result = local_sweep
    work = tmp_path / "copy"
    shutil.copytree(root, work)
    table = work / "smoke" / "sweep" / "smoke-2x2.csv"
    sums = table.with_name("smoke-2x2.csv.sha256")
    text = table.read_text()
    value = repr(float(result.table.loc[0, "final_precision"]))
    assert value in text
    table.write_text(text.replace(value, "0.999", 1))  # a number edited, its hash kept
    with pytest.raises(SweepTableError, match=r"does not match smoke-2x2\.csv\.sha256"):
        read_sweep(SMOKE_2X2, data_dir=work)
    table.write_text(text)
    assert read_sweep(SMOKE_2X2, data_dir=work).equals(result.table)
    sums.unlink()  # a table of the format before, or one whose sum was never written
    with pytest.raises(SweepTableError, match=r"no smoke-2x2.csv.sha256 beside it.*sfdqn sweep"):
        read_sweep(SMOKE_2X2, data_dir=work)
    shutil.copy(root / "smoke" / "sweep" / sums.name, sums)
    runs = list(result.table["run"])
    a, b = (work / "smoke" / "sweep" / f"{run}.npz" for run in runs[:2])
    a_bytes, b_bytes = a.read_bytes(), b.read_bytes()
    a.write_bytes(b_bytes)  # another valid record under the first row's run
    with pytest.raises(SweepTableError, match=f"record .* of run {runs[0]} is missing or not"):
        read_sweep(SMOKE_2X2, data_dir=work)
    summary = load_summary(SMOKE_2X2, data_dir=work)  # the book's reader: no table, the reason
    assert summary.summary is None
    assert "fails its check" in summary.note
    a.write_bytes(a_bytes)
    table.write_text(text.replace(value, "0.999", 1))
    again = run_sweep(SMOKE_2X2, data_dir=work, executor=LocalExecutor(1), progress=False)
    assert again.trained == 0  # every stored run reused, the table written again
    assert read_sweep(SMOKE_2X2, data_dir=work).equals(result.table)


def test_read_sweep_before_it_ran(tmp_path):
    with pytest.raises(FileNotFoundError, match="run: sfdqn sweep"):
        read_sweep(SMOKE_2X2, data_dir=tmp_path)


def test_the_conditions_map_spec_checks():
    spec = load_spec(Path(__file__).parents[1] / "sweeps" / "conditions-map.toml")
    assert spec.preset == "companion"
    assert len(spec.seeds) >= 3
    deltas = {c.env.arm.delta for c in spec.configs}
    assert {0.0003, 0.0006, 0.001, 0.002, 0.0035, 0.2} <= deltas
    assert {c.dqn.gamma for c in spec.configs} == {0.0, 0.5, 0.9, 0.99}
    assert {c.dqn.network.image_input for c in spec.configs} == {
        "raw",
        "difference",
        "mask",
        "centred_mask",
        "disc",
    }
    assert {c.env.arm.position_noise for c in spec.configs} == {0.0, 2e-5, 1e-4, 3e-4}
    assert spec.varying == [
        "env.arm.delta",
        "dqn.gamma",
        "dqn.network.image_input",
        "env.arm.position_noise",
    ]
    # nine points vary delta or gamma alone, on the raw image and an exact arm
    from sfdqn.experiments.sweep_spec import point_key

    old = [c for c in spec.configs if c.dqn.network.image_input == "raw"]
    old = [c for c in old if c.env.arm.position_noise == 0.0]
    assert len(old) == 9
    assert len({point_key(c) for c in old}) == 9


def test_every_spec_in_the_repository_checks():
    specs = sorted((Path(__file__).parents[1] / "sweeps").glob("*.toml"))
    assert len(specs) >= 4
    for path in specs:
        assert load_spec(path).configs, path
    learner = load_spec(Path(__file__).parents[1] / "sweeps" / "learner-readings.toml")
    assert {(c.dqn.cql_alpha, c.dqn.update) for c in learner.configs} == {
        (0.0, "per_unit"),
        (0.0, "minibatch"),
        (1.0, "per_unit"),
        (1.0, "minibatch"),
    }
    assert len(learner.seeds) >= 3


def test_summarise_sweep_by_hand():
    import pandas as pd

    from sfdqn.experiments.sweep import summarise_sweep

    table = pd.DataFrame(
        {
            "point": [0, 0, 0, 1, 1],
            "dqn.gamma": [0.5, 0.5, 0.5, 0.9, 0.9],
            "seed": [0, 1, 2, 0, 1],
            "final_precision": [0.2, 0.4, 0.6, 0.5, float("nan")],
            "error": ["", "", "", "", "NonFiniteTrainingError: diverged"],
        }
    )
    out = summarise_sweep(table, metrics=("final_precision",))
    assert out["dqn.gamma"].tolist() == [0.5, 0.9]
    assert out["seeds"].tolist() == [3, 1]
    assert out["failed"].tolist() == [0, 1]
    assert out.loc[0, "final_precision"] == pytest.approx(0.4)
    assert 0.2 <= out.loc[0, "final_precision low"] <= 0.4 <= out.loc[0, "final_precision high"]
    assert out.loc[1, "final_precision"] == 0.5  # one seed: no interval
    assert np.isnan(out.loc[1, "final_precision low"])
    assert summarise_sweep(table, metrics=("final_precision",)).equals(out)  # deterministic
    with pytest.raises(ValueError, match="lacks"):
        summarise_sweep(table, metrics=("peak_precision",))


@pytest.mark.slow
def test_map_closed_loop_on_the_smoke_grid(local_sweep):
    from sfdqn.experiments.map_closed_loop import map_closed_loop, stored_map_closed_loop
    from sfdqn.experiments.sweep import load_spec

    root, _ = local_sweep
    spec = load_spec(SMOKE_2X2)
    assert stored_map_closed_loop(spec, data_dir=root) is None  # not run yet
    from sfdqn.experiments.map_results import MapClosedLoopResult, MapRealResult

    typed = map_closed_loop(spec, data_dir=root, workers=1)
    assert isinstance(typed, MapClosedLoopResult)
    assert [c.point for c in typed.cells] == [0, 1, 2, 3]
    out = typed.to_json()
    assert [c["point"] for c in out["cells"]] == [0, 1, 2, 3]
    base = ReproduceConfig.smoke()
    runs = len(base.closed_loop.surfaces) * len(base.closed_loop_seeds)
    for cell in out["cells"]:
        assert cell["policy_seeds"] == [0, 1]
        assert cell["pairs"] == runs
        rows = [r for r in out["rows"] if r["cell"] == cell["point"]]
        sfdqn = [r["share_in_band"] for r in rows if r["policy_seed"] is not None]
        prop = [r["share_in_band"] for r in rows if r["controller"] == "proportional"]
        assert len(sfdqn) == 2 * runs
        assert len(prop) == runs
        # the summary is the mean over the pairs of the seeds' mean, and its paired difference
        assert cell["sfdqn"]["estimate"] == pytest.approx(np.mean(sfdqn))
        assert cell["proportional"]["estimate"] == pytest.approx(np.mean(prop))
        assert cell["difference"]["estimate"] == pytest.approx(np.mean(sfdqn) - np.mean(prop))
        assert set(cell["fields"]) == {"dqn.gamma", "env.arm.delta"}
    # the proportional controller does not depend on gamma: same worlds, same runs
    prop_of = {c["point"]: c["proportional"]["estimate"] for c in out["cells"]}
    deltas = {c["point"]: c["fields"]["env.arm.delta"] for c in out["cells"]}
    for a in prop_of:
        for b in prop_of:
            if deltas[a] == deltas[b]:
                assert prop_of[a] == prop_of[b]
    stored = stored_map_closed_loop(spec, data_dir=root)
    assert isinstance(stored, MapClosedLoopResult)
    assert stored.to_json()["cells"] == out["cells"]
    # the same policies on the real-frame benchmark, one score per training seed and set
    from sfdqn.experiments.map_closed_loop import map_real_frames, stored_map_real_frames

    assert stored_map_real_frames(spec, data_dir=root) is None
    typed_real = map_real_frames(spec, data_dir=root)
    assert isinstance(typed_real, MapRealResult)
    real = typed_real.to_json()
    for cell in real["cells"]:
        assert [s["seed"] for s in cell["seeds"]] == [0, 1]
        for name in ("real", "semi-real", "simulated-real"):
            values = [s[name]["balanced_precision"] for s in cell["seeds"]]
            assert all(0.0 <= v <= 1.0 for v in values)
            assert cell[name]["balanced_precision"]["estimate"] == pytest.approx(np.mean(values))
        # the joints moved from the D_train mean: offset 0 is the benchmark's own reading
        assert [j["offset"] for j in cell["joints"]] == [0.0, 0.01, 0.05, 0.2]
        for s in cell["seeds"]:
            assert s["joints"][0]["agreement"] == 1.0
            assert s["joints"][0]["balanced_precision"] == pytest.approx(
                s["real"]["balanced_precision"]
            )
            assert all(0.0 <= j["agreement"] <= 1.0 for j in s["joints"])
    stored_real = stored_map_real_frames(spec, data_dir=root)
    assert isinstance(stored_real, MapRealResult)
    assert stored_real.to_json()["cells"] == real["cells"]


def test_the_reduced_map_is_part_of_the_full_map():
    from sfdqn.experiments.sweep_spec import point_key

    sweeps = Path(__file__).parents[1] / "sweeps"
    reduced, full = (
        load_spec(sweeps / "reduced-map.toml"),
        load_spec(sweeps / "conditions-map.toml"),
    )
    assert reduced.preset == full.preset
    assert set(reduced.seeds) <= set(full.seeds)
    # the same cells, so the same stored runs (a run is named by its cell's config)
    assert {point_key(c) for c in reduced.configs} <= {point_key(c) for c in full.configs}
    assert reduced.num_runs <= 3  # inside make book's budget


def test_a_point_in_the_presets_world_reuses_its_dataset(tmp_path):
    from dataclasses import replace as dc_replace

    from sfdqn.experiments.stages import get_dataset
    from sfdqn.experiments.store import Store
    from sfdqn.experiments.sweep import _dataset_name, _DatasetTask, _reuse_preset_dataset

    cfg = ReproduceConfig.smoke()
    preset = Store(tmp_path / "smoke")
    sweep = Store(tmp_path / "smoke" / "sweep")
    name, _ = _dataset_name(cfg)
    task = _DatasetTask(cfg, str(sweep.root), name)
    assert not _reuse_preset_dataset(task, sweep)  # no preset dataset yet
    ds = get_dataset(cfg, preset, progress=False, workers=1)
    assert _reuse_preset_dataset(task, sweep)
    copied = sweep.path(f"{name}.npz")
    assert copied.read_bytes() == preset.path("dataset.npz").read_bytes()
    assert OfflineDataset.load(copied).checksum() == ds.checksum()
    assert not _reuse_preset_dataset(task, sweep)  # there already: nothing to do
    # another world is never given the preset's data
    other = dc_replace(cfg, env=dc_replace(cfg.env, arm=dc_replace(cfg.env.arm, delta=0.002)))
    other_task = _DatasetTask(other, str(sweep.root), _dataset_name(other)[0])
    assert not _reuse_preset_dataset(other_task, sweep)
    # a damaged preset file is not copied
    copied.unlink()
    raw = bytearray(preset.path("dataset.npz").read_bytes())
    raw[len(raw) // 2] ^= 1
    preset.path("dataset.npz").write_bytes(bytes(raw))
    assert not _reuse_preset_dataset(task, sweep)


# ------------------------------------------------------------ the spec's size and its checks
def _write(tmp_path, text, name="big.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_grid_larger_than_the_limit_is_refused_at_once(tmp_path):
    import time

    from sfdqn.experiments.sweep_spec import SweepSpecError, load_spec

    values = ", ".join(str(0.1 * k) for k in range(1, 11))
    grid = "\n".join(f'"{f}" = [{values}]' for f in (
        "dqn.gamma", "dqn.lr", "dqn.adam_eps", "dqn.huber_delta", "dqn.adam_beta1"))  # fmt: skip
    path = _write(tmp_path, f'preset = "smoke"\nseeds = [0]\n[grid]\n{grid}\n')
    t0 = time.perf_counter()
    with pytest.raises(SweepSpecError, match=r"100,000 points \(10 x 10 x 10 x 10 x 10\)"):
        load_spec(path)
    assert time.perf_counter() - t0 < 5  # no point was checked
    with pytest.raises(SweepSpecError, match="more than 50"):
        load_spec(_write(tmp_path, 'preset = "smoke"\nseeds = [0]\n[grid]\n"dqn.gamma" = ['
                         + ", ".join(str(0.01 * k) for k in range(60)) + "]\n", "b.toml"),
                  max_points=50)  # fmt: skip


def test_a_bad_value_at_the_end_of_a_big_grid_fails_before_the_points_are_checked(tmp_path):
    from sfdqn.experiments import sweep_spec
    from sfdqn.experiments.sweep_spec import SweepSpecError, load_spec

    values = ", ".join(str(0.05 * k) for k in range(1, 20))
    text = f'preset = "smoke"\nseeds = [0]\n[grid]\n"dqn.lr" = [{values}]\n'
    text += f'"dqn.adam_eps" = [{values}]\n"dqn.gamma" = [0.1, 0.2, 0.3, 7.0]\n'
    calls = []
    real = sweep_spec.point_key
    sweep_spec.point_key = lambda cfg: calls.append(1) or real(cfg)
    try:
        with pytest.raises(SweepSpecError, match=r"grid: dqn\.gamma = 7\.0"):
            load_spec(_write(tmp_path, text))
    finally:
        sweep_spec.point_key = real
    assert calls == []  # refused by the value check, before any of the 1,444 points


def test_values_that_check_only_together_pass(tmp_path):
    from sfdqn.experiments.sweep_spec import load_spec

    # eval_every = 100 exceeds the smoke preset's M = 40 alone, not with num_steps = 300
    text = 'preset = "smoke"\nseeds = [0]\n[grid]\n"dqn.num_steps" = [300]\n'
    text += '"dqn.eval_every" = [10, 100]\n'
    spec = load_spec(_write(tmp_path, text))
    assert [c.dqn.eval_every for c in spec.configs] == [10, 100]


def test_overflow_and_nesting_are_one_line_errors_naming_the_field(tmp_path):
    from sfdqn.experiments.sweep_spec import SweepSpecError, load_spec

    huge = "9" * 400
    text = f'preset = "smoke"\nseeds = [0]\n[grid]\n"dqn.gamma" = [{huge}]\n'
    with pytest.raises(SweepSpecError, match=r"dqn\.gamma = 9{20,}\.\.\. \(400 characters\)"):
        load_spec(_write(tmp_path, text))
    deep = 'preset = "smoke"\nseeds = [0]\nx = ' + "[" * 5000 + "]" * 5000 + "\n"
    with pytest.raises(SweepSpecError, match="nested too deeply"):
        load_spec(_write(tmp_path, deep, "deep.toml"))
