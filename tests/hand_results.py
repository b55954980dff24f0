"""Hand-built results for the readers' tests: ``results.json`` and the studies' own JSON.

:func:`typed` makes a whole :class:`sfdqn.experiments.results.Results` around the sections a test
writes by hand: a curve needs only its ``precision`` (the other curves are NaN, as for runs that
stored none), a closed-loop row only its controller, surface, seed and share, and every section
a test leaves out is a small one of its study (no runs, no rows), the lookahead of
:func:`ceiling_json`, and no real-frame scores or references.
"""

import numpy as np

_REFERENCES = {
    "random": 0.33,
    "behaviour": 0.41,
    "constant": 0.51,
    "random_true": 0.59,
    "behaviour_true": 0.7,
    "constant_true": 0.73,
    "oracle": 1.0,
    "oracle_paper": 1.0,
}

_DATASET = {
    "num_units": 12000,
    "num_episodes": 40,
    "action_counts": [100] * 9,
    "max_contact_rate": 120.0,
    "states_above_300": 0,
    "share_reward": 0.45,
    "train_units": 9600,
    "test_units": 2400,
    "val_units": 960,
}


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
        "references": dict(_REFERENCES),
        "test_class_shares": [0.2, 0.5, 0.3],
        "dataset": dict(_DATASET),
        "learning_curves": {"shallow": curves},
        "closed_loop": loop,
        "speed_limit": {"vs_base_speed": {"SFDQN (shallow)": [0.5, 0.2]}},
    }


def tabular_results(fitted: float, seeds_final: list[float]) -> dict:
    row = {
        "bin_width": 2.0,
        "sweeps": 3,
        "true_precision": 0.98,
        "class_precision": [1.0, 0.67, 0.96],
        "action_counts": [0] * 9,
    }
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


def _scores(precision, cls, subset_mean=0.5):
    return {"precision": precision, "class_precision": dict(cls), "subset_mean": subset_mean}


def ceiling_json(p_in_expected=0.5, in_states=10, share=0.43):
    """A whole ``ceiling.json`` result: 3 states below, ``in_states`` in and 3 above the band."""
    cls = {"below": 1.0, "in": p_in_expected, "above": 1.0}
    greedy = {
        "expected": _scores(0.75, cls),
        "best": _scores(1.0, cls),
        "worst": _scores(0.55, cls),
    }
    state = {
        "frame": 7,
        "contact_rate": 30.0,
        "class": "in",
        "q": [1.0] * 9,
        "se": [0.0] * 9,
        "strict": list(range(9)),
        "paper": [3, 4, 5],
        "true": list(range(9)),
        "oracle_first": 4,
        "probe": [30.0] * 9,
    }
    # per class: below and above every state hit (its near-ties all proper); in the band the
    # first round(p_in_expected * in_states) states hit, the others not: the expected paper
    # precision is 0.2 * 1 + 0.5 * p_in_expected + 0.3 * 1 (0.75 at p_in_expected = 0.5)
    hits_in = round(p_in_expected * in_states)
    states = (
        [state | {"class": "below", "contact_rate": 10.0, "strict": [0], "paper": [0]}] * 3
        + [state | {"strict": [3]}] * hits_in
        + [state | {"strict": [0]}] * (in_states - hits_in)
        + [state | {"class": "above", "contact_rate": 50.0, "strict": [8], "paper": [8]}] * 3
    )
    return {
        "config": {
            "gamma": 0.9,
            "horizon": 59,
            "rollouts": 2,
            "states_per_class": [3, in_states, 3],
            "eps": 1.0,
            "subset_seed": 0,
            "rollout_seed": 0,
            "target_precision": 0.8,
            "gap_edges": [0.0, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0],
        },
        "truncation_bound": 0.1997,
        "r_max": 10.0,
        "gamma_networks": 0.9,
        "num_test_states": 80,
        "num_states": in_states + 6,
        "test_class_shares": {"below": 0.2, "in": 0.5, "above": 0.3},
        "subset_class_counts": {"below": 3, "in": in_states, "above": 3},
        "eq2_greedy": {"paper": greedy, "true": greedy},
        "strict_set_size": _scores(5.0, {"below": 3.0, "in": 6.0, "above": 3.0}),
        "references": {"random": {"paper": _scores(1 / 3, cls)}},
        "in_band_gaps": {
            "values": [0.0] * in_states,
            "se": [0.0] * in_states,
            "edges": [0.0, 1.0],
            "counts": [in_states, 0],
            "share_within_eps": 1.0,
            "min": 0.0,
            "median": 0.0,
            "mean": 0.0,
            "max": 0.0,
        },
        "share_for_target": {
            "target": 0.8,
            "p_in": p_in_expected,
            "solves": {"expected": {"p_in": p_in_expected, "share": share, "note": ""}},
            "test_in_band_share": 0.51,
            "precision_at_test_share": 0.7,
        },
        "monte_carlo": {
            "q_se_mean": 0.0,
            "q_se_max": 0.0,
            "gap_se_mean": None,
            "gap_se_max": None,
            "decisions_within_2se_of_eps": 0,
            "terminated_rollouts": 0,
        },
        "cost": {
            "recollect_seconds": 0.5,
            "recollect_cpu_seconds": 0.5,
            "q_seconds": 2.0,
            "q_cpu_seconds": 1.5,
            "rollouts": 54,
            "steps": 432,
            "seconds_per_state_action_rollout": 0.037,
            "cpu_seconds_per_state_action_rollout": 0.028,
            "seconds_per_step": 0.0046,
            "total_seconds": 2.5,
            "total_cpu_seconds": 2.0,
        },
        "states": states,
        "method": {"q": "Q by rollouts"},
    }


