import numpy as np
import pytest

from sfdqn.experiments import realism


@pytest.fixture(scope="module")
def report():
    return realism.compare_presses(realism.RealismConfig.smoke())


def test_simulated_presses_match_the_real_contact_rate(report):
    assert report.index.size == 12
    assert abs(report.sim_contact_rate.mean() - report.real_contact_rate.mean()) < 5.0
    assert np.all((report.sim_contact_rate > 10) & (report.sim_contact_rate < 60))


def test_simulation_beats_no_simulation(report):
    assert report.pixel_error.mean() < 0.5 * report.baseline_error.mean()
    assert np.all(report.depth > 0)


@pytest.mark.slow
def test_fitted_values_are_the_configured_ones():
    from sfdqn.sim.gelsight import GelSightConfig

    cfg = realism.RealismConfig.smoke()
    best, _ = realism.fit_ball_radius(cfg)
    assert best == realism.RealismConfig().ball_radius
    gain = realism.fit_response_gain(cfg)
    assert gain == pytest.approx(GelSightConfig().response_gain, abs=0.2)


def test_held_out_gain_splits_the_presses_and_fits_on_one_half():
    cfg = realism.RealismConfig.smoke()
    out = realism.held_out_gain(cfg, rng=np.random.default_rng(3))
    fit, held = out["fit"], out["held_out"]
    assert sorted(fit["index"] + held["index"]) == list(range(0, 48, cfg.press_stride))
    assert not set(fit["index"]) & set(held["index"])
    assert len(fit["index"]) == len(held["index"]) == 6
    # the gain matches the fitting half's mean ContactRate (bisection to the bracket's precision)
    assert abs(np.mean(fit["sim"]) - np.mean(fit["real"])) < 2.0
    assert held["mean_abs_error"] >= 0
    assert held["mean_error"] == pytest.approx(np.mean(np.subtract(held["sim"], held["real"])))
    same = realism.held_out_gain(cfg, rng=np.random.default_rng(3))
    assert same == out  # seeded: the same split and fit
    with pytest.raises(TypeError, match="rng must be a numpy Generator"):
        realism.held_out_gain(cfg, rng=3)


def test_a_gain_half_by_hand():
    rep = realism.RealismReport(
        index=np.array([0, 4, 8]),
        radius=np.ones(3),
        depth=np.ones(3),
        real_contact_rate=np.array([1.0, 2.0, 3.0]),
        sim_contact_rate=np.array([2.0, 1.0, 4.0]),
        pixel_error=np.zeros(3),
        baseline_error=np.zeros(3),
    )
    half = realism.GainHalf.of(rep)
    assert half.mean_abs_error == pytest.approx(1.0)  # |1| + |-1| + |1| over 3
    assert half.mean_error == pytest.approx(1 / 3)
    # cov 2 over sqrt(var 2 x var 42/9): 3 / sqrt(21)
    assert half.correlation == pytest.approx(3 / np.sqrt(21))
    held = realism.HeldOutGain(1.5, {"fit": half, "held_out": half}).to_json()
    assert list(held) == ["gain", "fit", "held_out"]
    assert held["fit"]["index"] == [0, 4, 8]
    assert held["fit"]["sim"] == [2.0, 1.0, 4.0]


def test_the_summary_row_by_hand():
    rep = realism.RealismReport(
        index=np.array([0, 4, 8]),
        radius=np.ones(3),
        depth=np.ones(3),
        real_contact_rate=np.array([1.0, 2.0, 3.0]),
        sim_contact_rate=np.array([2.0, 1.0, 4.0]),
        pixel_error=np.array([1.0, 2.0, 6.0]),
        baseline_error=np.array([3.0, 3.0, 6.0]),
    )
    row = rep.summary_row()
    assert row["per-pixel error in contact, sim"] == pytest.approx(3.0)
    assert row["same, no-contact frame"] == pytest.approx(4.0)
    assert row["ContactRate real (mean)"] == pytest.approx(2.0)
    assert row["ContactRate sim (mean)"] == pytest.approx(7 / 3)
    assert row["mean |sim - real| ContactRate"] == pytest.approx(1.0)
    assert row["correlation"] == pytest.approx(3 / np.sqrt(21))


def test_a_surface_contact_is_found_at_the_real_press_rate():
    from sfdqn.experiments.realism import surface_contact_at
    from sfdqn.plotting.world import plot_press_vs_surface

    found = surface_contact_at(30.0, "plank", seed=0, tolerance=0.5)
    assert abs(found.contact_rate - 30.0) <= 0.5
    assert 0.0 < found.penetration < 1.2
    assert found.frame.shape == (480, 640, 3)
    again = surface_contact_at(30.0, "plank", seed=0, tolerance=0.5)
    assert again.penetration == found.penetration  # deterministic
    assert np.array_equal(again.frame, found.frame)
    deeper = surface_contact_at(40.0, "plank", seed=0)
    assert deeper.penetration > found.penetration  # ContactRate rises with the press
    with pytest.raises(ValueError, match="target must be a positive ContactRate"):
        surface_contact_at(0.0)
    with pytest.raises(ValueError, match=r"reaches ContactRate .* below the target 1000.0"):
        surface_contact_at(1000.0)
    fig = plot_press_vs_surface([found.frame], [found.frame], [found.frame], [(30.0, 29.0, 30.1)])
    assert [ax.get_title() for ax in fig.axes] == [
        "real ball press, CR 30.0",
        "simulated ball press, CR 29.0",
        "simulated plank, CR 30.1",
    ]
    with pytest.raises(ValueError, match="need as many ball and surface frames"):
        plot_press_vs_surface([found.frame], [], [found.frame], [(1.0, 1.0, 1.0)])
