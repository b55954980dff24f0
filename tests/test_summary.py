"""The readers across the studies: the introduction's bottom line, chapter 9's answer and
chapter 8's close."""

import copy

import numpy as np
import pytest

from hand_results import (
    ceiling_json,
    input_result,
    loop_result,
    real_json,
    results,
    tabular_results,
    typed,
)
from sfdqn.claims import claims_table
from sfdqn.experiments.ceiling import CeilingResult, lookahead_interval
from sfdqn.experiments.summary import bottom_line, deviation_findings
from sfdqn.experiments.why_reading import gap_answer, why_findings


def test_bottom_line_counts_the_verdicts():
    r = typed(results())
    table = claims_table(r)
    text = bottom_line(r, table)
    testable = [
        t["verdict"]
        for t in table
        if not t["claim"].startswith("reading") and t["verdict"] != "not testable in simulation"
    ]
    assert f"Of the {len(testable)} rows" in text
    assert f"{sum(v == 'reproduced' for v in testable)} " in text
    assert "is not: the 2-conv model ends at 50 %" in text
    from sfdqn.claims.rules import ClaimRules

    # the bound is the precision rule's own: a target of 55 % +- 5 % reaches the 2-conv's 50 %
    lowered = bottom_line(r, table, rules=ClaimRules(precision_target=0.55))
    assert "may be: the 2-conv model ends at 50 %" in lowered
    assert "against 96 % for a proportional controller" in text


def test_deviation_text():
    r = results()
    r["ablations"] = {
        "delta 0.2 rad (paper)": {
            "share_in_band": 0.05,
            "share_no_contact": 0.64,
            "unsafe": 636,
            "episodes": 40,
            "max_contact_rate": 300.0,
            "seeds": [0, 1, 2],
            "best_precision": [0.8, 0.81, 0.82],
            "best_step": [100, 100, 100],
            "final_precision": [0.21, 0.22, 0.23],
            "final_true_precision": [0.3, 0.3, 0.3],
        }
    }
    text = deviation_findings(typed(r))
    assert "best (chosen on D_val) 81 %, final 22 %" in text
    assert "on degenerate data (64 % of units without contact, 636 unsafe contacts)" in text


def test_bottom_line_names_the_table_when_it_ran():
    r = tabular_results(0.82, [0.48, 0.50, 0.52])
    r["references"] = {"constant": 0.51, "random": 1 / 3}
    text = bottom_line(typed(r), [])
    assert "A table of Q over ContactRate bins" in text
    assert "ends at 82 % (chapter 9): what the data and the objective allow" in text
    low = tabular_results(0.50, [0.48, 0.50, 0.52])
    low["references"] = r["references"]
    assert "no more than the networks reach" in bottom_line(typed(low), [])
    del r["tabular"]
    assert "ContactRate bins" not in bottom_line(typed(r), [])


