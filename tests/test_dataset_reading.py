"""Chapter 4's dataset summary typed and read (sfdqn.experiments.dataset_reading), by hand."""

import pytest

from sfdqn.claims import ClaimRules
from sfdqn.experiments.dataset_reading import DatasetSummary, dataset_findings

DATASET = {
    "num_units": 12000,
    "num_episodes": 40,
    "collect_seconds": None,
    "action_counts": [100] * 9,
    "max_contact_rate": 120.0,
    "states_above_300": 0,
    "share_reward": 0.45,
    "train_units": 9600,
    "test_units": 2400,
    "val_units": 960,
}


def test_the_summary_writes_the_layout_it_reads():
    ds = DatasetSummary.from_json(DATASET)
    assert ds.to_json() == DATASET
    older = {k: v for k, v in DATASET.items() if k != "val_units"}
    assert DatasetSummary.from_json(older).to_json() == older


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("num_units", 12000.5, "'num_units' must be a whole number"),
        ("share_reward", "45 %", "'share_reward' must be a number"),
        ("action_counts", [[1, 2]], "'action_counts' must be a 1-D list"),
    ],
)
def test_from_json_names_the_bad_field(key, value, match):
    with pytest.raises(ValueError, match=match):
        DatasetSummary.from_json({**DATASET, key: value})
    with pytest.raises(ValueError, match="dataset: missing 'test_units'"):
        DatasetSummary.from_json({k: v for k, v in DATASET.items() if k != "test_units"})


def test_dataset_text():
    text = dataset_findings(DatasetSummary.from_json(DATASET), [0.2, 0.5, 0.3])
    assert "12,000 units in 40 episodes" in text
    assert "taken 1.00 times as often" in text
    assert "as even as the paper's Fig. 6 shows" in text
    assert "0 states lie above ContactRate 300 (the largest is 120)" in text
    assert "45 % of the units carry Eq. 2's reward" in text
    assert "20 % lie below the band, 50 % in it and 30 % above it" in text
    assert "D_train (9,600 units) gives 960 of them to D_val" in text
    uneven = dataset_findings(
        DatasetSummary.from_json({**DATASET, "action_counts": [100] * 8 + [200]}),
        rules=ClaimRules(),
    )
    assert "taken 2.00 times as often" in uneven
    assert f"allows at most {ClaimRules().even_ratio}" in uneven
    assert "Of D_test's distinct states" not in uneven
    with pytest.raises(ValueError, match="class_shares must hold 3"):
        dataset_findings(DatasetSummary.from_json(DATASET), [0.5, 0.5])
