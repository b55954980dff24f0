"""Chapter 6's study typed (sfdqn.experiments.learning_curves) and its readings, by hand."""

import json

import numpy as np
import pytest

from sfdqn.experiments.learning_curves import (
    CurveSummary,
    LearningCurvesResult,
    References,
    curve_table,
    learning_curve_findings,
    training_run_findings,
)

REFERENCES = {
    "random": 0.33,
    "behaviour": 0.41,
    "constant": 0.51,
    "random_true": 0.59,
    "behaviour_true": 0.7,
    "constant_true": 0.73,
    "oracle": 1.0,
    "oracle_paper": 1.0,
}


def curve_json(final=0.5, rising=False, k=40):
    """Three seeds at ``final`` +- 2 points, evaluated every 100 steps (flat or rising)."""
    steps = list(range(100, 100 * k + 1, 100))
    base = np.full(k, final)
    if rising:
        base = base - np.linspace(0.2, 0.0, k)
    seeds = [base + d for d in (-0.02, 0.0, 0.02)]
    return {
        "eval_steps": steps,
        "seeds": [0, 1, 2],
        "precision": [s.tolist() for s in seeds],
        "true_precision": [(s + 0.2).tolist() for s in seeds],
        "val_precision": [s.tolist() for s in seeds],
        "class_precision": [np.tile([0.2, 0.8, 0.1], (k, 1)).tolist() for _ in seeds],
        "best_step": [1000, 1000, 1000],
        "best_precision": [0.6, 0.62, 0.64],
        "best_true_precision": [0.8, 0.8, float("nan")],
        "seconds": [1.0, 1.0, 1.0],
    }


def results(final=0.5, rising=False):
    return {
        "references": dict(REFERENCES),
        "test_class_shares": [0.2, 0.5, 0.3],
        "learning_curves": {"shallow": curve_json(final, rising)},
    }


def test_the_typed_study_writes_the_layout_it_reads():
    r = results()
    typed = LearningCurvesResult.from_json(r)
    assert typed.curves["shallow"].precision.shape == (3, 40)
    assert typed.curves["shallow"].eval_steps.dtype == np.int64
    # the same JSON, value for value (NaN as NaN)
    assert json.dumps(typed.to_json(), sort_keys=True) == json.dumps(r, sort_keys=True)
    assert References.from_json(REFERENCES) == References(**REFERENCES)


def test_older_results_without_the_paper_oracle_or_the_shares():
    refs = {k: v for k, v in REFERENCES.items() if k != "oracle_paper"}
    typed = LearningCurvesResult.from_json({"references": refs, "learning_curves": {}})
    assert typed.references.oracle_paper == 1.0
    assert typed.class_shares is None
    assert "test_class_shares" not in typed.to_json()


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda r: r.pop("references"), "missing 'references'"),
        (lambda r: r["references"].update(random="a third"), "'random' must be a number"),
        (lambda r: r["references"].update(random=True), "'random' must be a number"),
        (
            lambda r: r["learning_curves"]["shallow"].update(precision=[[0.1, "x"]]),
            "learning curve 'shallow': 'precision' must be a 2-D list of numbers",
        ),
        (
            lambda r: r["learning_curves"]["shallow"].update(best_step=[1.5, 2, 3]),
            "'best_step' must hold whole numbers",
        ),
        (
            lambda r: r["learning_curves"]["shallow"].update(seeds=[0, 1]),
            "learning curve 'shallow': precision must have shape \\(2, 40\\)",
        ),
        (lambda r: r["learning_curves"]["shallow"].pop("seconds"), "missing 'seconds'"),
        (lambda r: r.update(test_class_shares=[0.5, 0.5]), "'test_class_shares' must hold 3"),
        (lambda r: r.update(schema=2), "schema 2"),
    ],
)
def test_from_json_names_the_bad_field(change, match):
    r = results()
    change(r)
    with pytest.raises(ValueError, match=match):
        LearningCurvesResult.from_json(r)


def test_a_curve_summary_checks_its_shapes():
    c = CurveSummary.from_json(curve_json())
    with pytest.raises(ValueError, match="class_precision must have shape"):
        CurveSummary(**{**vars(c), "class_precision": c.class_precision[..., :2]})