def test_gap_answer_by_hand():
    import pandas as pd

    res = results()
    # 40 in-band states, 4 of them hit: 0.2 + 0.5 * 0.1 + 0.3 = 0.55, an interval well below 0.8
    res["ceiling"] = ceiling_json(p_in_expected=0.1, in_states=40)
    res["test_class_shares"] = [0.2, 0.5, 0.3]
    res["tabular"] = {
        "rows": [{"learner": "fitted Q iteration", "bin_width": 2.0, "precision": 0.82}]
    }
    text = gap_answer(typed(res))
    look = lookahead_interval(CeilingResult.from_json(res["ceiling"]))
    assert look.high < 0.8
    assert (
        f"scores 55 % [{100 * look.low:.0f} %, {100 * look.high:.0f} %] on the paper's metric "
        "when it breaks its ties at random and 100 %" in text
    )
    assert (
        "exact D_test states, the oracle after the first action: its Q a lower bound on Q*" in text
    )
    # the table reaches 82 % with the same Eq. 2: the estimate alone does not cap precision
    assert "nothing here shows that Eq. 2 alone leads" not in text
    assert (
        "with random ties this estimate stays below the paper's ~80 % (it cannot show that "
        "Eq. 2's greedy policy does), and the table fitted with Eq. 2 on the same data reaches "
        "82 %" in text
    )
    assert "it leaves it to how a learner breaks ties" in text
    res["tabular"]["rows"][0]["class_precision"] = [1.0, 0.9, 1.0]
    text = gap_answer(typed(res))
    assert "in the band it picks an 'unchanged' action for 90 % of the states" in text
    res["tabular"]["rows"][0]["precision"] = 0.7
    assert (
        "this estimate stays below the paper's ~80 % and no table fitted with Eq. 2 reaches "
        "it: nothing here shows that Eq. 2 alone leads to ~80 % on this D_test"
        in gap_answer(typed(res))
    )
    res["tabular"]["rows"][0]["precision"] = 0.82
    text = gap_answer(typed(res))
    assert "a table over ContactRate reaches 82 %" in text
    assert "the network loses" in text
    assert "it runs in the full book (`make book-full`; alone `sfdqn sweep" in text
    summary = pd.DataFrame(
        {
            "env.arm.delta": [0.0003, 0.001],
            "dqn.gamma": [0.9, 0.9],
            "final_precision": [0.5, 0.789],
            "final_precision low": [0.48, 0.774],
            "final_precision high": [0.52, 0.797],
            "test_share_in_band": [0.5, 0.25],
        }
    )
    text = gap_answer(typed(res), summary)
    assert "78.9 % [77.4 %, 79.7 %] (delta = 0.001 rad, gamma = 0.9)" in text
    assert "no cell's interval reaches the paper's ~80 %; the best cell holds fewer" in text
    summary.loc[1, "final_precision high"] = 0.81
    assert "its interval reaches the paper's ~80 %" in gap_answer(typed(res), summary)
    # 16 states, 5 of 10 in-band ones hit: 75 % [60 %, 90 %] reaches 80 %: undecided
    res["ceiling"] = ceiling_json()
    text = gap_answer(typed(res))
    assert (
        "its interval over the 16 states reaches the paper's ~80 %, so these states cannot say "
        "whether Eq. 2's greedy policy stays below it; the table fitted with Eq. 2 on the same "
        "data reaches 82 %." in text
    )
    res["ceiling"] = ceiling_json(p_in_expected=1.0)  # every state hit: 100 %
    assert "Eq. 2 allows the paper's ~80 %" in gap_answer(typed(res))


