"""The ceiling study: D_test's states collected again, Q of every action, the scores. Chapter 9."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.actions import NUM_ACTIONS

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.env import EnvSnapshot
    from sfdqn.experiments.store import Store
    from sfdqn.presets import ReproduceConfig
from sfdqn.experiments.ceiling.config import (
    CEILING_VERSION,
    TIES_VERSION,
    CeilingConfig,
    _check_count,
)
from sfdqn.experiments.ceiling.greedy import (
    class_summary,
    in_band_gaps,
    share_for_precision,
    strict_good,
    tie_break_hits,
)
from sfdqn.experiments.ceiling.result import CeilingResult
from sfdqn.experiments.ceiling.rollouts import QEstimate, _q_table, rollout_rng_states


# ------------------------------------------------------------------- the test states
def select_states(
    classes: ArrayLike, per_class: Sequence[int], rng: np.random.Generator
) -> NDArray[np.int64]:
    """A random subset stratified by band class: ``per_class[k]`` states of class k, sorted.

    Draws without replacement within each class (all of a class that has fewer).

    Args:
        classes: (n,) band class per state (:func:`sfdqn.metrics.band_class`).
        per_class: States wanted below, in and above the band.
        rng: The randomness, passed in explicitly.

    Returns:
        Indices into ``classes``, increasing.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    cls = np.asarray(classes)
    if cls.ndim != 1 or cls.dtype.kind not in "iu":
        raise ValueError("classes must be a 1-D integer array")
    if not isinstance(per_class, Sequence) or len(per_class) != 3:
        raise ValueError(f"per_class must give 3 counts (below, in, above), got {per_class!r}")
    for count in per_class:
        _check_count("each count of per_class", count, 0)
    picked = []
    for k, want in enumerate(per_class):
        members = np.flatnonzero(cls == k)
        take = min(int(want), len(members))
        picked.append(rng.choice(members, size=take, replace=False) if take else members[:0])
    out = np.sort(np.concatenate(picked)).astype(np.int64)
    if out.size == 0:
        raise ValueError("no state selected: the classes asked for are empty")
    return out


def split_frame_origins(
    cfg: ReproduceConfig, ds: OfflineDataset, test_ds: OfflineDataset
) -> NDArray[np.int64]:
    """For each frame of ``test_ds``, its frame in ``ds``.

    ``test_ds`` must be D_test of :func:`~sfdqn.experiments.stages.get_split`. The split is
    made again on a copy of ``ds`` whose penetration column holds the frame index (the split
    reads only episodes and its generator, so it picks the same units), and the test copy's
    images and units are checked against ``test_ds`` (``ValueError`` if they differ).
    """
    from sfdqn.experiments.stages import get_split

    if ds.num_frames >= 2**24:
        raise ValueError("too many frames to tag exactly in float32")
    tagged = replace(ds, penetration=np.arange(ds.num_frames, dtype=np.float32))
    _, tagged_test = get_split(cfg, tagged)
    same = all(
        np.array_equal(getattr(tagged_test, name), getattr(test_ds, name))
        for name in ("images", "joints", "contact_rates", "obs_index", "action", "episode")
    )
    if not same:
        raise ValueError("test_ds is not the D_test that get_split(cfg, ds) makes of ds")
    return tagged_test.penetration.astype(np.int64)


RECOLLECTED_ARRAYS: tuple[str, ...] = ("images", "joints", "contact_rates", "penetration",
                                       "obs_index", "next_obs_index", "action", "reward",
                                       "terminated", "truncated", "episode")  # fmt: skip
"""The arrays of a dataset that a collection without probes reproduces byte for byte."""


