"""The input study's readers, on hand-built studies."""

import numpy as np

from sfdqn.experiments.input_study.reading import contact_location_findings, sensor_findings
from sfdqn.experiments.input_study.result import InputStudyResult

typed = InputStudyResult.from_json


def _study(real_balanced: float, sim: float) -> dict:
    iv = {
        "estimate": real_balanced,
        "low": real_balanced - 0.05,
        "high": real_balanced + 0.05,
        "n": 3,
    }
    s = {"estimate": sim, "low": sim - 0.02, "high": sim + 0.02, "n": 3}
    summary = {
        "sim": {"final": {"precision": s, "true_precision": s}, "best": {"precision": s}},
        "real": {"final": {"precision": iv, "balanced_precision": iv}},
    }
    return {"kinds": ["mask"], "seeds": [0, 1, 2], "summary": {"mask": summary}}


def test_sensor_findings_by_hand():
    text = sensor_findings(typed(_study(0.67, 0.72)), typed(_study(0.84, 0.70)))
    assert "D_test / real presses (class-balanced): mask -2 / +17." in text  # 0.70-0.72, 0.84-0.67
    assert (
        "the thresholded mask: 84 % [79 %, 89 %], at or above the goal's 80 % (3 seeds: a "
        "reading, not the goal's verdict"
    ) in text
    assert "which chapter 12 gives for the preset's sensor" in text
    short = sensor_findings(typed(_study(0.67, 0.72)), typed(_study(0.70, 0.70)))
    assert "10 points short of the goal's 80 %" in short
    assert sensor_findings(typed(_study(0.67, 0.72)), None) == ""  # the chapter shows its box


def test_contact_location_findings_by_hand():
    real = np.array([[30.0, 10.0], [15.0, 30.0], [20.0, 25.0]])
    sim = np.array([[10.0, 22.0], [24.0, 37.0]])
    text = contact_location_findings(real, sim)
    assert "the 3 real presses at rows 15-30, columns 10-30" in text
    assert "the 2 simulated states near the band at rows 10-24, columns 22-37" in text
    assert "1 of the 3 real presses lie outside the simulated range" in text
    assert "No contact" in contact_location_findings(real[:0], sim)


def test_input_table_by_hand():
    from sfdqn.experiments.input_study.reading import input_table

    study = typed(_study(0.67, 0.72))
    rows = input_table(study, None, typed(_study(0.84, 0.70)))
    assert [r["input"] for r in rows] == ["mask", "mask, randomised sensor"]
    assert rows[0]["final precision"] == "0.72 [0.70, 0.74]"
    assert rows[1]["real presses: class-balanced"] == "0.84 [0.79, 0.89]"
    assert rows[0]["semi-real: class-balanced"] == "–"  # a study without the matched sets


def test_input_result_reads_and_writes_its_json():
    import pytest

    from hand_results import run_json

    run = run_json({"seed": 0, "real": {"final": {"balanced_precision": 0.6, "sets": {}}}})
    d = _study(0.67, 0.72) | {"num_steps": 800, "runs": {"mask": [run]}, "method": {}}
    r = typed(d)
    assert r.to_json() == d
    assert r.estimate("mask", "real", "final", "balanced_precision") == 0.67
    assert r.score("mask", "sim", "best", "precision").n == 3
    assert r.runs["mask"][0].seed == 0
    assert r.runs["mask"][0].scores("final").balanced_precision == 0.6
    with pytest.raises(ValueError, match="holds no real-frame scores of its best weights"):
        r.runs["mask"][0].scores("best")
    with pytest.raises(ValueError, match=r"holds no simulated-real\.balanced_precision"):
        r.runs["mask"][0].scores("final").on("simulated-real")
    with pytest.raises(ValueError, match=r"inputs.runs.mask\[0\].final is missing"):
        typed(d | {"runs": {"mask": [{"seed": 0}]}})
    broken = run_json({"real": {"final": {"precision": 0.5, "balanced_precision": "high"}}})
    with pytest.raises(ValueError, match=r"inputs.runs.mask\[0\].real.final.balanced_precision"):
        typed(d | {"runs": {"mask": [broken]}})
    with pytest.raises(ValueError, match=r"no sets\.final\.precision"):
        r.score("mask", "sets", "final", "precision")
    bad = _study(0.67, 0.72)
    bad["summary"]["mask"]["real"]["final"]["precision"]["n"] = "three"
    with pytest.raises(ValueError, match=r"inputs.summary.mask.real.final.precision.n"):
        typed(bad)
    with pytest.raises(ValueError, match="lacks the inputs"):
        typed(bad | {"kinds": ["mask", "raw"]})
    with pytest.raises(TypeError, match="InputStudyResult"):
        sensor_findings(d, d)


