"""Chapter 8's reading of the learner sweep (sfdqn.experiments.ablations), by hand."""

import pandas as pd

from sfdqn.experiments.ablations import learner_findings


def test_learner_findings_by_hand():
    summary = pd.DataFrame(
        {
            "dqn.cql_alpha": [0.0, 1.0, 0.0, 1.0],
            "dqn.update": ["per_unit", "per_unit", "minibatch", "minibatch"],
            "seeds": [3, 1, 3, 3],
            "final_precision": [0.48, 0.53, 0.41, 0.60],
            "final_precision low": [0.44, float("nan"), 0.39, 0.57],
            "final_precision high": [0.52, float("nan"), 0.43, 0.63],
            "final_true_precision": [0.7, 0.75, 0.65, 0.81],
            "best_precision": [0.6, 0.62, 0.5, 0.68],
        }
    )
    text = learner_findings(summary)
    assert "per unit updates: CQL (alpha 1) ends at 53 % (1 seed, no interval)" in text
    assert "DQN at 48 % [44 %, 52 %] (true 70 %)" in text
    assert "CQL is not clearly different from DQN" in text
    assert "minibatch updates: CQL (alpha 1) ends at 60 % [57 %, 63 %] (true 81 %)" in text
    assert "CQL is clearly above DQN; its best evaluation (chosen on D_val) 68 %" in text
    assert text.index("minibatch") < text.index("per unit")  # the readings in sorted order
    summary.loc[3, ["final_precision low", "final_precision high"]] = [0.30, 0.35]
    assert "CQL is clearly below DQN" in learner_findings(summary)
    assert "has not run" in learner_findings(None)
    assert "no DQN point" in learner_findings(summary[summary["dqn.cql_alpha"] > 0])