def recollect(
    cfg: ReproduceConfig,
    ds: OfflineDataset,
    on_frame: Callable[[int, Any], None],
    *,
    progress: bool = False,
) -> float:
    """Collect Algorithm 1 again as ``ds`` was collected, calling ``on_frame(frame, env)``.

    :func:`sfdqn.behaviour.collect` runs with the seed and size of ``ds``, ``cfg.env`` and the
    default collection settings with the probes off (they consume no randomness and do not
    change the state, so the collection costs a quarter). Every array of
    :data:`RECOLLECTED_ARRAYS` must equal ``ds``'s, byte for byte.

    Returns:
        The wall time of the collection, seconds.

    Raises:
        ValueError: ``ds`` was not collected with the default collection settings.
        RuntimeError: The new collection differs from ``ds``.
    """
    from sfdqn.behaviour import CollectConfig, collect

    if ds.meta.get("collect_cfg") != asdict(CollectConfig()):
        raise ValueError("ds was not collected with the default CollectConfig (get_dataset's)")
    t0 = time.perf_counter()
    again = collect(
        int(ds.meta["num_units"]),
        seed=int(ds.meta["seed"]),
        env_cfg=cfg.env,
        cfg=replace(CollectConfig(), probe=False),
        progress=progress,
        on_frame=on_frame,
    )
    seconds = time.perf_counter() - t0
    differ = [
        n for n in RECOLLECTED_ARRAYS if not np.array_equal(getattr(again, n), getattr(ds, n))
    ]
    if differ:
        raise RuntimeError(f"the re-collected dataset differs from the stored one in {differ}")
    return seconds


def recollect_snapshots(
    cfg: ReproduceConfig, ds: OfflineDataset, frames: ArrayLike, *, progress: bool = False
) -> tuple[dict[int, EnvSnapshot], float]:
    """The exact simulator state of ``frames`` of ``ds``, by collecting Algorithm 1 again.

    :func:`recollect` runs with a hook that keeps ``env.get_state()`` of the wanted frames; the
    observations of the snapshots must equal the frames', byte for byte; a ``RuntimeError``
    says otherwise.

    Returns:
        ``({frame: snapshot}, seconds)``: the wall time of the collection.
    """
    wanted = {int(f) for f in np.asarray(frames).ravel()}
    if not wanted or min(wanted) < 0 or max(wanted) >= ds.num_frames:
        raise ValueError(f"frames must be non-empty and lie in [0, {ds.num_frames})")
    snaps: dict[int, EnvSnapshot] = {}

    def keep(frame: int, env: Any) -> None:
        if frame in wanted:
            snaps[frame] = env.get_state()

    seconds = recollect(cfg, ds, keep, progress=progress)
    for f, snap in snaps.items():
        if not (
            np.array_equal(snap.obs["tactile"], ds.images[f])
            and np.array_equal(snap.obs["joints"], ds.joints[f])
        ):
            raise RuntimeError(f"the snapshot of frame {f} does not show the frame's observation")
    if set(snaps) != wanted:
        raise RuntimeError(f"frames {sorted(wanted - set(snaps))} were not re-collected")
    return snaps, seconds


# -------------------------------------------------------------------------- the study
_TIES_METHOD = (
    "a state whose first rollouts leave a near-tie (an action other than the best within two "
    "standard errors of the line max Q - eps, the error that of its difference from the best "
    "action, rollout by rollout) gets more rollouts of all 9 actions, continuing the same "
    "generator streams, and its Q is their mean; the count of near-ties is then taken again."
)

_METHOD = {
    "q": (
        "Q(s, a) = r(s, a) + sum_{t=1}^{H-1} gamma^t r_t (Eq. 2 rewards, Eq. 3 discount), from "
        "the exact simulator state of s: the first action a, then the one-step oracle "
        "(chapter 7) for H - 1 steps; unsafe contact ends a rollout with no further reward. "
        "The mean over K rollouts that differ only in the camera noise (the env's generator), "
        "the same K generators for the 9 actions of a state (common random numbers). "
        "0 <= Q - Q_H <= gamma^H r_max / (1 - gamma)."
    ),
    "subset": (
        "a seeded random subset of D_test's distinct states, stratified by band class; class "
        "results are weighted by D_test's class shares. Their simulator states come from "
        "collecting Algorithm 1's dataset again (same seed, a hook keeping env.get_state()), "
        "checked byte for byte against the stored dataset, and one logged step per state."
    ),
    "strict_good": "a is Eq. 2-greedy when Q(s, a) >= max_a Q(s, a) - eps.",
    "tie_breaking": (
        "the Eq. 2-greedy policy picks one of its near-ties: expected = uniformly, best = a "
        "good one wherever it can, worst = a bad one wherever it can."
    ),
    "references": (
        "random (uniform over the 9 actions), each constant action and the one-step oracle's "
        "first action, judged on the strict good sets (Eq. 2-greedy), the lenient true good "
        "sets (sfdqn.dataset.true_good_actions of the stored probes) and the paper's rule."
    ),
    "share": (
        "the in-band share w at which w p_in + (1 - w) 1 = target: a policy perfect outside "
        "the band and Eq. 2-greedy inside it (p_in: its expected in-band paper precision)."
    ),
}