def test_the_short_answers_read_what_has_run(monkeypatch):
    from hand_results import input_result
    from sfdqn.experiments.input_study import edges, reading

    none = reading.input_answer(None)
    assert none.startswith("- The input study runs in the full book")
    assert "has not run" not in none  # the book's checks refuse that phrase
    assert reading.goal_answer(None).startswith("- The ten-seed runs this chapter judges run")

    def iv(x, half=0.02):
        return {"estimate": x, "low": x - half, "high": x + half, "n": 3}

    def kind(sim, real):
        scores = {"precision": iv(sim), "true_precision": iv(0.9)}
        balanced = {"precision": iv(real), "balanced_precision": iv(real)}
        return {"sim": {"final": scores}, "real": {"final": balanced}}

    study = input_result(
        {
            "kinds": ["mask", "disc"],
            "seeds": [0, 1, 2],
            "summary": {"mask": kind(0.70, 0.65), "disc": kind(0.76, 0.66)},
        }
    )
    text = reading.input_answer(study)
    assert text == (
        "- **The input study** (3 seeds an input): in simulation the highest final precision on "
        "D_test comes with the mask's area drawn as a disc (76 % [74 %, 78 %]); on the real "
        "presses the highest class-balanced precision comes with the mask's area drawn as a "
        "disc (66 % [64 %, 68 %]), but its interval overlaps that of mask: a ranking of means, "
        "not a separation. Readings, not the goal's verdict (chapter 12)."
    )
    monkeypatch.setattr(
        edges, "threshold_findings", lambda study, t, brief: f"moved at {t} {brief}"
    )
    assert reading.input_answer(study, threshold=10) == text + "\n- moved at 10 True"
    import types

    def ref(plain, balanced):
        return types.SimpleNamespace(precision=plain, balanced_precision=balanced)

    refs = {
        "contact-rate-rule": ref(1, 1),
        "best-constant": ref(0.83, 1 / 3),
        "random": ref(0.3, 0.3),
    }
    assert reading.input_answer(study, references=refs) == text + (
        "\n- **Against the references** on the same presses (plain / class-balanced precision): "
        "the ContactRate rule 1.00 / 1.00 (by construction: the label is that ContactRate), the "
        "best constant action 0.83 / 0.33, random 0.30 / 0.30; the inputs' plain precision is "
        "in the table of the first section."
    )

    def run(real, seed, shifted=None):
        scores = {
            "balanced_precision": real,
            "sets": {"simulated-real": {"balanced_precision": real}},
        }
        if shifted is not None:
            scores["thresholds"] = {
                k: {"precision": 0.5, "balanced_precision": v} for k, v in shifted.items()
            }
        return {"seed": seed, "real": {"final": scores}}

    longer = input_result({"kinds": ["disc"], "runs": {"disc": [run(0.9, i) for i in range(5)]}})
    assert reading.goal_answer(longer) == (
        "- **The goal** (its rule written first, final weights): disc, the default input: met "
        "(class-balanced 0.90 [0.90, 0.90] over 5 seeds)."
    )
    moved = input_result(
        {
            "kinds": ["disc"],
            "runs": {"disc": [run(0.9, i, {"-1": 0.7, "+1": 0.95}) for i in range(5)]},
        }
    )
    assert reading.goal_answer(moved).endswith(
        "\n- For the default input (disc): with the threshold filter moved by -1 and +1 grey "
        "level its mean is 0.70 and 0.95 (0.90 at the chosen threshold), across the goal's "
        "0.8: the verdict rests on the threshold chapter 1 chose."
    )


