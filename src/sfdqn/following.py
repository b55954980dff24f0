"""Closed-loop surface following: metrics of a run (Sec. V-C). Chapter 7.

The paper judged its real-surface test by eye: the system "is able to perform the surface
following action properly although the GelSight sensor left the test surface occasionally"
(Sec. V-C). In simulation the same run can be measured. A run is a trace of ContactRate (and the
unsafe-contact flag) after every action; :func:`closed_loop_metrics` turns it into numbers.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.actions import NUM_ACTIONS, ActionSubsets, joint_steps
from sfdqn.behaviour import BehaviourConfig, select_action
from sfdqn.config import RewardConfig, check_bools, check_ints, check_names, check_reals
from sfdqn.reward import MAX_CONTACT_RATE, in_band
from sfdqn.sim.surface import SURFACE_KINDS

if TYPE_CHECKING:
    from sfdqn.env import EnvConfig, SurfaceFollowEnv
    from sfdqn.policy import SFDQNPolicy

__all__ = [
    "BehaviourController",
    "ClosedLoopConfig",
    "ClosedLoopMetrics",
    "ClosedLoopRun",
    "Controller",
    "OracleController",
    "ProportionalController",
    "RandomController",
    "SFDQNController",
    "closed_loop_metrics",
    "run_closed_loop",
]


@dataclass(frozen=True)
class ClosedLoopConfig:
    """What counts as contact in a closed-loop run.

    Attributes:
        contact_floor: ContactRate at or below which the sensor has left the surface, per mille.
            Assumption: 2 = cr_min / 10, the noise level the threshold was chosen to stay under
            (chapter 1), so noise alone never counts as contact.
        steps: Actions per closed-loop run. Assumption: 200 (20 s at 10 actions per second,
            40 mm of travel at the default base speed).
        surfaces: Surfaces of the closed-loop tests: the flat board the training data came
            from, then unseen ones (Sec. V-C tested "a real wood surface": the plank). The flat
            board shows what the networks do where they were trained; the others, whether that
            carries over.
        stop_on_unsafe: End a run at the first unsafe contact, as a real operator would.
    """

    contact_floor: float = 2.0
    steps: int = 200
    surfaces: tuple[str, ...] = ("flat", "plank", "sine", "step", "tilted")
    stop_on_unsafe: bool = True

    def __post_init__(self) -> None:
        check_reals(self, "contact_floor", low=0.0, high=MAX_CONTACT_RATE)
        check_ints(self, "steps", low=1)
        check_bools(self, "stop_on_unsafe")
        check_names(self, "surfaces", SURFACE_KINDS)


@dataclass(frozen=True)
class ClosedLoopMetrics:
    """Numbers of one closed-loop run.

    Attributes:
        steps: Number of actions taken.
        share_in_band: Share of steps whose ContactRate lies in [cr_min, cr_max].
        mean_abs_error: Mean of ``|ContactRate - cr_ideal|`` over the steps.
        contact_losses: Number of times the sensor left the surface (ContactRate fell to the
            contact floor from above it; a run that starts off the surface counts once).
        share_no_contact: Share of steps at or below the contact floor.
        unsafe_contacts: Number of steps flagged as unsafe contact.
        max_contact_rate: Largest ContactRate of the run.
    """

    steps: int
    share_in_band: float
    mean_abs_error: float
    contact_losses: int
    share_no_contact: float
    unsafe_contacts: int
    max_contact_rate: float

    def as_dict(self) -> dict[str, float]:
        """The metrics as a plain dict (for tables)."""
        return asdict(self)


def closed_loop_metrics(
    contact_rates: ArrayLike,
    unsafe: ArrayLike | None = None,
    reward_cfg: RewardConfig = RewardConfig(),
    cfg: ClosedLoopConfig = ClosedLoopConfig(),
    planned_steps: int | None = None,
) -> ClosedLoopMetrics:
    """Metrics of a trace of ContactRate after each action.

    Args:
        contact_rates: ContactRate after each step, shape (steps,).
        unsafe: Unsafe-contact flag of each step, shape (steps,); all False when omitted.
        reward_cfg: The desired band and cr_ideal (Sec. IV-C, Algorithm 1).
        cfg: The contact floor.
        planned_steps: Length the run was meant to have. A run stopped early (unsafe contact)
            counts its missing steps as outside the band in ``share_in_band``.

    Returns:
        The run's :class:`ClosedLoopMetrics`.

    Raises:
        TypeError: ``contact_rates`` not numbers (text and truth values are refused).
        ValueError: An empty or non-finite trace, a rate outside [0, 1000], ``unsafe`` not a
            bool array of the trace's shape, or ``planned_steps`` not a positive integer.
    """
    given = np.asarray(contact_rates)
    if given.dtype == np.bool_ or given.dtype.kind not in "iuf":
        raise TypeError(f"contact_rates must be numbers (ContactRate, Eq. 1), got {given.dtype}")
    if planned_steps is not None and (
        isinstance(planned_steps, bool)
        or not isinstance(planned_steps, int | np.integer)
        or planned_steps < 1
    ):
        raise ValueError(f"planned_steps must be a positive integer or None, got {planned_steps!r}")
    rates = given.astype(np.float64)
    if rates.ndim != 1 or rates.size == 0:
        raise ValueError(f"contact_rates must be a non-empty 1-D trace, got shape {rates.shape}")
    if not np.all(np.isfinite(rates)) or np.any(rates < 0) or np.any(rates > MAX_CONTACT_RATE):
        raise ValueError("contact_rates must be finite and in [0, 1000]")
    flags = np.zeros(rates.shape, bool) if unsafe is None else np.asarray(unsafe)
    if flags.shape != rates.shape or flags.dtype != bool:
        raise ValueError(f"unsafe must be a bool array of shape {rates.shape}, got {flags.shape}")
    lost = rates <= cfg.contact_floor
    inside = in_band(rates, reward_cfg)
    losses = int(lost[0]) + int(np.count_nonzero(lost[1:] & ~lost[:-1]))
    return ClosedLoopMetrics(
        steps=int(rates.size),
        share_in_band=float(inside.sum() / max(rates.size, planned_steps or 0)),
        mean_abs_error=float(np.abs(rates - reward_cfg.cr_ideal).mean()),
        contact_losses=losses,
        share_no_contact=float(lost.mean()),
        unsafe_contacts=int(np.count_nonzero(flags)),
        max_contact_rate=float(rates.max()),
    )


# ----------------------------------------------------------------------------- controllers
class Controller(Protocol):
    """Anything that picks an action from an observation and its info dict."""

    def reset(self, env: SurfaceFollowEnv) -> None:
        """Called at the start of a run."""

    def __call__(self, obs: dict[str, NDArray], info: dict[str, Any]) -> int:
        """The action (0..8) for this step."""


@dataclass
class RandomController:
    """Uniformly random actions: the floor."""

    rng: np.random.Generator
    name: str = "random"

    def reset(self, env: SurfaceFollowEnv) -> None:  # noqa: D102
        pass

    def __call__(self, obs: dict[str, NDArray], info: dict[str, Any]) -> int:  # noqa: D102
        return int(self.rng.integers(NUM_ACTIONS))


@dataclass
class BehaviourController:
    """Algorithm 1's behaviour policy, run in closed loop."""

    subsets: ActionSubsets
    rng: np.random.Generator
    reward_cfg: RewardConfig = field(default_factory=RewardConfig)
    cfg: BehaviourConfig = field(default_factory=BehaviourConfig)
    name: str = "behaviour policy"
    _units_num: int = 0

    def reset(self, env: SurfaceFollowEnv) -> None:  # noqa: D102
        self._units_num = 0

    def __call__(self, obs: dict[str, NDArray], info: dict[str, Any]) -> int:  # noqa: D102
        self._units_num += 1
        rate = float(info["contact_rate"])
        return select_action(
            self._units_num, rate, self.subsets, self.rng, self.reward_cfg, self.cfg
        )