def ceiling_study(
    cfg: ReproduceConfig,
    store: Store,
    test_ds: OfflineDataset,
    ceiling_cfg: CeilingConfig | None = None,
    *,
    ds: OfflineDataset | None = None,
    progress: bool = True,
    file: str = "ceiling.json",
    tie_rollouts: int = 0,
) -> CeilingResult:
    """The lookahead estimate on D_test's states (chapter 9), cached as ``ceiling.json``.

    Args:
        cfg: The preset: its world, data seed and band.
        store: Where ``ceiling.json`` (and the dataset) live.
        test_ds: D_test of ``get_split(cfg, ds)``.
        ceiling_cfg: The study's settings; :class:`CeilingConfig` by default.
        ds: The whole dataset; ``get_dataset(cfg, store)`` when None.
        progress: Show progress bars.
        file: The store's file of the result (the long study on many states has its own,
            :data:`~sfdqn.experiments.ceiling.lookahead.LOOKAHEAD_FILE`).
        tie_rollouts: 0 (the book's), or the rollouts a state gets in all where its first
            ``ceiling_cfg.rollouts`` leave a near-tie (:func:`refine_near_ties`); more than
            ``ceiling_cfg.rollouts``.

    Returns:
        The typed result (:class:`~sfdqn.experiments.ceiling.CeilingResult`; its ``to_json()``
        is the JSON cached as ``ceiling.json``): the Eq. 2-greedy policy's attainable paper
        (and true) precision under expected, best and worst tie-breaking, overall and per band
        class; the references' strict, true and paper precisions; the in-band Q gaps and their
        histogram; the in-band share for the target precision; Monte-Carlo errors, the
        truncation bound, costs in seconds, the states with their Q table, and the method in
        words. Reused while the key (:data:`CEILING_VERSION`, the world, the data, D_test and
        ``ceiling_cfg``) holds.
    """
    from sfdqn.dataset import OfflineDataset
    from sfdqn.experiments.stages import get_dataset
    from sfdqn.presets import ReproduceConfig

    ceiling_cfg = CeilingConfig() if ceiling_cfg is None else ceiling_cfg
    if not isinstance(cfg, ReproduceConfig):
        raise TypeError(f"cfg must be a ReproduceConfig, got {type(cfg).__name__}")
    if not isinstance(ceiling_cfg, CeilingConfig):
        raise TypeError(f"ceiling_cfg must be a CeilingConfig, got {type(ceiling_cfg).__name__}")
    if not isinstance(test_ds, OfflineDataset):
        raise TypeError(f"test_ds must be an OfflineDataset, got {type(test_ds).__name__}")
    tie_rollouts = _check_tie_rollouts(tie_rollouts, ceiling_cfg.rollouts)
    ds = get_dataset(cfg, store, progress=progress) if ds is None else ds
    if not isinstance(ds, OfflineDataset):
        raise TypeError(f"ds must be an OfflineDataset, got {type(ds).__name__}")
    found = store.cached_json(
        file,
        ceiling_key(cfg, ds, test_ds, ceiling_cfg, tie_rollouts),
        lambda: _ceiling_json(cfg, ds, test_ds, ceiling_cfg, progress, tie_rollouts),
    )
    return CeilingResult.from_json(found)


