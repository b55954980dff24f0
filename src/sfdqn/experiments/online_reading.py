"""The online study in words (:mod:`sfdqn.experiments.online`, chapter 7).

:func:`sfdqn_references` sets chapter 7's SFDQN runs on the study's worlds; :func:`online_findings`
reads each learner against them and the proportional controller.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from sfdqn.intervals import (
    Interval,
    bootstrap_interval,
    format_interval,
    format_value,
)
from sfdqn.seeding import rng

if TYPE_CHECKING:
    from sfdqn.experiments.closed_loop import ClosedLoopResult
    from sfdqn.experiments.map_results import MapClosedLoopResult
    from sfdqn.presets import ReproduceConfig
from sfdqn.experiments.online_result import OnlineResult

__all__ = ["map_input_references", "online_findings", "sfdqn_references"]

INPUT_FIELD = "dqn.network.image_input"


def sfdqn_references(result: OnlineResult, loop: ClosedLoopResult) -> dict[str, Interval]:
    """Chapter 7's SFDQN controllers on the study's surfaces and world seeds, over their seeds.

    Each training seed's mean share in band over the same surfaces and world seeds as the
    online learners, then the mean over seeds with its 95 % bootstrap interval. A controller
    that did not run on every one of those worlds is left out (not the same question).
    """
    out: dict[str, Interval] = {}
    worlds = {(s, w) for s in result.surfaces for w in result.world_seeds}
    for name in loop.sfdqn_controllers():
        per_seed: dict[int, dict[tuple[str, int], float]] = {}
        for r in loop.rows:
            if r.controller == name and (r.surface, r.seed) in worlds:
                per_seed.setdefault(int(r.policy_seed or 0), {})[(r.surface, r.seed)] = (
                    r.metrics.share_in_band
                )
        iv = _per_seed_interval(per_seed, worlds, name)
        if iv is not None:
            out[name] = iv
    return out


def _per_seed_interval(
    shares: Mapping[int, Mapping[tuple[str, int], float]], worlds: set[tuple[str, int]], name: str
) -> Interval | None:
    complete = [np.mean(list(v.values())) for _, v in sorted(shares.items()) if set(v) == worlds]
    if not complete:
        return None
    return bootstrap_interval(np.asarray(complete), rng(0, f"online-ref-{name}"))


def map_input_references(
    result: OnlineResult,
    loop_map: MapClosedLoopResult,
    cfg: ReproduceConfig,
    kinds: tuple[str, ...] = ("disc",),
) -> dict[str, Interval]:
    """The conditions map's SFDQN runs of other network inputs on the study's worlds.

    For each input of ``kinds`` (:class:`sfdqn.networks.NetworkConfig`'s ``image_input``), the
    map's cell that differs from ``cfg`` (the book's preset) in that input only: each training
    seed's mean share in band over the online study's surfaces and world seeds, then the mean
    over seeds with its 95 % bootstrap interval, as :func:`sfdqn_references`. An input without
    such a cell, or whose runs did not cover every one of those worlds, is left out. The map
    runs the 2-conv network, as the online learners' torso.
    """
    from sfdqn.experiments.sweep_spec import field_paths

    book = field_paths(cfg)
    worlds = {(s, w) for s in result.surfaces for w in result.world_seeds}

    def same(field: str, value: object) -> bool:
        mine = book.get(field)
        if isinstance(value, (int, float)) and isinstance(mine, (int, float)):
            return bool(np.isclose(float(value), float(mine)))
        return value == mine

    out: dict[str, Interval] = {}
    for kind in kinds:
        cell = next(
            (
                c
                for c in loop_map.cells
                if c.fields.get(INPUT_FIELD) == kind
                and all(same(f, v) for f, v in c.fields.items() if f != INPUT_FIELD)
            ),
            None,
        )
        if cell is None:
            continue
        shares: dict[int, dict[tuple[str, int], float]] = {}
        for r in loop_map.rows:
            if r.get("cell") == cell.point and r.get("policy_seed") is not None:
                world = (str(r["surface"]), int(r["seed"]))  # type: ignore[call-overload]
                if world in worlds:
                    seed = int(r["policy_seed"])  # type: ignore[call-overload]
                    shares.setdefault(seed, {})[world] = float(r["share_in_band"])  # type: ignore[arg-type]
        name = f"SFDQN (shallow, {kind} input)"
        iv = _per_seed_interval(shares, worlds, name)
        if iv is not None:
            out[name] = iv
    return out


def _share(iv: Interval) -> str:
    """An interval over seeds, or the plain value of a deterministic controller."""
    return format_interval(iv) if iv.n > 1 else format_value(iv.estimate)


def online_findings(
    result: OnlineResult,
    sfdqn: Mapping[str, Interval] | None = None,
    map_loop_ran: bool | None = None,
) -> str:
    """The study in words: each learner at N and at its largest budget, against the references.

    The references ran on the same worlds (surfaces and world seeds): the proportional
    controller, and ``sfdqn`` (:func:`sfdqn_references`, :func:`map_input_references`) where
    given. ``map_loop_ran=False`` adds how to draw the disc input's line (chapter 10's conditions
    map in closed loop has not run).
    """
    n = result.dataset_units
    prop = result.references.get("proportional")
    references = {**result.references, **(sfdqn or {})}
    lines = []
    for algorithm in result.config.algorithms:
        steps, ivs = result.curve(algorithm)
        at = {s: iv for s, iv in zip(steps, ivs, strict=True)}
        last = steps[-1]
        first = (
            f"{algorithm.upper()}: {format_interval(at[last])} of steps in the band after "
            f"{last:,} steps"
        )
        if n in at and n != last:
            first += f" ({format_interval(at[n])} after N = {n:,}, the offline dataset's size)"
        lines.append(first)
    refs = ", ".join(f"{name} {_share(iv)}" for name, iv in references.items())
    text = "; ".join(lines) + f". On the same worlds: {refs}."
    if result.constant_actions:
        action, share = result.best_constant()
        constant = result.constant_points()
        text += (
            f" The best constant action ({action}, taken at every step) keeps "
            f"{format_value(share)}; {len(constant)} of the {len(result.points)} online points "
            "give exactly the shares of one constant action on every surface: there the greedy "
            "policy acted as that one action."
        )
    if prop is not None:
        best = max(
            (iv.estimate for a in result.config.algorithms for iv in result.curve(a)[1]),
            default=float("nan"),
        )
        verdict = "reaches" if best >= prop.estimate else "stays below"
        text += (
            f" The best online point {verdict} the proportional controller "
            f"({format_value(best)} against {format_value(prop.estimate)})."
        )
    last = max(result.config.budgets)
    tops = [ivs[-1] for ivs in (result.curve(a)[1] for a in result.config.algorithms)]
    bought = []
    for name, iv in (sfdqn or {}).items():
        above = all(iv.low > t.high for t in tops if t.has_interval) and all(
            iv.estimate > t.estimate for t in tops
        )
        bought.append(
            f"{name} keeps {format_interval(iv)}, "
            + ("above every online learner's interval" if above else "not clearly above them")
        )
    if prop is not None and sfdqn:
        against = []
        for name, iv in sfdqn.items():
            gap = iv.estimate - prop.estimate
            side = (
                "above it"
                if iv.has_interval and iv.low > prop.estimate
                else "below it"
                if iv.has_interval and iv.high < prop.estimate
                else "its interval holding it"
                if iv.has_interval
                else ("above it" if gap > 0 else "below it")
            )
            against.append(f"{name} {gap * 100:+.1f} points ({side})")
        text += (
            f" Against the proportional controller ({format_value(prop.estimate)}, the strongest "
            f"simple rule on the same ContactRate): {'; '.join(against)}."
        )
    if bought:
        text += (
            f" What the offline dataset bought: trained offline on the N = {n:,} units of "
            f"Algorithm 1, {'; '.join(bought)} after {last:,} of their own steps (SB3's "
            "defaults, untuned, but for the network, gamma and the target sync)."
        )
    if map_loop_ran is False:
        text += (
            " The line of the best input of chapter 11 (the disc, from chapter 10's conditions map "
            "in closed loop on these worlds) is drawn where `sfdqn sweep "
            "sweeps/conditions-map.toml` and `sfdqn map-closed-loop` have run; they have not here."
        )
    return text