def test_bottom_line_reads_the_input_study_when_it_has_run():
    r = tabular_results(0.82, [0.48, 0.50, 0.52])
    r["references"] = {"constant": 0.51, "random": 1 / 3}
    with_refs = typed({**r, "real_frames": real_json()})
    r = typed(r)

    def iv(x):
        return {"estimate": x, "low": x - 0.01, "high": x + 0.01, "n": 3}

    def kind(final, best, real):
        return {
            "sim": {"final": {"precision": iv(final)}, "best": {"precision": iv(best)}},
            "real": {"final": {"balanced_precision": iv(real)}},
        }

    study = {
        "kinds": ["raw", "mask"],
        "seeds": [0, 1, 2],
        "summary": {"raw": kind(0.43, 0.52, 0.33), "mask": kind(0.72, 0.83, 0.67)},
    }
    text = bottom_line(r, [], input_result(study))
    assert "from 43 % to 72 % final and 83 % with the weights chosen on D_val" in text
    assert "67 % class-balanced on the real presses (3 seeds, chapter 11)" in text
    assert "thresholded mask" not in bottom_line(r, [])
    assert "thresholded mask" not in bottom_line(r, [], input_result({**study, "kinds": ["raw"]}))

    def run(real, sim):
        scores = {
            "balanced_precision": real,
            "sets": {"simulated-real": {"balanced_precision": sim}},
        }
        return {"real": {"final": scores}}

    longer = {"kinds": ["disc"], "runs": {"disc": [run(0.9, 0.9)] * 3 + [run(0.7, 0.7)] * 2}}
    text = bottom_line(r, [], input_result(study), input_result(longer))
    assert "the default input (the mask's area drawn as a disc) scores 0.82 [" in text
    assert "over 5 seeds, 0.82 on simulated states of the same ContactRate" in text
    assert "the goal of at least 0.8 is met on average, its interval reaching below it" in text
    assert "With the threshold filter moved" not in text  # the runs hold no shifted scores

    def shifted(real, low, high):
        out = run(real, real)
        out["real"]["final"]["thresholds"] = {
            "-1": {"precision": 0.5, "balanced_precision": low},
            "+1": {"precision": 0.5, "balanced_precision": high},
        }
        return out

    moved = {"kinds": ["disc"], "runs": {"disc": [shifted(0.9, 0.85, 0.95)] * 5}}
    text = bottom_line(r, [], input_result(study), input_result(moved))
    assert (
        "With the threshold filter moved by -1 and +1 grey level its mean is 0.85 and 0.95 "
        "(0.90 at the chosen threshold), on the same side of the goal's 0.8."
    ) in text
    across = {"kinds": ["disc"], "runs": {"disc": [shifted(0.9, 0.7, 0.95)] * 5}}
    assert "across the goal's 0.8: the verdict rests on the threshold chapter 1 chose." in (
        bottom_line(r, [], input_result(study), input_result(across))
    )
    few = {"kinds": ["disc"], "runs": {"disc": [run(0.9, 0.9)] * 3}}
    assert "is not judged (too few seeds)" in bottom_line(
        r, [], input_result(study), input_result(few)
    )

    # with the real-frame references, the plain precision against the constant and the rule
    def run_plain(plain):
        scores = {
            "precision": plain,
            "balanced_precision": 0.82,
            "sets": {"simulated-real": {"balanced_precision": 0.82}},
        }
        return {"real": {"final": scores}}

    plain = {"kinds": ["disc"], "runs": {"disc": [run_plain(0.4), run_plain(0.6)] * 3}}
    text = bottom_line(with_refs, [], input_result(study), input_result(plain))
    assert (
        "Its plain precision there is 50 %, against 83 % for the best constant action and "
        "100 % for the rule that reads the press's ContactRate, which the disc draws" in text
    )
    assert "so the score is in-sample" in text
    assert "against 33 % for a random policy or a single action and 100 % for the rule" in text
    assert "Its plain precision" not in bottom_line(r, [], input_result(study), input_result(plain))
    other = {"kinds": ["mask"], "runs": {"mask": [run(0.9, 0.9)] * 5}}
    assert "For a real sensor" not in bottom_line(r, [], input_result(study), input_result(other))


def test_gap_answer_control_line_by_hand():
    def iv(e):
        return {"estimate": e, "low": e - 0.05, "high": e + 0.05}

    def cell(kind, share, delta=0.0003):
        return {
            "point": 0,
            "fields": {
                "env.arm.delta": delta,
                "dqn.gamma": 0.9,
                "dqn.network.image_input": kind,
                "env.arm.position_noise": 0.0,
            },
            "sfdqn": iv(share),
            "proportional": iv(0.97),
            "difference": iv(share - 0.97),
        }

    loop = {"cells": [cell("raw", 0.41), cell("mask", 0.91), cell("raw", 0.5, delta=0.002)]}
    text = gap_answer(typed({}), None, None, loop_result(loop["cells"]))
    assert "**Control.** In closed loop at delta = 0.0003 rad" in text
    assert "raw 41 % [36 %, 46 %]; mask 91 % [86 %, 96 %]; the proportional controller 97 %" in text
    assert "comes 6 points below it, 50 points above the raw frame's network" in text
    loop = {"cells": [cell("raw", 0.41), cell("mask", 0.43)]}
    assert "the input decides" not in gap_answer(typed({}), None, None, loop_result(loop["cells"]))