def test_learned_boundaries_are_read_against_the_band():
    import pytest

    from hand_results import input_result, run_json
    from sfdqn.experiments.input_study.edges import (
        boundary_findings,
        boundary_intervals,
        boundary_table,
    )

    def run(lower, upper, seed=0):
        r = run_json({"seed": seed, "real": {"final": {"balanced_precision": 0.5, "sets": {}}}})
        r["boundaries"]["final"] = {"lower": lower, "upper": upper, "agreement": 0.9}
        return r

    study = input_result(
        {
            "kinds": ["mask", "disc"],
            "runs": {
                "mask": [run(25.0, 38.0), run(27.0, 39.0), run(26.0, None)],
                "disc": [run(19.0, 41.0), run(None, 40.5)],
            },
        }
    )
    lower, upper, no_lower, no_upper = boundary_intervals(study, "mask")
    assert lower.estimate == pytest.approx(26.0)
    assert upper.estimate == pytest.approx(38.5)
    assert (no_lower, no_upper) == (0, 1)
    presses = [16, 22, 24, 26, 30, 39, 41, 42]
    rows = {r["input"]: r for r in boundary_table(study, real_rates=presses)}
    assert rows["mask (3 seeds)"] == {
        "input": "mask (3 seeds)",
        "increase below": "26.0 [25.0, 27.0] (25.0, 27.0, 26.0)",
        "against 20": "above; 2 presses between",  # 22 and 24
        "decrease above": "38.5 [38.0, 39.0] (38.0, 39.0); 1 seed never",
        "against 40": "below; 1 press between",  # 39
        "greedy classes reproduced": "90 %",
    }
    disc = rows["disc (2 seeds)"]
    assert disc["increase below"] == "19.0 (1 seed, no interval); 1 seed never"
    assert disc["against 20"] == "below; 0 presses between"  # none in 19-20; 16 lies below
    assert disc["decrease above"] == "40.8 [40.5, 41.0] (41.0, 40.5)"
    assert disc["against 40"] == "above; 0 presses between"
    text = boundary_findings(study, real_rates=presses)
    assert text.startswith("Learned boundaries on D_test, against the band [20, 40]: ")
    assert (
        "the lower boundary lies above 20 for mask; below 20 for disc; the upper boundary lies "
        "below 40 for mask; above 40 for disc."
    ) in text
    assert "is mask's lower one: 2 of the 8 lie between it and its edge." in text
    on_edge = input_result(
        {"kinds": ["mask"], "runs": {"mask": [run(19.0, 40.0), run(21.0, 40.0)]}}
    )
    assert boundary_table(on_edge)[0]["against 20"] == "holds it"  # no presses given
    assert "lies on 20 (its interval holds it) for every input" in boundary_findings(on_edge)
    assert "misreads" not in boundary_findings(on_edge)  # no presses given
    never = input_result({"kinds": ["mask"], "runs": {"mask": [run(None, None)] * 2}})
    assert boundary_table(never)[0]["increase below"] == "never (no seed's policy increases)"
    assert "lies nowhere (no seed's policy reaches it) for every input" in boundary_findings(never)
    assert boundary_table(None) == []
    assert boundary_findings(None) == ""
    with pytest.raises(TypeError, match="InputStudyResult"):
        boundary_findings({"kinds": []})
    with pytest.raises(TypeError, match="InputStudyResult"):
        boundary_table({"kinds": []})
    with pytest.raises(ValueError, match="no learned boundaries of 'raw'"):
        boundary_intervals(study, "raw")


