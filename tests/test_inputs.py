"""The network's input (sfdqn.inputs) and the input study (sfdqn.experiments.input_study)."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sfdqn.contact import contact_rate, subtract_background
from sfdqn.dataset import DatasetConfig
from sfdqn.env import SurfaceFollowEnv
from sfdqn.experiments.input_study import (
    episode_backgrounds,
    frame_episodes,
    input_study,
    real_inputs,
    stored_input_study,
    with_network_input,
)
from sfdqn.experiments.stages import get_dataset, get_split, run_key, validation_split
from sfdqn.experiments.store import Store
from sfdqn.inputs import INPUT_KINDS, network_input
from sfdqn.metrics import band_class
from sfdqn.presets import ReproduceConfig
from sfdqn.real_data import real_gelsight
from sfdqn.seeding import child_seed

SHAPE = (48, 64)


# ------------------------------------------------------------------ network_input
def hand_images():
    """Two images over a background of 100: the pixels below differ by 10, 11, 100, 0, 155."""
    images = np.full((2, *SHAPE), 100, dtype=np.uint8)
    images[0, 0, :5] = [90, 111, 0, 100, 255]
    images[1, 5, 7] = 250
    return images, np.full(SHAPE, 100, dtype=np.uint8)


def test_raw_is_the_image_itself():
    images, bg = hand_images()
    out = network_input(images, bg, "raw", 10)
    assert out.dtype == np.uint8
    assert out.shape == images.shape
    assert np.array_equal(out, images)
    out[0, 0, 0] = 7  # a copy: the caller's images stay as they were
    assert images[0, 0, 0] == 90


def test_difference_by_hand():
    images, bg = hand_images()
    out = network_input(images, bg, "difference", 10)
    assert out.dtype == np.uint8
    assert out.shape == images.shape
    assert out[0, 0, :5].tolist() == [10, 11, 100, 0, 155]
    assert out[1, 5, 7] == 150
    assert np.count_nonzero(out) == 5  # every other pixel equals the background
    assert np.array_equal(out, subtract_background(images, bg))


def test_mask_by_hand():
    """|I - B| > 10: 10 is not above the threshold, 11 is (Sec. III-A, Eq. 1's non-zero pixels)."""
    images, bg = hand_images()
    out = network_input(images, bg, "mask", 10)
    assert out.dtype == np.uint8
    assert out.shape == images.shape
    assert out[0, 0, :5].tolist() == [0, 255, 255, 0, 255]
    assert out[1, 5, 7] == 255
    assert np.count_nonzero(out) == 4
    # the mask holds exactly the pixels Eq. 1 counts
    rates = np.count_nonzero(out, axis=(1, 2)) / out[0].size * 1000.0
    assert np.array_equal(rates, contact_rate(images, bg))
    assert network_input(images, bg, "mask", 0)[0, 0, :5].tolist() == [255, 255, 255, 0, 255]


def test_one_image_and_one_background():
    images, bg = hand_images()
    for kind in INPUT_KINDS:
        single = network_input(images[0], bg, kind, 10)
        assert single.shape == SHAPE
        assert np.array_equal(single, network_input(images, bg, kind, 10)[0])


def test_a_background_per_image():
    images = np.zeros((3, *SHAPE), dtype=np.uint8)
    images[:, 0, 0] = [50, 50, 50]
    backgrounds = np.zeros((3, *SHAPE), dtype=np.uint8)
    backgrounds[:, 0, 0] = [50, 70, 20]
    backgrounds[2, 1, 1] = 12
    diff = network_input(images, backgrounds, "difference", 10)
    assert diff[:, 0, 0].tolist() == [0, 20, 30]
    assert diff[2, 1, 1] == 12
    assert diff[1, 1, 1] == 0
    mask = network_input(images, backgrounds, "mask", 15)
    assert mask[:, 0, 0].tolist() == [0, 255, 255]
    assert mask[2, 1, 1] == 0  # 12 is not above 15
    for i in range(3):  # each image against its own background, as subtract_background
        assert np.array_equal(diff[i], subtract_background(images[i], backgrounds[i]))
    assert np.array_equal(network_input(images, backgrounds, "raw", 10), images)


@pytest.mark.parametrize(
    ("images", "background", "kind", "threshold", "error", "match"),
    [
        (np.zeros((2, *SHAPE)), np.zeros(SHAPE, np.uint8), "raw", 10, TypeError, "uint8"),
        (np.zeros(SHAPE, np.uint8), np.zeros(SHAPE, np.int16), "mask", 10, TypeError, "uint8"),
        ([[0]], np.zeros(SHAPE, np.uint8), "raw", 10, TypeError, "numpy"),
        (np.zeros((2, 64, 48), np.uint8), np.zeros(SHAPE, np.uint8), "raw", 10, ValueError,
         "shape"),
        (np.zeros((2, 2, *SHAPE), np.uint8), np.zeros(SHAPE, np.uint8), "raw", 10, ValueError,
         "shape"),
        (np.zeros((3, *SHAPE), np.uint8), np.zeros((2, *SHAPE), np.uint8), "difference", 10,
         ValueError, "background"),
        (np.zeros(SHAPE, np.uint8), np.zeros((1, *SHAPE), np.uint8), "difference", 10,
         ValueError, "background"),
        (np.zeros((0, *SHAPE), np.uint8), np.zeros(SHAPE, np.uint8), "raw", 10, ValueError,
         "empty"),
        (np.zeros(SHAPE, np.uint8), np.zeros(SHAPE, np.uint8), "subtracted", 10, ValueError,
         "unknown network input"),
        (np.zeros(SHAPE, np.uint8), np.zeros(SHAPE, np.uint8), 1, 10, TypeError, "kind"),
        (np.zeros(SHAPE, np.uint8), np.zeros(SHAPE, np.uint8), "mask", 10.0, TypeError,
         "threshold"),
        (np.zeros(SHAPE, np.uint8), np.zeros(SHAPE, np.uint8), "mask", True, TypeError,
         "threshold"),
        (np.zeros(SHAPE, np.uint8), np.zeros(SHAPE, np.uint8), "mask", 255, ValueError,
         "threshold"),
        (np.zeros(SHAPE, np.uint8), np.zeros(SHAPE, np.uint8), "mask", -1, ValueError,
         "threshold"),
    ],
)  # fmt: skip
def test_bad_input_is_refused(images, background, kind, threshold, error, match):
    with pytest.raises(error, match=match):
        network_input(images, background, kind, threshold)


@settings(max_examples=60, deadline=None)
@given(
    images=arrays(np.uint8, st.sampled_from([(1, *SHAPE), (3, *SHAPE)])),
    per_image=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
    threshold=st.integers(0, 254),
)
def test_properties(images, per_image, seed, threshold):
    """|I - B| = |B - I|; the mask is 0/255 only and is exactly 255 * (|I - B| > threshold)."""
    rng = np.random.default_rng(seed)
    shape = images.shape if per_image else SHAPE
    background = rng.integers(0, 256, size=shape, dtype=np.uint8)
    diff = network_input(images, background, "difference", threshold)
    if per_image:
        swapped = network_input(background, images, "difference", threshold)
    else:  # one background: swap image by image
        swapped = np.stack(
            [network_input(background, im, "difference", threshold) for im in images]
        )
    assert np.array_equal(diff, swapped)
    exact = np.abs(images.astype(np.int64) - background.astype(np.int64))
    assert np.array_equal(diff, exact)
    mask = network_input(images, background, "mask", threshold)
    assert mask.dtype == np.uint8
    assert set(np.unique(mask).tolist()) <= {0, 255}
    assert np.array_equal(mask, (diff > threshold).astype(np.uint8) * 255)
    assert np.array_equal(network_input(images, background, "raw", threshold), images)


# ---------------------------------------------------------------- the backgrounds
SMOKE = replace(ReproduceConfig.smoke(), dataset=replace(DatasetConfig.smoke(), num_units=120))


@pytest.fixture(scope="module")
def smoke_store(tmp_path_factory):
    store = Store(tmp_path_factory.mktemp("inputs"))
    ds = get_dataset(SMOKE, store, progress=False, workers=1)
    return store, ds


def test_matched_set_reads_the_states_again_at_a_moved_threshold(smoke_store):
    """At the dataset's own filter Eq. 1 gives back the stored ContactRates; one grey level
    higher no state reads more contact, and the match follows the rates read there."""
    from sfdqn.experiments.real_frames import matched_set
    from sfdqn.experiments.real_frames.sets import pool_rates_at

    _, ds = smoke_store
    test = get_split(SMOKE, ds)[1]
    frames = np.unique(test.obs_index)
    contact = SMOKE.env.contact
    stored = test.contact_rates[frames].astype(np.float64)
    np.testing.assert_allclose(pool_rates_at(test, frames, contact), stored, atol=1e-4)
    higher = replace(contact, threshold=contact.threshold + 1)
    moved = pool_rates_at(test, frames, higher)
    assert np.all(moved <= stored + 1e-4)
    assert np.any(moved < stored - 1e-4)  # some pixel sits exactly one grey level above
    picked = [int(np.argmax(moved)), int(np.argmin(moved))]
    fs = matched_set(test, moved[picked], "simulated-real", contact=higher)
    np.testing.assert_allclose(fs.contact_rates, moved[picked])
    assert fs.rate_gap == 0.0
    np.testing.assert_allclose(
        matched_set(test, moved[picked]).contact_rates,
        stored[[int(np.argmin(np.abs(stored - t))) for t in moved[picked]]],
    )  # without contact: the stored rates, as before
    with pytest.raises(ValueError, match="no recorded backgrounds"):
        pool_rates_at(replace(test, backgrounds=None), frames, higher)
    with pytest.raises(TypeError, match="ContactConfig"):
        pool_rates_at(test, frames, 11)


def test_episode_backgrounds_are_the_ones_contact_rate_uses(smoke_store):
    _, ds = smoke_store
    backgrounds = episode_backgrounds(SMOKE, ds)
    assert backgrounds.dtype == np.uint8
    assert backgrounds.shape == (ds.num_episodes, *SHAPE)
    assert ds.num_episodes >= 2
    episode_of = frame_episodes(ds)
    for f in (0, ds.num_frames // 2, ds.num_frames - 1):  # Eq. 1 gives the stored ContactRate
        rate = contact_rate(ds.images[f], backgrounds[episode_of[f]], SMOKE.env.contact)
        assert np.float32(rate) == ds.contact_rates[f]
    # the first episode's background is that of the first reset of the collection's env
    env = SurfaceFollowEnv(SMOKE.env)
    env.reset(seed=child_seed(int(ds.meta["seed"]), "simulator"))
    assert np.array_equal(backgrounds[0], env.get_state().world.camera.background.image)
    env.close()
    # each episode has its own camera: another episode's background gives other ContactRates
    assert not np.array_equal(backgrounds[0], backgrounds[1])
    frames = np.flatnonzero(episode_of == 0)
    wrong = contact_rate(ds.images[frames], backgrounds[1], SMOKE.env.contact)
    assert not np.array_equal(np.float32(wrong), ds.contact_rates[frames])


def test_episode_backgrounds_refuse_another_dataset(smoke_store):
    _, ds = smoke_store
    rates = ds.contact_rates.copy()
    rates[3] += 1.0
    other = replace(ds, contact_rates=rates)
    with pytest.raises(RuntimeError, match="differs from the stored one"):
        episode_backgrounds(SMOKE, other)


def test_with_network_input_uses_each_frames_episode(smoke_store):
    _, ds = smoke_store
    backgrounds = episode_backgrounds(SMOKE, ds)
    threshold = SMOKE.env.contact.threshold
    train_ds, test_ds = get_split(SMOKE, ds)
    assert with_network_input(ds, backgrounds, "raw", threshold).checksum() == ds.checksum()
    for part in (ds, test_ds):
        diff = with_network_input(part, backgrounds, "difference", threshold)
        mask = with_network_input(part, backgrounds, "mask", threshold)
        episode_of = frame_episodes(part)
        for f in range(part.num_frames):
            want = subtract_background(part.images[f], backgrounds[episode_of[f]])
            assert np.array_equal(diff.images[f], want)
        # the mask's share of non-zero pixels is the stored ContactRate (Eq. 1)
        rates = np.count_nonzero(mask.images, axis=(1, 2)) / float(np.prod(SHAPE)) * 1000.0
        assert np.array_equal(rates.astype(np.float32), part.contact_rates)
        for name in ("joints", "contact_rates", "obs_index", "action", "reward", "episode"):
            assert np.array_equal(getattr(diff, name), getattr(part, name))
    # transforming the whole dataset and then splitting gives the split of the transformed parts
    kind_train, kind_test = get_split(SMOKE, with_network_input(ds, backgrounds, "mask", 10))
    assert kind_test.checksum() == with_network_input(test_ds, backgrounds, "mask", 10).checksum()
    assert np.array_equal(kind_train.obs_index, train_ds.obs_index)


# ----------------------------------------------------------------------- the study
def test_the_study_on_the_smoke_preset(smoke_store, tmp_path):
    store, ds = smoke_store
    from sfdqn.experiments.input_study.result import InputStudyResult

    typed = input_study(SMOKE, store, seeds=(0, 1), num_steps=20)
    assert isinstance(typed, InputStudyResult)
    assert typed.kinds == INPUT_KINDS
    first = typed.to_json()
    assert first["kinds"] == list(INPUT_KINDS)
    assert first["seeds"] == [0, 1]
    assert first["model"] == SMOKE.models[0]
    assert first["num_steps"] == 20
    assert set(first) >= {"runs", "summary", "real_frames", "backgrounds", "datasets", "cost"}
    assert first["real_frames"]["n"] == 48
    shifted = first["real_frames"]["threshold_class_counts"]
    assert set(shifted) == {"-1", "+1"}
    for shift, classes in shifted.items():  # the presses' classes at the moved threshold
        moved = replace(SMOKE.env.contact, threshold=SMOKE.env.contact.threshold + int(shift))
        rates = real_inputs(replace(SMOKE, env=replace(SMOKE.env, contact=moved))).rates
        assert (
            list(classes.values())
            == np.bincount(band_class(rates, SMOKE.env.reward), minlength=3).tolist()
        )
    assert first["backgrounds"]["episodes"] == ds.num_episodes
    for kind in INPUT_KINDS:
        assert [r["seed"] for r in first["runs"][kind]] == [0, 1]
        for run in first["runs"][kind]:
            for weights in ("final", "best"):
                assert 0.0 <= run[weights]["precision"] <= 1.0
                assert 0.0 <= run["real"][weights]["precision"] <= 1.0
                assert 0.0 <= run["real"][weights]["balanced_precision"] <= 1.0
                assert sum(run["real"][weights]["action_counts"]) == 48
                # each press's greedy action, and the scores with the threshold moved
                acts = run["real"][weights]["actions"]
                counted = np.bincount(acts, minlength=9).tolist()
                assert counted == run["real"][weights]["action_counts"]
                assert set(run["real"][weights]["thresholds"]) == {"-1", "+1"}
                for moved in run["real"][weights]["thresholds"].values():
                    assert 0.0 <= moved["balanced_precision"] <= 1.0
                    assert 0.0 <= moved["simulated_real"] <= 1.0  # the goal's other half
                edges = run["boundaries"][weights]  # the learned boundaries on D_test
                assert 0.0 <= edges["agreement"] <= 1.0
                for edge in (edges["lower"], edges["upper"]):
                    assert edge is None or np.isfinite(edge)
        for where, metrics in (
            ("sim", ("precision", "true_precision")),
            ("real", ("precision", "balanced_precision")),
        ):
            for weights in ("final", "best"):
                for metric in metrics:
                    iv = first["summary"][kind][where][weights][metric]
                    assert set(iv) == {"estimate", "low", "high", "n"}
                    assert iv["n"] == 2
                    assert iv["low"] <= iv["estimate"] <= iv["high"]
        for shift in ("-1", "+1"):
            iv = first["summary"][kind]["thresholds"][shift]["final"]["balanced_precision"]
            seeds = [r["real"]["final"]["thresholds"][shift] for r in first["runs"][kind]]
            assert iv["estimate"] == pytest.approx(
                np.mean([m["balanced_precision"] for m in seeds])
            )
        final = [r["final"]["precision"] for r in first["runs"][kind]]
        assert first["summary"][kind]["sim"]["final"]["precision"]["estimate"] == pytest.approx(
            np.mean(final)
        )
    assert store.path("inputs-seeds-0-1.json").is_file()  # not the default seeds: its own file
    assert store.read_json("inputs-seeds-0-1.json")["result"] == first  # what is stored
    assert not store.path("inputs.json").exists()
    # the inputs differ, so do the datasets the runs trained on; the raw runs are the book's
    assert len({first["datasets"][k]["train"] for k in INPUT_KINDS}) == len(INPUT_KINDS)
    train_ds, test_ds = get_split(SMOKE, ds)
    assert first["datasets"]["raw"]["test"] == test_ds.checksum()
    assert first["datasets"]["raw"]["val"] == validation_split(SMOKE, train_ds)[1].checksum()
    dqn = replace(SMOKE.dqn, num_steps=20, network=replace(SMOKE.dqn.network, model="shallow"))
    for run in first["runs"]["raw"]:
        assert run["training_key"] == run_key(SMOKE, dqn, run["seed"], train_ds, test_ds)

    # deterministic: the same numbers from scratch in another store, and from the cache
    again = input_study(SMOKE, Store(tmp_path / "again"), seeds=(0, 1), num_steps=20).to_json()
    assert {k: v for k, v in again.items() if k != "cost"} == {
        k: v for k, v in first.items() if k != "cost"
    }
    assert input_study(SMOKE, store, seeds=(0, 1), num_steps=20).to_json() == first
    # the book's reader: the stored result for the same question, None for another; no training
    stored = stored_input_study(SMOKE, store, seeds=(0, 1), num_steps=20)
    assert isinstance(stored, InputStudyResult)
    assert stored.to_json() == first
    # the typed result reads the stored JSON and writes it back unchanged
    assert InputStudyResult.from_json(first).to_json() == first
    assert stored_input_study(SMOKE, store, seeds=(0, 2), num_steps=20) is None
    assert stored_input_study(SMOKE, Store(tmp_path / "empty"), seeds=(0, 1), num_steps=20) is None
    # a different question is not answered from the cache
    other = input_study(SMOKE, store, kinds=("mask",), seeds=(0, 1), num_steps=20).to_json()
    assert other["kinds"] == ["mask"]
    assert other["runs"]["mask"] == first["runs"]["mask"]


def test_the_study_refuses_bad_arguments(smoke_store):
    store, _ = smoke_store
    with pytest.raises(ValueError, match="unknown network input"):
        input_study(SMOKE, store, kinds=("edges",), num_steps=20)
    with pytest.raises(TypeError, match="kinds"):
        input_study(SMOKE, store, kinds="raw", num_steps=20)
    with pytest.raises(ValueError, match="distinct"):
        input_study(SMOKE, store, seeds=(0, 0), num_steps=20)
    with pytest.raises(ValueError, match="num_steps"):
        input_study(SMOKE, store, num_steps=0)
    with pytest.raises(TypeError, match="ReproduceConfig"):
        input_study(object(), store)


def _study(raw, mask, real_mask):
    """A hand-built study result: final / best paper precision and real balanced precision."""

    def iv(x, half=0.01):
        return {"estimate": x, "low": x - half, "high": x + half, "n": 3}

    def kind(sim, real):
        return {
            "sim": {"final": {"precision": iv(sim), "true_precision": iv(0.9)},
                    "best": {"precision": iv(sim + 0.1), "true_precision": iv(0.9)}},
            "real": {"final": {"precision": iv(real), "balanced_precision": iv(real)},
                     "best": {"precision": iv(real), "balanced_precision": iv(real)}},
        }  # fmt: skip

    return {
        "kinds": ["raw", "mask"],
        "seeds": [0, 1, 2],
        "num_steps": 20_000,
        "summary": {"raw": kind(raw, 0.33), "mask": kind(mask, real_mask)},
    }


def test_the_chapter_reads_the_study_from_its_numbers():
    from sfdqn.experiments.input_study.reading import input_findings
    from sfdqn.experiments.input_study.result import InputStudyResult
    from sfdqn.experiments.why_reading import gap_answer

    typed = InputStudyResult.from_json

    text = input_findings(typed(_study(0.43, 0.80, 0.67)))
    assert "mask leads the final paper precision on D_test with 80 %; raw trails with 43 %" in text
    assert "The best weights (chosen on D_val) lie 10 points above the final ones." in text
    assert "accepts mask." in text  # 80 % [79 %, 81 %] lies in 80 % +- 5 %
    assert "The plain precision is led by" not in text  # mask leads both real scores
    assert "these are readings, not the goal's verdict" in text  # 3 seeds: chapter 12
    assert "asks for more seeds (chapter 12)." in text
    assert "accepts none of the inputs" in input_findings(typed(_study(0.43, 0.70, 0.85)))
    apart = input_findings(typed(_study(0.43, 0.70, 0.85)))
    assert (
        "mask leads the class-balanced precision (the mean of the per-class precisions) "
        "with 85 %; raw trails with 33 %. With 3 seeds" in apart
    )
    close = input_findings(typed(_study(0.43, 0.70, 0.34)))  # mask 34 % [33, 35] vs raw 33 %
    assert (
        "mask leads the class-balanced precision (the mean of the per-class precisions) with "
        "34 %, but its interval overlaps that of raw: a ranking of means, not a separation"
    ) in close
    three = _study(0.43, 0.70, 0.34)
    three["kinds"].append("disc")
    three["summary"]["disc"] = three["summary"]["mask"]
    assert "overlaps those of raw and disc: a ranking" in input_findings(typed(three))
    assert "has not run here" in input_findings(None)
    from hand_results import typed as typed_results

    results = typed_results({})
    assert "a large part of the gap" in gap_answer(results, None, typed(_study(0.43, 0.72, 0.6)))
    assert "not what holds the network back" in gap_answer(
        results, None, typed(_study(0.43, 0.45, 0.6))
    )
    assert "**Input.**" not in gap_answer(results, None, None)


def test_the_input_figure_draws_every_kind():
    import matplotlib

    matplotlib.use("Agg")
    from sfdqn.plotting.closed_loop import plot_input_study

    fig = plot_input_study(_study(0.43, 0.80, 0.67))
    ax = fig.axes[0]
    heights = sorted(round(b.get_height(), 2) for b in ax.patches)
    assert heights == sorted([0.43, 0.53, 0.33, 0.8, 0.9, 0.67])
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["raw", "mask"]


def test_the_image_only_study_has_its_own_network_and_file():
    from sfdqn.experiments.input_study import STUDY_FILE, study_dqn, study_file
    from sfdqn.experiments.input_study.reading import image_only_findings
    from sfdqn.experiments.input_study.result import InputStudyResult

    assert study_dqn(SMOKE).network.joint_units == SMOKE.dqn.network.joint_units
    assert study_dqn(SMOKE, image_only=True).network.joint_units == 0
    assert study_file() == STUDY_FILE
    assert study_file(True) != STUDY_FILE
    # other seeds get a file of their own, so a longer study keeps chapter 11's table
    assert study_file(seeds=(0, 1, 2)) == STUDY_FILE
    assert study_file(seeds=range(10)) == "inputs-seeds-0-9.json"
    assert study_file(True, seeds=(4, 2)) == "inputs-image-only-seeds-4-2.json"
    with pytest.raises(ValueError, match="empty"):
        study_file(seeds=())
    with_joints, without = _study(0.43, 0.72, 0.60), _study(0.43, 0.70, 0.75)
    typed = InputStudyResult.from_json
    text = image_only_findings(typed(with_joints), typed(without))
    # D_test / real presses, in points, without the joints minus with them
    assert "D_test / real presses (class-balanced): raw 0 / 0, mask -2 / +15." in text
    assert "not move the real presses' score the same way" in text  # raw 0, mask +15
    quiet = image_only_findings(typed(with_joints), typed(_study(0.43, 0.70, 0.62)))
    assert "the joints make no clear difference on the real presses" in quiet  # 0 and +2
    assert "accepts the image-only" not in text  # 70 % [69 %, 71 %] is outside 80 % +- 5 %
    assert "accepts the image-only mask." in image_only_findings(
        typed(with_joints), typed(_study(0.43, 0.76, 0.6))
    )
    both = _study(0.43, 0.72, 0.60)
    both["summary"]["raw"]["real"]["final"]["balanced_precision"]["estimate"] = 0.5
    mixed = {"raw": both["summary"]["raw"], "mask": without["summary"]["mask"]}
    helps = image_only_findings(typed(with_joints), typed(without | {"summary": mixed}))
    assert "dropping the joints helps" in helps
    assert image_only_findings(with_joints, None) == ""  # the chapter shows its box


def test_shifted_real_scores_follow_the_policys_threshold(smoke_store):
    """At the study's threshold, the benchmark's real row; moved, the presses' classes move."""
    import torch

    from sfdqn.experiments.input_study.study import shifted_real_scores
    from sfdqn.experiments.real_frames import (
        RealBenchmarkConfig,
        mean_joints,
        real_frame_benchmark,
        real_set,
    )
    from sfdqn.experiments.real_frames.sets import subsets_of
    from sfdqn.networks import QNetwork
    from sfdqn.policy import SFDQNPolicy

    _, ds = smoke_store
    split = get_split(SMOKE, ds)
    torch.manual_seed(0)
    network = replace(SMOKE.dqn.network, image_input="mask")
    net = QNetwork(network)
    contact = SMOKE.env.contact
    policy = SFDQNPolicy(net, contact_cfg=contact)
    bench = real_frame_benchmark(
        {"p": policy}, *split, cfg=RealBenchmarkConfig(contact=contact), reward_cfg=SMOKE.env.reward
    )
    row = bench.table[(bench.table["policy"] == "p") & (bench.table["set"] == "real")].iloc[0]
    joints, subsets = mean_joints(split[0]), subsets_of(split[1])
    frames = real_set(real_gelsight(), joints, contact)
    here = shifted_real_scores(policy, frames, subsets, SMOKE.env.reward)
    assert here.precision == pytest.approx(row["precision"])
    assert here.balanced_precision == pytest.approx(row["balanced_precision"])
    for shift in (-1, 1):
        moved = replace(contact, threshold=contact.threshold + shift)
        found = shifted_real_scores(
            SFDQNPolicy(net, contact_cfg=moved),
            real_set(real_gelsight(), joints, moved),
            subsets,
            SMOKE.env.reward,
        )
        rates = real_inputs(replace(SMOKE, env=replace(SMOKE.env, contact=moved))).rates
        classes = np.bincount(band_class(rates, SMOKE.env.reward), minlength=3)
        assert found.class_counts.tolist() == classes.tolist()