def real_json(balanced=0.4):
    """A whole ``real_frames.json`` result for the 2-conv model's final weights."""

    def v(x, lo=None, hi=None):
        return {"estimate": x, "low": lo, "high": hi}

    def row(s, p, b, below, inside, above):
        return {
            "model": "shallow",
            "weights": "final",
            "set": s,
            "seeds": 3,
            "precision": v(p, p - 0.01, p + 0.01),
            "balanced_precision": v(b),
            "precision_below": v(below),
            "precision_in": v(inside),
            "precision_above": v(above),
        }

    ref = {
        "random": {"precision": 1 / 3, "balanced_precision": 1 / 3},
        "best-constant": {"precision": 40 / 48, "balanced_precision": 1 / 3},
        "best_constant_action": 4,
        "contact-rate-rule": {"precision": 1.0, "balanced_precision": 1.0},
    }
    return {
        "summary": [
            row("real", 0.07, balanced, 1.0, 0.01, 0.06),
            row("semi-real", 0.5, 0.39, 1.0, 0.01, 0.16),
            row("simulated", 0.85, 0.68, 0.99, 0.1, 0.95),
            row("simulated-real", 0.23, 0.58, 1.0, 0.12, 0.62),
        ],
        "references": {"real": ref},
        "class_counts": {"real": [3, 40, 5]},
        "real_actions": {"shallow/final": [0, 0, 0, 0, 144, 0, 0, 0, 0]},
        "rate_gaps": {"real": [0.0, 0.0]},
        "real_rates": [16.2, 42.4],
        "alphas": [0.0, 1.0],
        "joints": "D_train mean",
        "joint_offsets": {"shallow/final": {"0.01": 0.9, "0.2": 0.25}},
        "joint_spread": [0.011, 0.009],
        "near_edges": 3,
    }


def loop_result(cells):
    """A whole map closed-loop result around ``cells`` (each with at least its point, fields,
    and the ``sfdqn``, ``proportional`` and ``difference`` intervals)."""
    from sfdqn.experiments.map_results import MapClosedLoopResult

    def whole(c):
        iv = {"estimate": 0.99, "low": 0.98, "high": 1.0}
        return {"policy_seeds": [0, 1, 2], "pairs": 15, "oracle": iv} | c | {"cell": c["point"]}

    return MapClosedLoopResult.from_json(
        {
            "version": 1,
            "spec": "conditions-map",
            "surfaces": ["flat", "plank"],
            "worlds": [100, 101],
            "cells": [whole(c) for c in cells],
            "rows": [],
            "seconds": 1.0,
        }
    )


def real_map_result(cells):
    """A whole map real-frame result around ``cells`` (each with its point, fields, and the
    ``real`` and ``simulated-real`` class-balanced precisions)."""
    from sfdqn.experiments.map_results import MapRealResult

    def whole(c):
        iv = {"estimate": 0.5, "low": 0.4, "high": 0.6}
        sets = {
            s: {"precision": iv} | c.get(s, {"balanced_precision": iv})
            for s in ("real", "semi-real", "simulated-real")
        }
        return {"seeds": []} | c | sets

    return MapRealResult.from_json(
        {"version": 2, "spec": "conditions-map", "cells": [whole(c) for c in cells]}
    )


def run_json(d):
    """A whole input-study run around ``d``: per weights of ``d["real"]`` at least its
    ``balanced_precision`` (the plain precision defaults to it) and the sets it names."""

    def real(r):
        sets = {
            name: {"precision": m.get("balanced_precision", np.nan)} | m
            for name, m in r.get("sets", {}).items()
        }
        return (
            {
                "precision": r.get("balanced_precision", np.nan),
                "class_precision": [None, None, None],
                "action_counts": [0] * 9,
                "actions": [],
                "thresholds": {},
            }
            | r
            | {"sets": sets}
        )

    sim = {"precision": 0.5, "true_precision": None, "class_precision": [None, None, None]}
    return (
        {
            "seed": 0,
            "final": sim | {"last_precision": 0.5},
            "best": sim | {"step": 100, "val_precision": 0.5},
            "boundaries": {
                w: {"lower": 20.0, "upper": 40.0, "agreement": 1.0} for w in ("final", "best")
            },
            "training_key": "hand-made",
        }
        | d
        | {"real": {w: real(r) for w, r in d.get("real", {}).items()}}
    )