def _shifted_run(seed, at, below, above, actions=()):
    from hand_results import run_json

    real = {
        "balanced_precision": at,
        "precision": at - 0.3,
        "sets": {},
        "actions": list(actions),
        "thresholds": {
            "-1": {"precision": below - 0.3, "balanced_precision": below},
            "+1": {"precision": above - 0.3, "balanced_precision": above},
        },
    }
    return run_json({"seed": seed, "real": {"final": real}})


def test_threshold_findings_by_hand():
    import pytest

    from hand_results import input_result
    from sfdqn.experiments.input_study.edges import threshold_findings, threshold_table

    def two_inputs(lower, higher, mask, disc):
        """Mask and disc, two seeds each ((at, below, above) per seed), presses' classes."""
        return input_result(
            {
                "kinds": ["mask", "disc"],
                "real_frames": {
                    "class_counts": {"below": 3, "in": 40, "above": 5},
                    "threshold_class_counts": {
                        "-1": dict(zip(("below", "in", "above"), lower, strict=True)),
                        "+1": dict(zip(("below", "in", "above"), higher, strict=True)),
                    },
                },
                "runs": {
                    "mask": [_shifted_run(i, *m) for i, m in enumerate(mask)],
                    "disc": [_shifted_run(i, *d) for i, d in enumerate(disc)],
                },
            }
        )

    study = two_inputs(
        (2, 40, 6), (4, 40, 4), [(0.6, 0.5, 0.7)] * 2, [(0.8, 0.9, 0.4), (0.8, 0.7, 0.6)]
    )
    rows = threshold_table(study, 13)
    assert rows[0] == {
        "input": "mask",
        "class-balanced at 12": "0.500 [0.500, 0.500] (seeds 0.500, 0.500)",
        "class-balanced at 13": "0.600 [0.600, 0.600] (seeds 0.600, 0.600)",
        "class-balanced at 14": "0.700 [0.700, 0.700] (seeds 0.700, 0.700)",
        "plain precision at 12 / 13 / 14": "0.200 / 0.300 / 0.400",
        "largest move of one seed": "0.100",
    }
    assert rows[1]["class-balanced at 12"] == "0.800 [0.700, 0.900] (seeds 0.900, 0.700)"
    assert rows[1]["largest move of one seed"] == "0.400"  # disc, seed 0 at 14
    text = threshold_findings(study, 13)
    assert (
        "(at 12, 2/40/6 (1 or more presses in another class); at 13, 3/40/5; at 14, 4/40/4 (1 or "
        "more presses in another class)): a press's class, so its right actions, moves with "
        "the threshold, while the ContactRate rule scores 1.00 at every level by construction."
    ) in text
    assert "the band holds" not in text  # the band keeps its 40 presses at every level
    assert "by up to 0.400 (disc), and the inputs' order by mean changes with the level (" in text
    assert "at 13: disc > mask; at 14: mask > disc)." in text
    assert "\n\nOne grey level" in text  # a paragraph of its own
    assert threshold_findings(study, 13, brief=True) == text.split("\n\n")[-1]
    # a class that empties or holds one press, and a band that loses presses, are said
    emptied = two_inputs(
        (1, 20, 27),
        (4, 44, 0),
        [(0.6, 0.5, 0.7), (0.7, 0.5, 0.7)],
        [(0.65, 0.9, 0.8), (0.75, 0.7, 0.9)],
    )
    text = threshold_findings(emptied, 13)
    assert "at 12, 1/20/27 (22 or more presses in another class)" in text
    assert "by construction; at 12 the band holds 20 of the 48 presses, against 40 at 13." in text
    assert (
        "At 12 one press alone lies below the band and weighs as much as its whole class; at 14 "
        "no press lies above the band, so the class-balanced precision there is the mean of "
        "fewer classes."
    ) in text
    assert (
        "the inputs' means keep their order at the 3 levels; at 13 the intervals of neighbours "
        "in that order overlap (disc and mask): a ranking of means, not a separation."
    ) in text
    many = input_result(
        {"kinds": ["disc"], "runs": {"disc": [_shifted_run(i, 0.8, 0.7, 0.9) for i in range(6)]}}
    )
    assert threshold_table(many, 10)[0]["class-balanced at 9"] == "0.700 [0.700, 0.700]"
    assert "and it is the only input studied." in threshold_findings(many, 10)
    same = input_result(
        {
            "kinds": ["mask", "disc"],
            "runs": {
                "mask": [_shifted_run(0, 0.6, 0.5, 0.5)],
                "disc": [_shifted_run(0, 0.8, 0.8, 0.9)],
            },
        }
    )
    text = threshold_findings(same, 13)
    assert "the inputs' means keep their order at the 3 levels." in text  # one seed: no interval
    assert "below/in/above" not in text  # no class counts stored
    assert threshold_findings(None, 13) == ""
    assert threshold_table(None, 13) == []
    bare_run = _shifted_run(0, 0.6, 0.5, 0.5)
    bare_run["real"]["final"]["thresholds"] = {}
    bare = input_result({"kinds": ["mask"], "runs": {"mask": [bare_run]}})
    assert threshold_findings(bare, 13) == ""
    assert threshold_table(bare, 13) == []
    with pytest.raises(TypeError, match="InputStudyResult"):
        threshold_findings({"kinds": []}, 13)
    with pytest.raises(TypeError, match="threshold"):
        threshold_table(study, 13.0)