@dataclass
class ProportionalController:
    """A proportional controller on ContactRate: the classical baseline.

    The command ``u = gain x (cr_ideal - cr)`` (rad of joint 3) is quantised to the nearest
    available step, -delta, 0 or +delta, i.e. the action moves joint 3 towards more contact when
    ``u > delta / 2``, towards less when ``u < -delta / 2``, and stays still otherwise.

    Attributes:
        increase_action: The action that adds contact (joint 3's move that lowers the sensor).
        decrease_action: The action that removes contact.
        gain: rad of command per unit of ContactRate error. Assumption: chosen so that an
            error of 5 (a quarter of the band's width) commands one full step.
        delta: The action step, rad.
    """

    increase_action: int
    decrease_action: int
    delta: float
    gain: float | None = None
    reward_cfg: RewardConfig = field(default_factory=RewardConfig)
    name: str = "proportional"

    def __post_init__(self) -> None:
        if self.gain is None:
            self.gain = self.delta / 5.0

    def reset(self, env: SurfaceFollowEnv) -> None:  # noqa: D102
        pass

    def __call__(self, obs: dict[str, NDArray], info: dict[str, Any]) -> int:  # noqa: D102
        u = self.gain * (self.reward_cfg.cr_ideal - float(info["contact_rate"]))
        if u > self.delta / 2:
            return self.increase_action
        if u < -self.delta / 2:
            return self.decrease_action
        return 4  # both joints still


