"""Closed-loop metrics on hand-built traces."""

import numpy as np
import pytest

from sfdqn.evaluate import closed_loop_metrics


def test_hand_built_trace():
    #        lost  band  band  over  lost  lost  band
    trace = [0.0, 25.0, 40.0, 60.0, 1.0, 0.0, 30.0]
    unsafe = np.array([False, False, False, True, False, False, False])
    m = closed_loop_metrics(trace, unsafe)
    assert m.steps == 7
    assert m.share_in_band == pytest.approx(3 / 7)
    # |cr - 30|: 30, 5, 10, 30, 29, 30, 0 -> 134 / 7
    assert m.mean_abs_error == pytest.approx(134 / 7)
    assert m.contact_losses == 2  # starts off the surface, then leaves it once more
    assert m.share_no_contact == pytest.approx(3 / 7)
    assert m.unsafe_contacts == 1
    assert m.max_contact_rate == 60.0


def test_perfect_run():
    m = closed_loop_metrics(np.full(10, 30.0))
    assert m.share_in_band == 1.0
    assert m.mean_abs_error == 0.0
    assert m.contact_losses == 0
    assert m.unsafe_contacts == 0


@pytest.mark.parametrize("bad", [[], [[1.0]], [np.nan], [-1.0], [1001.0]])
def test_bad_trace(bad):
    with pytest.raises(ValueError, match="contact_rates"):
        closed_loop_metrics(bad)


def test_bad_unsafe():
    with pytest.raises(ValueError, match="unsafe"):
        closed_loop_metrics([1.0, 2.0], [0, 1])