def test_learned_boundaries_figure_marks_every_press(monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import pytest

    from hand_results import input_result
    from sfdqn.actions import ActionSubsets
    from sfdqn.plotting.closed_loop import plot_learned_boundaries

    subsets = ActionSubsets(increase=(0, 1), decrease=(7, 8), unchanged=(2, 3, 4, 5, 6))
    rates = np.array([15.0, 25.0, 35.0, 45.0])
    study = input_result(
        {"kinds": ["disc"], "runs": {"disc": [_shifted_run(0, 0.8, 0.8, 0.8, (0, 4, 8, 8))]}}
    )
    fig = plot_learned_boundaries(study, rates, subsets)
    ax = fig.axes[0]
    offsets = [c.get_offsets() for c in ax.collections if len(c.get_offsets())]
    assert sorted(float(x) for o in offsets for x in o[:, 0]) == [15.0, 25.0, 35.0, 45.0]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["disc s0"]
    bars = [line.get_xdata()[0] for line in ax.lines if len(line.get_xdata())]
    assert bars == [20.0, 40.0]  # the hand run's learned boundaries
    short = input_result(
        {"kinds": ["disc"], "runs": {"disc": [_shifted_run(0, 0.8, 0.8, 0.8, (0, 4))]}}
    )
    with pytest.raises(ValueError, match="holds 2 greedy actions of its final weights for 4"):
        plot_learned_boundaries(short, rates, subsets)
    matplotlib.pyplot.close("all")


def test_press_findings_count_the_figure_by_hand():
    import pytest

    from hand_results import input_result
    from sfdqn.actions import ActionSubsets
    from sfdqn.experiments.input_study.edges import press_findings, press_table

    subsets = ActionSubsets(increase=(0, 1), decrease=(7, 8), unchanged=(2, 3, 4, 5, 6))
    rates = [15.0, 25.0, 30.0, 35.0, 45.0]  # one below, three in, one above the band
    study = input_result(
        {
            "kinds": ["disc"],
            "runs": {
                "disc": [
                    _shifted_run(0, 0.8, 0.8, 0.8, (0, 4, 8, 8, 8)),  # in-band 35 'decrease'
                    _shifted_run(1, 0.8, 0.8, 0.8, (0, 4, 4, 8, 4)),  # above 45 'unchanged'
                ]
            },
        }
    )
    (row,) = press_table(study, rates, subsets)
    assert row == {
        "input": "disc (2 seeds)",
        "right below the band (of 1)": "1.0 (1, 1)",
        "right in the band (of 3)": "1.5 (1, 2)",
        "right above the band (of 1)": "0.5 (1, 0)",
        "most common miss": "1.5 (2, 1) in-band presses called 'decrease'",
    }
    text = press_findings(study, rates, subsets)
    assert text == (
        "Counted, the presses given the class the paper's rule asks for, mean over seeds: in "
        "the band 1.5 of 3 for every input; below the band all 1 for every input; above the "
        "band 0.5 of 1 for every input. The most common miss: in-band presses called "
        "'decrease' for disc."
    )
    assert press_findings(study, rates, subsets, threshold=10).startswith(
        "Counted (ContactRate at the filter's threshold 10), the presses"
    )
    perfect = input_result(
        {"kinds": ["disc"], "runs": {"disc": [_shifted_run(0, 1, 1, 1, (0, 4, 4, 4, 8))]}}
    )
    assert press_table(perfect, rates, subsets)[0]["most common miss"] == "none"
    assert "most common miss" not in press_findings(perfect, rates, subsets)
    assert press_findings(None, rates, subsets) == ""
    with pytest.raises(ValueError, match="holds 5 greedy actions for 4 presses"):
        press_findings(study, rates[:4], subsets)
    with pytest.raises(TypeError, match="InputStudyResult"):
        press_findings({}, rates, subsets)
    with pytest.raises(ValueError, match="holds 5 greedy actions for 4 presses"):
        press_table(study, rates[:4], subsets)


def test_real_against_simulated_reads_the_differences_in_points():
    from hand_results import input_result
    from sfdqn.experiments.input_study.reading import input_findings

    def iv(x):
        return {"estimate": x, "low": x - 0.02, "high": x + 0.02, "n": 3}

    def kind(real, simulated, plain, semi, best=0.7):
        return {
            "sim": {
                "final": {"precision": iv(0.7), "true_precision": iv(0.9)},
                "best": {"precision": iv(best)},
            },
            "real": {"final": {"precision": iv(plain), "balanced_precision": iv(real)}},
            "sets": {
                "simulated-real": {"final": {"balanced_precision": iv(simulated)}},
                "semi-real": {"final": {"balanced_precision": iv(semi)}},
            },
        }

    study = input_result(
        {
            "kinds": ["mask", "disc"],
            "seeds": [0, 1, 2],
            "num_steps": 1000,
            "summary": {
                "mask": kind(0.65, 0.82, plain=0.9, semi=0.46, best=0.68),
                "disc": kind(0.86, 0.84, plain=0.64, semi=0.76, best=0.75),
            },
        }
    )
    text = input_findings(study)
    # real minus simulated: mask 0.65 - 0.82, disc 0.86 - 0.84
    assert "the real score minus the simulated one: mask -17, disc +2 points" in text
    assert "within 5 points of simulated (the goal's bound) or above it: disc." in text
    assert "On the semi-real set" in text
    assert "disc leads with 76 % and mask trails with 46 %" in text
    # mask leads the plain precision, disc the class-balanced one
    assert "The plain precision is led by mask (90 %): the two scores weigh" in text
    assert "lie -2 to +5 points from the final ones" in text  # best - final: -0.02, +0.05


def test_and_list_joins_names_as_a_sentence():
    import pytest

    from sfdqn.experiments.reading import and_list

    assert and_list(["raw"]) == "raw"
    assert and_list(["raw", "mask"]) == "raw and mask"
    assert and_list(["raw", "mask", "disc"]) == "raw, mask and disc"
    with pytest.raises(ValueError, match="names is empty"):
        and_list([])