@dataclass
class OracleController:
    """One-step lookahead with the simulator's exact state: the ceiling.

    Asks the simulator what each action would do (:meth:`SurfaceFollowEnv.probe_actions`) and
    takes the one whose ContactRate lands closest to ``cr_ideal``. Ties (e.g. out of contact,
    where every action gives ContactRate 0) go to the action with the largest effect towards
    the band by analysis (``effects``, the change of penetration per action), and to the still
    action when the current state is at ``cr_ideal``.

    Attributes:
        effects: Change of penetration per action (positive: more contact), shape (9,);
            :func:`sfdqn.behaviour.analytic_penetration_change` at the nominal pose.
    """

    effects: NDArray[np.float64]
    reward_cfg: RewardConfig = field(default_factory=RewardConfig)
    name: str = "one-step oracle"
    _env: Any = None

    def reset(self, env: SurfaceFollowEnv) -> None:  # noqa: D102
        self._env = env.unwrapped

    def __call__(self, obs: dict[str, NDArray], info: dict[str, Any]) -> int:  # noqa: D102
        probe = self._env.probe_actions()
        err = np.abs(probe - self.reward_cfg.cr_ideal)
        best = np.flatnonzero(err == err.min())
        if len(best) == 1:
            return int(best[0])
        rate = float(info["contact_rate"])
        if rate < self.reward_cfg.cr_ideal:
            return int(best[np.argmax(self.effects[best])])
        if rate > self.reward_cfg.cr_ideal:
            return int(best[np.argmin(self.effects[best])])
        return 4 if 4 in best else int(best[0])


@dataclass
class SFDQNController:
    """The trained SFDQN, greedy on the observation (the 64x48 image and the joints).

    A network that reads the difference or the mask (``NetworkConfig.image_input``) makes it
    against the episode's stored no-contact image, taken at reset as a user captures it
    (:attr:`sfdqn.env.SurfaceFollowEnv.background_image`).
    """

    policy: SFDQNPolicy
    name: str = "SFDQN"
    _background: NDArray[np.uint8] | None = field(default=None, init=False, repr=False)

    def reset(self, env: SurfaceFollowEnv) -> None:  # noqa: D102
        raw = self.policy.image_input == "raw"
        self._background = None if raw else np.array(env.background_image)

    def __call__(self, obs: dict[str, NDArray], info: dict[str, Any]) -> int:  # noqa: D102
        image, joints = obs["tactile"][None], obs["joints"][None]
        return int(self.policy.greedy_actions(image, joints, self._background)[0])


# ------------------------------------------------------------------------------- runs
@dataclass(frozen=True)
class ClosedLoopRun:
    """The trace of one closed-loop run.

    Attributes:
        surface: Surface kind.
        contact_rates: ContactRate after each action, shape (steps,).
        unsafe: Unsafe-contact flag after each action, shape (steps,).
        actions: The actions, shape (steps,).
        penetration: Gel penetration after each action, mm, shape (steps,).
        metrics: :func:`closed_loop_metrics` of the trace.
    """

    surface: str
    contact_rates: NDArray[np.float64]
    unsafe: NDArray[np.bool_]
    actions: NDArray[np.int64]
    penetration: NDArray[np.float64]
    metrics: ClosedLoopMetrics


def run_closed_loop(
    controller: Controller,
    *,
    surface: str,
    seed: int,
    env_cfg: EnvConfig | None = None,
    base_speed: float | None = None,
    cfg: ClosedLoopConfig = ClosedLoopConfig(),
    frames: list | None = None,
) -> ClosedLoopRun:
    """Let ``controller`` drive the simulated arm while the base moves along ``surface``.

    Args:
        controller: Picks each action.
        surface: Surface kind (see :mod:`sfdqn.sim.surface`).
        seed: Seeds the world (surface, start pose, camera noise): the same seed gives every
            controller the same surface and start.
        env_cfg: The simulated world.
        base_speed: Travel per step, mm; the world's default when None.
        cfg: Run length and the contact floor.
        frames: If a list is given, the env's ``rgb_array`` view of every step is appended.

    Returns:
        The run's trace and metrics.
    """
    from sfdqn.env import EnvConfig, SurfaceFollowEnv

    env_cfg = EnvConfig() if env_cfg is None else env_cfg
    env = SurfaceFollowEnv(
        replace(env_cfg, fast_observation=frames is None),
        render_mode="rgb_array" if frames is not None else None,
    )
    options: dict[str, Any] = {"surface": surface}
    if base_speed is not None:
        options["base_speed"] = float(base_speed)
    obs, info = env.reset(seed=seed, options=options)
    controller.reset(env)
    rates, unsafe, actions, pens = [], [], [], []
    for _ in range(cfg.steps):
        a = int(controller(obs, info))
        joint_steps(a)  # refuses an action outside 0..8
        obs, _, terminated, _, info = env.step(a)
        rates.append(info["contact_rate"])
        unsafe.append(bool(info["unsafe"]))
        actions.append(a)
        pens.append(info["penetration"])
        if frames is not None:
            frames.append(env.render())
        if terminated and cfg.stop_on_unsafe:
            break
    env.close()
    rates_arr = np.asarray(rates, dtype=np.float64)
    unsafe_arr = np.asarray(unsafe, dtype=bool)
    return ClosedLoopRun(
        surface=surface,
        contact_rates=rates_arr,
        unsafe=unsafe_arr,
        actions=np.asarray(actions, dtype=np.int64),
        penetration=np.asarray(pens, dtype=np.float64),
        metrics=closed_loop_metrics(rates_arr, unsafe_arr, env_cfg.reward, cfg, cfg.steps),
    )
