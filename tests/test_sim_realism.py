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