def test_gap_answer_reads_the_reduced_map():
    import pandas as pd

    nan = float("nan")
    reduced = pd.DataFrame(
        {
            "point": [0, 1, 2],
            "env.arm.delta": [0.0003, 0.001, 0.0003],
            "dqn.network.image_input": ["raw", "raw", "mask"],
            "seeds": [1, 1, 1],
            "failed": [0, 0, 0],
            "final_precision": [0.41, 0.78, 0.72],
            "final_precision low": [nan] * 3,
            "final_precision high": [nan] * 3,
            "test_share_in_band": [0.5, 0.3, 0.5],
        }
    )
    text = gap_answer(typed({"test_class_shares": [0.2, 0.5, 0.3]}), reduced)
    assert (
        "**Data.** Across the conditions map (chapter 10) the highest final precision is 78.0 %"
        in text
    )
    assert "78.0 % (1 seed, no interval) (delta = 0.001 rad)" in text  # never "[nan %, nan %]"
    assert "it lies below the paper's ~80 %, and with one seed a cell no interval says" in text
    assert "no cell's interval" not in text  # no cell has one
    # chapter 10's own answer: the same line, the map below it, and nothing without a map
    from sfdqn.experiments.why_reading import map_answer

    own = map_answer(typed({"test_class_shares": [0.2, 0.5, 0.3]}), reduced)
    assert own.startswith("- **Data.** Across the conditions map (below) the highest final")
    assert "**Control.**" not in own  # the map has not run in closed loop
    assert "runs in the full book" in map_answer(typed({}), None)
    assert map_answer(typed({}), reduced.iloc[:0]) == "- The conditions map holds no cell to read."
    assert "nan" not in text
    lone = reduced.copy()
    lone.loc[1, "final_precision"] = 0.81  # one seed at the paper's ~80 %, no interval
    text = gap_answer(typed({"test_class_shares": [0.2, 0.5, 0.3]}), lone)
    assert "that cell's one seed reaches the paper's ~80 % but gives no interval, and no cell" in (
        text
    )
    lone.loc[2, ["final_precision low", "final_precision high"]] = [0.6, 0.85]
    text = gap_answer(typed({"test_class_shares": [0.2, 0.5, 0.3]}), lone)
    assert "but gives no interval, and another cell's interval reaches it." in text


def test_gap_answer_data_line_above_the_paper():
    import pandas as pd

    summary = pd.DataFrame(
        {
            "point": [0, 1],
            "env.arm.delta": [0.0003, 0.001],
            "dqn.gamma": [0.9, 0.9],
            "dqn.network.image_input": ["raw", "mask"],
            "seeds": [3, 3],
            "failed": [0, 0],
            "final_precision": [0.48, 0.958],
            "final_precision low": [0.44, 0.95],
            "final_precision high": [0.52, 0.97],
            "test_share_in_band": [0.5, 0.25],
        }
    )
    text = gap_answer(typed({"test_class_shares": [0.2, 0.5, 0.3]}), summary)
    assert "(delta = 0.001 rad, gamma = 0.9, input mask)" in text
    assert "its interval lies above the paper's ~80 %." in text


def test_tabular_reading_follows_the_numbers():
    assert "ContactRate bins" not in deviation_findings(typed(tabular_results(0.82, [0.5, 0.5])))
    text = why_findings(typed(tabular_results(0.82, [0.48, 0.50, 0.52, 0.49, 0.51])))
    assert "ends at 82 % paper precision (true 98 %)" in text
    assert "from the probes (every action of every state) 83 %" in text
    assert "the gap lies with the network" in text
    assert "for 67 % of the states" in text
    text = why_findings(typed(tabular_results(0.50, [0.48, 0.50, 0.52, 0.49, 0.51])))
    assert "the table and the network do not clearly differ" in text
    text = why_findings(typed(tabular_results(0.30, [0.48, 0.50, 0.52, 0.49, 0.51])))
    assert "the network does better than a table" in text


def test_bottom_line_reads_the_ceiling_and_the_real_presses():
    r = results()
    r["ceiling"] = ceiling_json()
    r["real_frames"] = real_json(balanced=0.47)
    text = bottom_line(typed(r), claims_table(typed(r)))
    assert (
        "scores 75 % [60 %, 90 %] on the paper's metric when it breaks its ties at random" in text
    )
    assert "highest class-balanced precision of a trained policy is 47 %" in text
    bad = copy.deepcopy(r)
    del bad["ceiling"]["eq2_greedy"]["paper"]["best"]["precision"]
    with pytest.raises(ValueError, match=r"ceiling.eq2_greedy.paper.best.precision"):
        typed(bad)


