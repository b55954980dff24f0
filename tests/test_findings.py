"""The chapters' "what this shows", computed from a hand-built results dict."""

import numpy as np

from sfdqn.experiments import findings


def results(final_shallow=0.5, rising=False):
    k = 40
    steps = list(range(100, 100 * k + 1, 100))
    base = np.full(k, final_shallow)
    if rising:
        base = base - np.linspace(0.2, 0.0, k)
    seeds = [base + d for d in (-0.02, 0.0, 0.02)]
    curves = {
        "eval_steps": steps,
        "seeds": [0, 1, 2],
        "precision": [s.tolist() for s in seeds],
        "true_precision": [(s + 0.2).tolist() for s in seeds],
        "val_precision": [s.tolist() for s in seeds],
        "class_precision": [np.tile([0.2, 0.8, 0.1], (k, 1)).tolist() for _ in seeds],
        "best_step": [1000, 1000, 1000],
        "best_precision": [0.6, 0.62, 0.64],
        "best_true_precision": [0.8, 0.8, 0.8],
        "seconds": [1.0, 1.0, 1.0],
    }
    loop = []
    for surface in ("flat", "plank"):
        for world in (100, 101, 102):
            for name, share in (("random", 0.1), ("behaviour policy", 0.5), ("proportional", 0.96)):
                loop.append(
                    {
                        "controller": name,
                        "surface": surface,
                        "seed": world,
                        "policy_seed": None,
                        "share_in_band": share,
                        "contact_losses": 1.0,
                    }
                )
            for ps in (0, 1):
                loop.append(
                    {
                        "controller": "SFDQN (shallow)",
                        "surface": surface,
                        "seed": world,
                        "policy_seed": ps,
                        "share_in_band": 0.5 + 0.01 * (world - 101),
                        "contact_losses": 1.0,
                    }
                )
    return {
        "references": {
            "random": 0.33,
            "behaviour": 0.41,
            "constant": 0.51,
            "random_true": 0.59,
            "behaviour_true": 0.7,
            "constant_true": 0.73,
            "oracle": 1.0,
            "oracle_paper": 1.0,
        },
        "test_class_shares": [0.2, 0.5, 0.3],
        "dataset": {
            "num_units": 12000,
            "num_episodes": 40,
            "action_counts": [100] * 9,
            "max_contact_rate": 120.0,
            "states_above_300": 0,
            "share_reward": 0.45,
            "train_units": 9600,
            "test_units": 2400,
            "val_units": 960,
        },
        "learning_curves": {"shallow": curves},
        "closed_loop": loop,
        "speed_limit": {"vs_base_speed": {"SFDQN (shallow)": [0.5, 0.2]}},
    }


def test_learning_curve_text_reads_the_numbers():
    text = findings.learning_curve_findings(results(0.5))
    assert "final paper precision 50 %" in text
    assert "indistinguishable from the best constant action's 51 %" in text
    assert "below the paper's 80 %" in text
    assert "flat within the seeds' spread" in text
    assert "By band class: below 20 % (weight 20 %), in 80 % (weight 50 %)" in text
    assert "more than the run ends with" in text  # best 62 % against a final of 50 %
    high = findings.learning_curve_findings(results(0.8))
    assert "above the best constant action's" in high
    assert "indistinguishable from the paper's 80 %" in high
    assert "still rising" in findings.learning_curve_findings(results(0.5, rising=True))


def test_closed_loop_text_is_paired_and_honest():
    text = findings.closed_loop_findings(results())
    assert "On the flat board they trained on, SFDQN (shallow) (2 policy seeds)" in text
    assert "proportional 96 % (difference -46 points [-47, -45])" in text
    assert "does no better than the behaviour policy" in text
    assert "does better still" in text


def test_dataset_text():
    text = findings.dataset_findings(results())
    assert "12,000 units in 40 episodes" in text
    assert "as even as the paper's Fig. 6 shows" in text
    assert "0 states lie above ContactRate 300" in text


def _tabular_results(fitted: float, seeds_final: list[float]) -> dict:
    row = {"bin_width": 2.0, "true_precision": 0.98, "class_precision": [1.0, 0.67, 0.96]}
    return {
        "learning_curves": {"shallow": {"precision": [[x] * 10 for x in seeds_final]}},
        "tabular": {
            "gamma": 0.9,
            "rows": [
                {**row, "learner": "fitted Q iteration (the units)", "precision": fitted},
                {**row, "learner": "Q iteration on the probes (every action)", "precision": 0.83},
                {
                    **row,
                    "learner": "fitted Q iteration (the units)",
                    "bin_width": 4.0,
                    "precision": 0.1,
                },
            ],
        },
    }


def test_tabular_lines_need_the_network():
    assert findings._tabular_lines({"learning_curves": {}}) == []


def test_learner_findings_by_hand():
    import pandas as pd

    summary = pd.DataFrame(
        {
            "dqn.cql_alpha": [0.0, 1.0, 0.0, 1.0],
            "dqn.update": ["per_unit", "per_unit", "minibatch", "minibatch"],
            "final_precision": [0.48, 0.53, 0.41, 0.60],
            "final_precision low": [0.44, 0.48, 0.39, 0.57],
            "final_precision high": [0.52, 0.57, 0.43, 0.63],
            "final_true_precision": [0.7, 0.75, 0.65, 0.81],
            "best_precision": [0.6, 0.62, 0.5, 0.68],
        }
    )
    text = findings.learner_findings(summary)
    assert "per unit updates: CQL (alpha 1) ends at 53 % [48 %, 57 %]" in text
    assert "CQL is not clearly different from DQN" in text
    assert "minibatch updates: CQL (alpha 1) ends at 60 % [57 %, 63 %] (true 81 %)" in text
    assert "CQL is clearly above DQN; its best evaluation (chosen on D_val) 68 %" in text
    assert "has not run" in findings.learner_findings(None)