def test_learning_curve_text_reads_the_numbers():
    text = learning_curve_findings(LearningCurvesResult.from_json(results(0.5)))
    assert "**2-conv** (3 seeds): final paper precision 50 % [48 %, 52 %]" in text
    assert "indistinguishable from the best constant action's 51 %" in text
    assert "below the paper's 80 %" in text
    # (0.50 - 0.33) / (1 - 0.33) = 0.25
    assert "Corrected for chance (0 = random, 1 = every action proper) that is 0.25." in text
    assert "flat within the seeds' spread" in text
    assert "(last 10 minus the 10 before: +0 points [+0 points, +0 points])" in text
    assert "By band class: below 20 % (weight 20 %), in 80 % (weight 50 %)" in text
    assert "Weights chosen on D_val score 62 % [60 %, 64 %]" in text
    # best 62 % against a final of 50 %
    assert "more than the run ends with: the curve passes through a peak" in text
    high = learning_curve_findings(LearningCurvesResult.from_json(results(0.8)))
    assert "above the best constant action's" in high
    assert "indistinguishable from the paper's 80 %" in high
    assert "score 62 % [60 %, 64 %] on D_test, no more than the run ends with." in high
    rising = learning_curve_findings(LearningCurvesResult.from_json(results(0.5, rising=True)))
    assert "still rising" in rising
    assert "the protocol's M ends before learning does" in rising


def test_one_seed_prints_without_an_interval():
    r = results()
    c = r["learning_curves"]["shallow"]
    for key in ("precision", "true_precision", "val_precision", "class_precision"):
        c[key] = c[key][:1]
    for key in ("seeds", "best_step", "best_precision", "best_true_precision", "seconds"):
        c[key] = c[key][:1]
    text = learning_curve_findings(LearningCurvesResult.from_json(r))
    assert "final paper precision 48 % (1 seed, no interval)" in text
    assert "Over its last" not in text  # no trend over one seed


def test_training_run_text_reads_the_first_seed():
    text = training_run_findings(LearningCurvesResult.from_json(results(0.5)))
    assert "The 2-conv model's first seed ends at a paper precision of 48 %" in text
    assert "at step 1,000, scores 60 % on D_test" in text
    assert "the best constant action 51 %; the run ends at or below" in text
    assert "The curve has 40 evaluations, one every 100 timeSteps" in text
    with pytest.raises(ValueError, match="no learning curve of 'deep'"):
        training_run_findings(LearningCurvesResult.from_json(results()), "deep")


def test_a_summary_of_training_records():
    from types import SimpleNamespace

    def record(seed, best_step):
        curves = {
            "eval_steps": np.array([10, 20]),
            "precision": np.array([0.25, 0.5], dtype=np.float32),
            "true_precision": np.array([0.5, 0.75], dtype=np.float32),
            "val_precision": np.array([0.0, 1.0], dtype=np.float32),
            "class_precision": np.zeros((2, 3), dtype=np.float32),
        }
        meta = {"seed": seed, "best_step": best_step, "best_precision": 0.5}
        return SimpleNamespace(curves=curves, meta=meta | {"seconds_this_call": 2.0})

    c = CurveSummary.from_records([record(0, 20), record(1, 0)])
    js = c.to_json()
    assert js["seeds"] == [0, 1]
    assert js["precision"] == [[0.25, 0.5], [0.25, 0.5]]
    # the true precision at the step chosen on D_val; none chosen (step 0): NaN
    assert js["best_true_precision"][0] == 0.75
    assert np.isnan(js["best_true_precision"][1])
    assert js["seconds"] == [2.0, 2.0]
    with pytest.raises(ValueError, match="at least one training run"):
        CurveSummary.from_records([])


def test_the_curve_table_by_hand():
    from sfdqn.claims import ClaimRules

    typed = LearningCurvesResult.from_json(results(0.5, rising=True))
    table = curve_table({"2-conv": typed.curves["shallow"]}, typed.references, ClaimRules())
    col = table["2-conv"]
    # the last 10 evaluations of the rising curve: 0.5 - 0.2 (k/39) for k = 30..39, seeds +-0.02
    final = np.mean(0.5 - np.linspace(0.2, 0.0, 40)[-10:])
    assert col["final precision (last 10 evaluations)"].startswith(f"{final:.3f} [")
    assert col["best precision (chosen on D_val)"].startswith("0.620 [0.600, ")
    # 0.5 - 0.2 (39 - i) / 39 is within 0.02 of its maximum from i = 36 on: step 3,700
    assert col["peak step (mean curve)"] == 3700
    assert col["peak step per seed"] == [3700, 3700, 3700]
    assert col["true precision / true oracle"] == f"{final + 0.2:.0%}"
    assert col["seconds per run"] == "1"
    assert "stability (std after 5,000)" in table.index