def test_tabular_lines_need_the_study_and_the_2conv_curves():
    from sfdqn.experiments.why_reading import tabular_reading_lines

    assert tabular_reading_lines(typed({})) == []
    assert (
        tabular_reading_lines(typed({"learning_curves": {"shallow": {"precision": [[0.5]]}}})) == []
    )
    table = tabular_results(0.82, [0.48, 0.50, 0.52])
    assert tabular_reading_lines(typed({**table, "learning_curves": {}})) == []
    assert tabular_reading_lines(typed(table))


def test_the_lookahead_estimate_is_read_in_chapter_9_not_8():
    r = results()
    r["ceiling"] = ceiling_json()
    ceiling = CeilingResult.from_json(r["ceiling"])
    text = why_findings(typed(r))
    assert (
        f"- The lookahead estimate ({ceiling.num_states} exact D_test states; its Q a lower" in text
    )
    assert "scores 75 % [60 %, 90 %] on the paper's metric" in text  # by hand: test_ceiling
    assert "lookahead" not in deviation_findings(typed(r))
    assert "ceiling" not in deviation_findings(typed(r))
    assert why_findings(typed({})).startswith("- The lookahead estimate")  # no table: one line


def test_the_bottom_line_reads_every_model_in_closed_loop():
    r = results()
    deep = [
        {**row, "controller": "SFDQN (deep)", "share_in_band": 0.25}
        for row in r["closed_loop"]
        if row["controller"] == "SFDQN (shallow)"
    ]
    r["closed_loop"] = r["closed_loop"] + deep
    text = bottom_line(typed(r), claims_table(typed(r)))
    shallow = np.mean(  # unseen surfaces only: plank; each world's two policy seeds averaged
        [row["share_in_band"] for row in r["closed_loop"]
         if row["controller"] == "SFDQN (shallow)" and row["surface"] == "plank"]
    )  # fmt: skip
    assert (
        f"the share of steps in the contact band is SFDQN (shallow) {round(100 * shallow)} % and "
        "SFDQN (deep) 25 %, against 96 % for a proportional controller (the strongest simple "
        "rule on the same ContactRate; paired on the same runs, " in text
    )
    # every deep run 25 %, every proportional run 96 %: the paired difference has no spread
    assert " and -71 [-71, -71] points) and 50 % for the behaviour policy." in text


def test_the_introduction_figure_reads_the_bottom_line_numbers():
    from sfdqn.experiments.reading import final_interval
    from sfdqn.experiments.summary import at_a_glance
    from sfdqn.plotting.book import plot_at_a_glance

    r = results()
    glance = at_a_glance(typed(r))
    assert list(glance.precision) == ["2-conv"]
    assert glance.precision["2-conv"] == final_interval(
        r["learning_curves"]["shallow"]["precision"], "final/shallow"
    )  # the bottom line's own interval
    assert glance.floors == {"best constant action": 0.51, "random policy": 0.33}
    shallow = np.mean(  # plank, the one unseen surface; each world's two policy seeds averaged
        [row["share_in_band"] for row in r["closed_loop"]
         if row["controller"] == "SFDQN (shallow)" and row["surface"] == "plank"]
    )  # fmt: skip
    shares = {n: iv.estimate for n, iv in glance.closed_loop.items()}
    assert shares == pytest.approx(
        {"SFDQN 2-conv": shallow, "proportional": 0.96, "behaviour policy": 0.5}
    )
    assert all(iv.low <= iv.estimate <= iv.high for iv in glance.closed_loop.values())
    assert glance.closed_loop["proportional"].high == pytest.approx(0.96)  # the same on every run
    fig = plot_at_a_glance(glance)
    from matplotlib.container import ErrorbarContainer

    for ax in fig.axes:  # both panels draw their intervals
        assert any(isinstance(c, ErrorbarContainer) for c in ax.containers)
    assert [ax.get_xlabel() for ax in fig.axes] == [
        "final paper precision on D_test",
        "share of steps in the band\n(unseen surfaces)",
    ]
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["the paper's ~80%", "best constant action", "random policy"]
    assert len(plot_at_a_glance(at_a_glance(typed({**r, "closed_loop": []}))).axes) == 1
    with pytest.raises(ValueError, match="learning_curves is empty"):
        at_a_glance(typed({}))