def input_runs(runs):
    """Typed runs (:class:`~sfdqn.experiments.input_study.result.InputRun`) around ``runs``."""
    from sfdqn.experiments.input_study.result import InputRun

    return [InputRun.from_json(run_json(r), f"run {i}") for i, r in enumerate(runs)]


def input_result(d):
    """An input study around ``d`` (at least its ``kinds``): seeds, summary and runs filled in."""
    from sfdqn.experiments.input_study.result import InputStudyResult

    empty = {"sim": {}, "real": {}}
    summary = {k: d.get("summary", {}).get(k, empty) for k in d["kinds"]}
    runs = {k: [run_json(r) for r in v] for k, v in d.get("runs", {}).items()}
    return InputStudyResult.from_json(
        {"seeds": []} | d | {"summary": summary} | ({"runs": runs} if runs else {})
    )


def curve(d):
    """A whole learning curve around ``d`` (at least its ``precision``, seeds x evaluations)."""
    prec = np.atleast_2d(np.asarray(d["precision"], dtype=np.float64))
    s, k = prec.shape
    nan = np.full((s, k), np.nan)
    return {
        "eval_steps": list(range(100, 100 * k + 1, 100)),
        "seeds": list(range(s)),
        "precision": prec.tolist(),
        "true_precision": nan.tolist(),
        "val_precision": prec.tolist(),
        "class_precision": np.full((s, k, 3), np.nan).tolist(),
        "best_step": [0] * s,
        "best_precision": [np.nan] * s,
        "best_true_precision": [np.nan] * s,
        "seconds": [np.nan] * s,
    } | dict(d)


def loop_row(d):
    """A whole closed-loop row around ``d`` (controller, surface, seed, share in band)."""
    return {
        "policy_seed": None,
        "steps": 100,
        "mean_abs_error": 0.0,
        "contact_losses": 0,
        "share_no_contact": 0.0,
        "unsafe_contacts": 0,
        "max_contact_rate": 30.0,
        "trace": [],
    } | {k: int(v) if k == "contact_losses" else v for k, v in d.items()}


def tabular_row(d):
    """A whole tabular row around ``d`` (at least its learner, bin width and precision)."""
    return {
        "sweeps": 1,
        "true_precision": np.nan,
        "class_precision": [],
        "action_counts": [0] * 9,
        "lower_switch": None,
        "upper_switch": None,
    } | d


def full(d):
    """``results.json`` around the sections of ``d`` (see the module's docstring)."""
    speed = {
        "base_speeds": [],
        "finger_periods": [],
        "vs_base_speed": {},
        "vs_finger_period": {},
        "delta_factors": [],
        "vs_delta": {},
    }
    out = {
        "preset": "hand",
        "references": _REFERENCES,
        "test_class_shares": [0.2, 0.5, 0.3],
        "dataset": _DATASET,
        "learning_curves": {},
        "update_modes": {},
        "band_probe": {"accuracy": 0.5, "majority": 0.5, "steps": 100, "lr": 0.001},
        "closed_loop": [],
        "speed_limit": speed,
        "ablations": {},
        "network_ablation": {},
        "input_scaling": {},
        "offline_alternatives": {},
        "background": {"rows": []},
        "tabular": {"gamma": 0.9, "rows": []},
        "ceiling": ceiling_json(),
        "real_frames": real_json() | {"summary": [], "references": {}},
        "timings": {},
        "total_seconds": 1.0,
        "results_key": "hand-made",
    } | dict(d)
    out["references"] = _REFERENCES | dict(out["references"])
    out["dataset"] = _DATASET | dict(out["dataset"])
    for section in ("learning_curves", "update_modes", "offline_alternatives"):
        out[section] = {k: curve(v) for k, v in out[section].items()}
    out["closed_loop"] = [loop_row(r) for r in out["closed_loop"]]
    out["speed_limit"] = speed | dict(out["speed_limit"])
    vs = out["speed_limit"]["vs_base_speed"]
    if vs and not out["speed_limit"]["base_speeds"]:  # one speed per value of the curves
        n = len(next(iter(vs.values())))
        out["speed_limit"]["base_speeds"] = [0.1 * (i + 1) for i in range(n)]
    rows = out["tabular"].get("rows", [])
    out["tabular"] = (
        {"gamma": 0.9} | dict(out["tabular"]) | {"rows": [tabular_row(r) for r in rows]}
    )
    return out


def typed(d):
    """:class:`sfdqn.experiments.results.Results` around the sections of ``d``."""
    from sfdqn.experiments.results import Results

    return Results.from_json(full(d))