def ceiling_key(
    cfg: ReproduceConfig,
    ds: OfflineDataset,
    test_ds: OfflineDataset,
    ceiling_cfg: CeilingConfig,
    tie_rollouts: int = 0,
) -> str:
    """The key of a stored lookahead estimate.

    It names :data:`CEILING_VERSION`, the world, the data, D_test and the study's settings, and
    ``tie_rollouts`` and :data:`TIES_VERSION` where it is not 0 (so the book's key is the one it
    had without them).
    """
    from sfdqn.experiments.store import fingerprint

    parts: dict[str, object] = {
        "version": CEILING_VERSION,
        "env": asdict(cfg.env),
        "dataset": ds.checksum(),
        "test": test_ds.checksum(),
        "ceiling": asdict(ceiling_cfg),
    }
    if tie_rollouts:
        parts["tie_rollouts"] = tie_rollouts
        parts["ties_version"] = TIES_VERSION
    return fingerprint(parts)


def _finite_or_none(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _check_tie_rollouts(tie_rollouts: object, rollouts: int) -> int:
    if isinstance(tie_rollouts, bool) or not isinstance(tie_rollouts, int):
        raise TypeError(f"tie_rollouts must be an integer, got {tie_rollouts!r}")
    if tie_rollouts and tie_rollouts <= rollouts:
        raise ValueError(
            f"tie_rollouts must be 0 or more than the {rollouts} rollouts every state gets, "
            f"got {tie_rollouts}"
        )
    if tie_rollouts < 0:
        raise ValueError(f"tie_rollouts must be 0 or positive, got {tie_rollouts}")
    return tie_rollouts


# ------------------------------------------------------------------ close decisions
def rollout_counts(returns: NDArray[np.float64]) -> NDArray[np.int64]:
    """Rollouts per state of an (n, A, K) return table whose missing rollouts are NaN."""
    return np.sum(np.isfinite(returns[:, 0, :]), axis=1).astype(np.int64)


def _std_error(x: NDArray[np.float64], counts: NDArray[np.int64]) -> NDArray[np.float64]:
    """Standard error of the mean along the last axis, NaN entries left out (``counts`` each)."""
    spread = np.nanstd(x, axis=-1, ddof=1) if np.isnan(x).any() else x.std(axis=-1, ddof=1)
    return spread / np.sqrt(counts).reshape(counts.shape + (1,) * (spread.ndim - 1))


def near_ties(returns: NDArray[np.float64], eps: float) -> NDArray[np.bool_]:
    """(n, A): the actions whose Eq. 2-greedy verdict the rollouts do not settle.

    An action other than a state's best whose Q lies within two standard errors of the line
    ``max Q - eps`` (:func:`~sfdqn.experiments.ceiling.greedy.strict_good`), the error that of
    its difference from the best action, rollout by rollout (common random numbers). ``returns``
    is (n, A, K); NaN marks a rollout a state did not get.
    """
    counts = rollout_counts(returns)
    q = np.nanmean(returns, axis=2) if np.isnan(returns).any() else returns.mean(axis=2)
    n, a = q.shape
    best = q.argmax(axis=1)
    pair = returns - returns[np.arange(n), best][:, None, :]
    margin = np.abs(q - (q.max(axis=1, keepdims=True) - eps))
    return (margin < 2 * _std_error(pair, counts)) & (np.arange(a) != best[:, None])


def refine_near_ties(
    est: QEstimate,
    more: Callable[[NDArray[np.int64], int], QEstimate],
    eps: float,
    total: int,
) -> tuple[QEstimate, NDArray[np.int64]]:
    """More rollouts for the states that hold a near-tie (:func:`near_ties`).

    ``more(states, first)`` runs rollouts ``first .. total - 1`` of every action of those
    states (the same generator streams the first rollouts continue, common random numbers
    within a state). A state without a near-tie keeps its rollouts; missing rollouts are NaN
    in the returned table, and Q and its error are their mean and standard error.

    Returns:
        The table with every state's rollouts, and the states that got more.
    """
    n, a, k = est.returns.shape
    if total <= k:
        raise ValueError(f"total must exceed the {k} rollouts the table holds, got {total}")
    tied = np.flatnonzero(near_ties(est.returns, eps).any(axis=1)).astype(np.int64)
    returns = np.full((n, a, total), np.nan)
    steps = np.zeros((n, a, total), dtype=np.int64)
    ended = np.zeros((n, a, total), dtype=bool)
    returns[:, :, :k], steps[:, :, :k], ended[:, :, :k] = est.returns, est.steps, est.terminated
    seconds, cpu = est.seconds, est.cpu_seconds
    if tied.size:
        extra = more(tied, k)
        if extra.returns.shape != (len(tied), a, total - k):
            raise ValueError(
                f"more rollouts of shape {extra.returns.shape}, not {(len(tied), a, total - k)}"
            )
        returns[tied, :, k:], steps[tied, :, k:] = extra.returns, extra.steps
        ended[tied, :, k:] = extra.terminated
        seconds, cpu = seconds + extra.seconds, cpu + extra.cpu_seconds
    counts = rollout_counts(returns)
    q = np.where(np.isin(np.arange(n), tied)[:, None], np.nanmean(returns, axis=2), est.q)
    se = np.where(np.isin(np.arange(n), tied)[:, None], _std_error(returns, counts), est.se)
    return QEstimate(q, se, returns, steps, ended, seconds, cpu), tied


def _ceiling_json(
    cfg: ReproduceConfig,
    ds: OfflineDataset,
    test_ds: OfflineDataset,
    cc: CeilingConfig,
    progress: bool,
    tie_rollouts: int = 0,
) -> dict[str, object]:
    """:func:`ceiling_study`'s JSON: the states collected again, their Q table, the scores."""
    from sfdqn.actions import ActionSubsets
    from sfdqn.behaviour import analytic_penetration_change
    from sfdqn.dataset import true_good_actions
    from sfdqn.env import SurfaceFollowEnv
    from sfdqn.following import OracleController
    from sfdqn.metrics import BAND_CLASSES, band_class, class_shares, paper_good_actions
    from sfdqn.seeding import rng

    started, cpu_started = time.perf_counter(), time.process_time()
    reward_cfg = cfg.env.reward
    r_max = max(reward_cfg.reward_in_band, reward_cfg.reward_outside)
    if reward_cfg.reward_outside < 0:
        raise ValueError("the truncation bound needs non-negative rewards (Eq. 2: 0 and 10)")
    subsets = ActionSubsets(**test_ds.meta["action_subsets"])

    # D_test's distinct states, their classes, and the subset
    origins = split_frame_origins(cfg, ds, test_ds)
    local = np.unique(test_ds.obs_index)
    classes_all = band_class(test_ds.contact_rates[local], reward_cfg)
    shares = class_shares(classes_all)
    pick = select_states(classes_all, cc.states_per_class, rng(cc.subset_seed, "ceiling-subset"))
    frames = origins[local[pick]]  # frames of ds
    rates = ds.contact_rates[frames].astype(np.float64)
    classes = classes_all[pick]

    # their exact simulator states
    cpu_collect = time.process_time()
    snaps, collect_seconds = recollect_snapshots(cfg, ds, frames, progress=progress)
    cpu_collect = time.process_time() - cpu_collect
    snapshots = [snaps[int(f)] for f in frames]
    env = SurfaceFollowEnv(replace(cfg.env, fast_observation=True, return_frame=False))
    for f, snap in zip(frames, snapshots, strict=True):  # one logged step from each snapshot
        unit = int(np.flatnonzero(ds.obs_index == f)[0])
        env.set_state(snap)
        obs, *_ = env.step(int(ds.action[unit]))
        if not np.array_equal(obs["tactile"], ds.images[ds.next_obs_index[unit]]):
            raise RuntimeError(f"the logged step from frame {f} does not give its next frame")
    arm = cfg.env.arm
    oracle = OracleController(
        analytic_penetration_change(arm.q3_nominal, arm.q4_nominal, cfg.env.gel_length, arm),
        reward_cfg,
    )
    oracle_first = []
    for snap in snapshots:
        env.set_state(snap)
        oracle.reset(env)
        oracle_first.append(int(oracle(snap.obs, snap.info)))

    # Q of every action, common random numbers within a state
    gens = [rollout_rng_states(cc.rollout_seed, int(f), cc.rollouts) for f in frames]
    env.close()
    est = _q_table(env.cfg, snapshots, oracle.effects, reward_cfg, cc, gens, cfg.workers, progress)
    paper = paper_good_actions(rates, subsets, reward_cfg)
    true = true_good_actions(ds.probe_contact_rates[frames], rates, reward_cfg)
    ties: dict[str, object] | None = None
    if tie_rollouts:

        def more(states: NDArray[np.int64], first: int) -> QEstimate:
            extra = [
                rollout_rng_states(cc.rollout_seed, int(frames[i]), tie_rollouts)[first:]
                for i in states
            ]
            snaps = [snapshots[i] for i in states]
            return _q_table(
                env.cfg, snaps, oracle.effects, reward_cfg, cc, extra, cfg.workers, progress
            )

        before = est
        est, tied = refine_near_ties(before, more, cc.eps, tie_rollouts)
        strict_before = strict_good(before.q, cc.eps)
        ties = {
            "rollouts": tie_rollouts,
            "first_rollouts": cc.rollouts,
            "states": len(tied),
            "decisions_before": int(near_ties(before.returns, cc.eps).sum()),
            "states_changed": int(np.sum(np.any(strict_before != strict_good(est.q, cc.eps), 1))),
            "paper_expected_before": _finite_or_none(
                class_summary(tie_break_hits(strict_before, paper).expected, classes, shares)[
                    "precision"
                ]
            ),
            "seconds": est.seconds - before.seconds,
            "cpu_seconds": est.cpu_seconds - before.cpu_seconds,
        }
    q = est.q
    strict = strict_good(q, cc.eps)
    counts_per_state = rollout_counts(est.returns)

    def summary(chosen: NDArray[np.bool_], good: NDArray[np.bool_]) -> dict[str, Any]:
        hits = tie_break_hits(chosen, good)
        return {
            name: class_summary(getattr(hits, name), classes, shares)
            for name in ("expected", "best", "worst")
        }

    greedy = {"paper": summary(strict, paper), "true": summary(strict, true)}
    n = len(frames)
    everything = np.ones((n, NUM_ACTIONS), dtype=bool)
    refs: dict[str, Any] = {"random": everything}
    for a in range(NUM_ACTIONS):
        refs[f"constant {a}"] = np.eye(NUM_ACTIONS, dtype=bool)[np.full(n, a)]
    refs["one-step oracle"] = np.eye(NUM_ACTIONS, dtype=bool)[np.asarray(oracle_first)]
    references = {
        name: {
            metric: class_summary(tie_break_hits(chosen, good).expected, classes, shares)
            for metric, good in (("strict", strict), ("true", true), ("paper", paper))
        }
        for name, chosen in refs.items()
    }

    # the in-band gaps of A_uc, with their common-random-number standard errors
    inside = classes == 1
    gaps = in_band_gaps(q, subsets.mask("unchanged"))
    uc = np.flatnonzero(subsets.mask("unchanged"))
    best_a = q.argmax(axis=1)
    best_uc = uc[q[:, uc].argmax(axis=1)]
    diffs = est.returns[np.arange(n), best_a] - est.returns[np.arange(n), best_uc]
    gap_se = _std_error(diffs, counts_per_state)
    edges = np.asarray(cc.gap_edges, dtype=np.float64)
    counts, _ = np.histogram(gaps[inside], bins=np.append(edges, np.inf))
    in_gaps = gaps[inside]
    # how many strict-good decisions sit within 2 standard errors of the eps line
    open_ties = near_ties(est.returns, cc.eps)
    fragile = int(open_ties.sum())

    p_in = greedy["paper"]["expected"]["class_precision"]["in"]
    solves = {}
    for name in ("expected", "best", "worst"):
        p = greedy["paper"][name]["class_precision"]["in"]
        if p is None:
            solves[name] = {"p_in": None, "share": None, "note": "no in-band state studied"}
        else:
            s = share_for_precision(p, cc.target_precision, 1.0)
            solves[name] = {"p_in": p, "share": s.share, "note": s.note}
    w_in = float(shares[1])
    rollout_count = int(counts_per_state.sum()) * NUM_ACTIONS
    out: dict[str, object] = {
        "config": asdict(cc),
        "truncation_bound": cc.truncation_bound(r_max),
        "r_max": r_max,
        "gamma_networks": cfg.dqn.gamma,
        "num_test_states": len(local),
        "num_states": n,
        "test_class_shares": dict(zip(BAND_CLASSES, shares.tolist(), strict=True)),
        "subset_class_counts": dict(
            zip(BAND_CLASSES, np.bincount(classes, minlength=3).tolist(), strict=True)
        ),
        "eq2_greedy": greedy,
        "strict_set_size": class_summary(strict.sum(axis=1), classes, shares),
        "references": references,
        "in_band_gaps": {
            "values": in_gaps.tolist(),
            "se": gap_se[inside].tolist(),
            "edges": edges.tolist(),  # the last bin is open above
            "counts": counts.tolist(),
            "share_within_eps": float(np.mean(in_gaps <= cc.eps)) if in_gaps.size else None,
            "min": float(in_gaps.min()) if in_gaps.size else None,
            "median": float(np.median(in_gaps)) if in_gaps.size else None,
            "mean": float(in_gaps.mean()) if in_gaps.size else None,
            "max": float(in_gaps.max()) if in_gaps.size else None,
        },
        "share_for_target": {
            "target": cc.target_precision,
            "p_in": p_in,
            "solves": solves,
            "test_in_band_share": w_in,
            "precision_at_test_share": (None if p_in is None else w_in * p_in + (1.0 - w_in) * 1.0),
        },
        "monte_carlo": {
            "q_se_mean": float(est.se.mean()),
            "q_se_max": float(est.se.max()),
            "gap_se_mean": float(gap_se[inside].mean()) if inside.any() else None,
            "gap_se_max": float(gap_se[inside].max()) if inside.any() else None,
            "decisions_within_2se_of_eps": fragile,
            "terminated_rollouts": int(est.terminated.sum()),
        },
        "cost": {
            "recollect_seconds": collect_seconds,
            "recollect_cpu_seconds": cpu_collect,
            "q_seconds": est.seconds,
            "q_cpu_seconds": est.cpu_seconds,
            "rollouts": rollout_count,
            "steps": int(est.steps.sum()),
            "seconds_per_state_action_rollout": est.seconds / rollout_count,
            "cpu_seconds_per_state_action_rollout": est.cpu_seconds / rollout_count,
            "seconds_per_step": est.seconds / max(1, int(est.steps.sum())),
            "total_seconds": time.perf_counter() - started,
            "total_cpu_seconds": time.process_time() - cpu_started,
        },
        "states": [
            {
                "frame": int(frames[i]),
                "contact_rate": float(rates[i]),
                "class": BAND_CLASSES[int(classes[i])],
                "q": np.round(q[i], 4).tolist(),
                "se": np.round(est.se[i], 4).tolist(),
                "strict": np.flatnonzero(strict[i]).tolist(),
                "paper": np.flatnonzero(paper[i]).tolist(),
                "true": np.flatnonzero(true[i]).tolist(),
                "oracle_first": oracle_first[i],
                "probe": np.round(ds.probe_contact_rates[frames[i]].astype(float), 3).tolist(),
            }
            | (
                {
                    "rollouts": int(counts_per_state[i]),
                    "open": np.flatnonzero(open_ties[i]).tolist(),
                }
                if ties is not None
                else {}
            )
            for i in range(n)
        ],
        "method": dict(_METHOD),
    }
    if ties is not None:
        out["tie_refinement"] = ties
        out["method"] = dict(_METHOD) | {"ties": _TIES_METHOD}
    return out
