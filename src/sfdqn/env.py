"""The surface-following task as a Gymnasium environment. Chapter 3.

Importing this module registers ``"sfdqn/SurfaceFollow-v1"`` (``import sfdqn`` alone does not):
its tactile observation has a channel axis, (1, 48, 64), as Gymnasium's image wrappers,
Stable-Baselines3 and Minari expect. ``"sfdqn/SurfaceFollow-v0"`` stays registered with the
first version's (48, 64); the package's own code builds :class:`SurfaceFollowEnv` directly, in
that shape.
"""

from __future__ import annotations

import copy
import itertools
import math
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from sfdqn.actions import NUM_ACTIONS, joint_steps
from sfdqn.config import (
    ContactConfig,
    RewardConfig,
    check_bools,
    check_instance,
    check_range_pair,
    check_reals,
    from_plain,
)
from sfdqn.contact import preprocess
from sfdqn.reward import in_band
from sfdqn.reward import reward as eq2_reward
from sfdqn.sim.gelsight import (
    MM_PER_M,
    Contact,
    GelSightConfig,
    draw_camera,
    fast_image,
    fast_images,
    load_optics,
    render_frame,
    surface_contacts,
)
from sfdqn.sim.surface import SURFACE_KINDS, SurfaceConfig, sample_surface
from sfdqn.sim.world import (
    WorldState,
    action_poses,
    advance,
    contact_of,
    max_intrusion,
    sensor_pose,
)
from sfdqn.sim.youbot import NUM_JOINTS, ArmConfig, ArmState, joint_positions

__all__ = ["ENV_ID", "ENV_ID_V0", "EnvConfig", "EnvSnapshot", "SurfaceFollowEnv", "env_config"]

ENV_ID = "sfdqn/SurfaceFollow-v1"
"""The registered id; bump ``-vN`` whenever the environment's behaviour changes. v1: the tactile
observation is (1, 48, 64) (``channel_axis=True``)."""

ENV_ID_V0 = "sfdqn/SurfaceFollow-v0"
"""The first version's id, still registered: the tactile observation is (48, 64)."""

MAX_EPISODE_STEPS = 200
"""Truncation of the registered id. Assumption: 200 steps (20 s at 10 Hz); the paper's behaviour
policy decides itself when to reset."""


def _not_angles(joints: object) -> bool:
    """Text or truth values where angles belong (``("0.1", "0.2")``, ``(True, False)``)."""
    if isinstance(joints, np.ndarray):
        return joints.dtype.kind not in "iuf"
    items = joints if isinstance(joints, list | tuple) else (joints,)
    return any(isinstance(v, bool | np.bool_ | str | bytes) for v in items)


MAX_BASE_SPEED: float = 20.0
"""The fastest base travel a config or reset option may ask for, mm per step. Assumption: half
the shortest sine wavelength (40 mm, :class:`~sfdqn.sim.surface.SurfaceConfig`): a faster base
samples the surface below its Nyquist rate, so a step no longer follows it; the speed sweeps of
chapter 7 stop at 1.6."""


@dataclass(frozen=True)
class EnvConfig:
    """Configuration of :class:`SurfaceFollowEnv`. Chapter 3.

    Attributes:
        arm: youBot geometry, limits and the action step ``delta``.
        surface: Random surface parameter ranges.
        gelsight: The simulated sensor.
        contact: Frame/image geometry and the threshold of Eq. 1.
        reward: The band of Eq. 2.
        surface_kind: Surface of an episode unless ``reset(options={"surface": ...})`` says
            otherwise. Assumption: ``"flat"`` (the paper's training surface is not named).
        base_speed: Travel of the mobile base between two actions, mm per step. Assumption: 0.2
            (2 mm/s at 10 Hz, a slow hand-pushed base as in Sec. V-C); the finger surface uses
            0 unless the option says otherwise. At most :data:`MAX_BASE_SPEED` (20 mm, half the
            shortest sine wavelength; an assumption).
        start_penetration: Range of the deepest indentation at reset, mm. Assumption:
            (0.25, 0.75): ContactRate about 2 to 80 on a flat board, around the band, so random
            exploration sees every contact state (chapter 3 shows ContactRate against
            penetration).
        start_joint_jitter: Half-width of the uniform jitter of joints 3 and 4 around the
            nominal pose at reset, rad. Assumption: 0.02 (sensor tilt within about 1 deg).
        return_frame: Put the 640x480 BGR frame of s' in ``info["frame"]``.
        fast_observation: Compute the 64x48 image with the fast path (no 640x480 frame) unless
            the frame is asked for. Assumption: off by default, so that the observation is the
            paper's pipeline applied to the frame; the fast path agrees within rounding.
    """

    arm: ArmConfig = field(default_factory=ArmConfig)
    surface: SurfaceConfig = field(default_factory=SurfaceConfig)
    gelsight: GelSightConfig = field(default_factory=GelSightConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    surface_kind: str = "flat"
    base_speed: float = 0.2
    start_penetration: tuple[float, float] = (0.25, 0.75)
    start_joint_jitter: float = 0.02
    return_frame: bool = False
    fast_observation: bool = False

    def __post_init__(self) -> None:
        for name, cls in (
            ("arm", ArmConfig),
            ("surface", SurfaceConfig),
            ("gelsight", GelSightConfig),
            ("contact", ContactConfig),
            ("reward", RewardConfig),
        ):
            check_instance(self, name, cls)
        if self.surface_kind not in SURFACE_KINDS:
            raise ValueError(
                f"unknown surface {self.surface_kind!r}: choose one of {SURFACE_KINDS}"
            )
        check_reals(self, "base_speed", low=0.0, high=MAX_BASE_SPEED)  # mm per step
        check_range_pair(self, "start_penetration", low=0.0)
        if self.start_penetration[1] >= self.gelsight.unsafe_penetration:
            raise ValueError(
                f"EnvConfig.start_penetration must stay below the unsafe penetration "
                f"({self.gelsight.unsafe_penetration} mm), got {self.start_penetration}"
            )
        check_reals(self, "start_joint_jitter", low=0.0)
        check_bools(self, "return_frame", "fast_observation")

    @property
    def gel_length(self) -> float:
        """Length of the gel pad in the arm's plane, m: the frame's width at the sensor's scale.

        ``gelsight.mm_per_pixel * contact.frame_width / 1000`` (18.88 mm for 640 px at
        0.0295 mm per pixel, the taxim sensor's calibration).
        """
        return self.gelsight.mm_per_pixel * self.contact.frame_width / MM_PER_M

    @classmethod
    def companion(cls) -> EnvConfig:
        """The companion's world (the defaults): the paper's values except delta = 0.0003 rad.

        Sec. III-B gives 0.2 rad "by default, adjustable"; with rigid contact that moves the
        sensor by centimetres against a gel a few millimetres thick (chapter 8).
        """
        return cls()

    @classmethod
    def paper(cls) -> EnvConfig:
        """The paper's values where it gives them: delta = 0.2 rad (Sec. III-B)."""
        return cls(arm=ArmConfig.paper())

    @classmethod
    def smoke(cls) -> EnvConfig:
        """The default world with a smaller camera noise bank, for quick tests."""
        return cls(gelsight=replace(GelSightConfig(), noise_bank_size=2))


@dataclass(frozen=True)
class EnvSnapshot:
    """An exact, immutable copy of the environment's state (:meth:`SurfaceFollowEnv.get_state`).

    Attributes:
        world: The simulator state.
        rng_state: The episode generator's ``bit_generator.state``.
        obs: The last observation.
        info: The last info dict (without the frame).
    """

    world: WorldState
    rng_state: dict
    obs: dict
    info: dict


def _frozen(arr: NDArray) -> NDArray:
    out = np.array(arr, copy=True)
    out.setflags(write=False)
    return out


class SurfaceFollowEnv(gym.Env):
    """A youBot arm with a GelSight sensor following a surface (Lu, Wang, Luo; chapter 3).

    .. rubric:: Description

    The mobile base carries the arm along a surface; the arm presses its GelSight sensor against
    it. The agent moves joints 3 and 4 of the arm to keep the contact in a desired band, judged
    by the ContactRate of the tactile image (Sec. III-A, III-B). The arm, surfaces and sensor are
    simulated by :mod:`sfdqn.sim`.

    .. rubric:: Observation Space

    ``Dict(tactile=Box(0, 255, (1, 48, 64), uint8), joints=Box((10,), float32))`` with
    ``channel_axis=True`` (the registered id); ``tactile`` is ``Box(0, 255, (48, 64), uint8)``
    without it (the default of the class, which the package's own code uses).

    ``tactile``: the grayscale 64x48 image (NumPy shape (48, 64), channel first (1, 48, 64)) of
    the sensor frame (Sec. III-A).

    ``joints`` (Sec. III-B: "the angular and velocity values of each joint"):

    =====  ===========================  =======  ======  =====
    Index  Observation                  Min      Max     Unit
    =====  ===========================  =======  ======  =====
    0      position of joint 1 (fixed)  -2.950   2.950   rad
    1      position of joint 2 (fixed)  -1.134   1.571   rad
    2      position of joint 3          -2.635   2.548   rad
    3      position of joint 4          -1.789   1.789   rad
    4      position of joint 5 (fixed)  -2.923   2.923   rad
    5-9    velocity of joints 1-5       -pi/2    pi/2    rad/s
    =====  ===========================  =======  ======  =====

    The position bounds are the youBot's joint limits (``ArmConfig.joint_lower/upper``).

    .. rubric:: Action Space

    ``Discrete(9)``: action ``a`` moves joint 3 by ``STEPS[a // 3] * delta`` and joint 4 by
    ``STEPS[a % 3] * delta`` with ``STEPS = (-1, 0, 1)`` (:func:`sfdqn.actions.joint_steps`);
    action 4 keeps still. Moves past a joint limit are clipped (``info["limit_hit"]``).

    .. rubric:: Transition Dynamics

    The joints reach their targets (position control); then the base travels ``base_speed`` mm
    along the surface and the finger surface moves in time. The new frame is rendered.

    .. rubric:: Reward

    Eq. 2: 10 if the ContactRate of s' is in ``[cr_min, cr_max] = [20, 40]``, else 0.

    .. rubric:: Starting State

    Joints 3 and 4 near the nominal pose (uniform jitter), the surface placed under the gel so
    that its deepest indentation is drawn from ``start_penetration``: light contact near the
    band. The episode's camera (gain, offset, noise) is drawn and its no-contact frame stored as
    the background of Eq. 1.

    .. rubric:: Episode End

    Termination: unsafe contact, an indentation beyond ``GelSightConfig.unsafe_penetration``
    (the paper fears damage to the membrane). Losing contact does not terminate. Truncation:
    after ``max_episode_steps`` (200) by the registered ``TimeLimit``.

    .. rubric:: Arguments

    ``gymnasium.make("sfdqn/SurfaceFollow-v1", cfg=EnvConfig(...), render_mode="rgb_array")``;
    ``cfg`` may also be the config as plain data (``dataclasses.asdict`` of one, as a
    serialised ``EnvSpec`` holds it; :func:`env_config`). ``channel_axis``: the tactile
    observation as (1, 48, 64) rather than (48, 64); the registered v1 sets it.
    ``reset(seed=..., options={"surface": "flat" | "tilted" | "sine" | "plank" | "step" |
    "finger", "joints": (q3, q4), "base_speed": mm_per_step, "penetration": mm})``.

    ``info``: ``contact_rate`` (Eq. 1), ``reward_band`` (bool), ``penetration`` (mm),
    ``contact_force`` (N), ``contact_area`` (mm^2), ``limit_hit``, ``unsafe``, ``sensor_pose``
    (x mm, z mm, tilt rad), ``surface``; with ``return_frame`` also ``frame``.

    .. rubric:: Version History

    * v0: first version.
    * v1: the tactile observation has a channel axis, (1, 48, 64); ``cfg`` may be plain data.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        cfg: EnvConfig | dict[str, Any] | None = None,
        render_mode: str | None = None,
        *,
        channel_axis: bool = False,
    ) -> None:
        if cfg is None:
            cfg = EnvConfig()
        if isinstance(cfg, dict):
            cfg = env_config(cfg)
        if not isinstance(cfg, EnvConfig):
            raise TypeError(f"cfg must be an EnvConfig or a dict of one, got {type(cfg).__name__}")
        if not isinstance(channel_axis, bool):
            raise TypeError(f"channel_axis must be a bool, got {channel_axis!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.cfg = cfg
        self.render_mode = render_mode
        self.channel_axis = channel_axis
        self.optics = load_optics(cfg.gelsight, cfg.contact)
        arm = cfg.arm
        vmax = np.full(NUM_JOINTS, arm.velocity_limit)
        self.observation_space = spaces.Dict(
            {
                "tactile": spaces.Box(0, 255, self._tactile_shape, np.uint8),
                "joints": spaces.Box(
                    np.concatenate([arm.lower, -vmax]).astype(np.float32),
                    np.concatenate([arm.upper, vmax]).astype(np.float32),
                    dtype=np.float32,
                ),
            }
        )
        self.action_space = spaces.Discrete(NUM_ACTIONS)
        self._world: WorldState | None = None
        self._contact: Contact | None = None
        self._frame: NDArray[np.uint8] | None = None
        self._obs: dict | None = None
        self._info: dict | None = None
        # the last probe_actions(): (world it probed, noise index, contacts, images)
        self._probe: tuple[WorldState, int, list[Contact], NDArray[np.uint8]] | None = None

    @property
    def _tactile_shape(self) -> tuple[int, ...]:
        """The tactile observation's shape: (48, 64), or (1, 48, 64) with ``channel_axis``."""
        shape = self.cfg.contact.image_shape
        return (1, *shape) if self.channel_axis else shape

    # ------------------------------------------------------------------ reset
    def _parse_options(self, options: dict | None) -> dict:
        if options is None:
            return {}
        if not isinstance(options, dict):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        known = {"surface", "joints", "base_speed", "penetration"}
        unknown = set(options) - known
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {sorted(unknown)}: choose from {sorted(known)}"
            )
        out: dict[str, Any] = {}
        if "surface" in options:
            kind = options["surface"]
            if not isinstance(kind, str) or kind not in SURFACE_KINDS:
                raise ValueError(f"unknown surface {kind!r}: choose one of {SURFACE_KINDS}")
            out["surface"] = kind
        if "joints" in options:
            joints = options["joints"]
            if _not_angles(joints):
                raise TypeError(
                    f"options['joints'] must be a pair (q3, q4) of angles in rad, got {joints!r}"
                )
            try:
                q = np.asarray(joints, dtype=np.float64)
            except (TypeError, ValueError) as err:
                raise TypeError(
                    f"options['joints'] must be a pair (q3, q4) of angles in rad, got {joints!r}"
                ) from err
            if q.shape != (2,):
                raise ValueError(f"options['joints'] must be a pair (q3, q4), got shape {q.shape}")
            if not np.all(np.isfinite(q)):
                raise ValueError(f"options['joints'] must be finite, got {joints!r}")
            out["joints"] = (float(q[0]), float(q[1]))
        for name in ("base_speed", "penetration"):
            if name in options:
                value = options[name]
                if isinstance(value, bool) or not isinstance(
                    value, int | float | np.integer | np.floating
                ):
                    raise TypeError(f"options[{name!r}] must be a number, got {value!r}")
                if not math.isfinite(float(value)):
                    raise ValueError(f"options[{name!r}] must be finite, got {value!r}")
                out[name] = float(value)
        if not 0.0 <= out.get("base_speed", 0.0) <= MAX_BASE_SPEED:
            raise ValueError(
                f"options['base_speed'] must lie in [0, {MAX_BASE_SPEED:g}] mm per step (the base "
                f"moves forward, and no faster than MAX_BASE_SPEED), got {out['base_speed']}"
            )
        if (
            "penetration" in out
            and not 0 <= out["penetration"] < self.cfg.gelsight.unsafe_penetration
        ):
            unsafe = self.cfg.gelsight.unsafe_penetration
            raise ValueError(
                f"options['penetration'] must be in [0, {unsafe}) mm, got {out['penetration']}"
            )
        return out

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start an episode: draw pose, surface and camera from ``self.np_random``.

        Args:
            seed: Reseeds the episode generator (an int, or None to continue the stream).
            options: See the class docstring.

        Returns:
            ``(obs, info)``.

        A reset that fails (bad options, joints outside their limits) raises and leaves the
        environment as it was: the episode, the generator and its position.
        """
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer)):
            raise TypeError(f"seed must be an int or None, got {type(seed).__name__}")
        opts = self._parse_options(options)
        saved = self._saved_state()
        try:
            return self._reset(seed, opts)
        except BaseException:  # a failed reset leaves the environment as it was
            self._restore_state(saved)
            raise

    def _saved_state(self) -> tuple[Any, ...]:
        """What :meth:`reset` changes: the generator (and its position), world and last step."""
        gen = self._np_random
        position = None if gen is None else copy.deepcopy(gen.bit_generator.state)
        return (
            gen,
            position,
            self._np_random_seed,
            self._world,
            self._contact,
            self._frame,
            self._obs,
            self._info,
            self._probe,
        )

    def _restore_state(self, saved: tuple[Any, ...]) -> None:
        gen, position, seed, *rest = saved
        if gen is not None:
            gen.bit_generator.state = position
        self._np_random, self._np_random_seed = gen, seed
        self._world, self._contact, self._frame, self._obs, self._info, self._probe = rest

    def _reset(self, seed: int | None, opts: dict) -> tuple[dict, dict]:
        """The body of :meth:`reset`, with its options parsed."""
        super().reset(seed=None if seed is None else int(seed))
        cfg, rng = self.cfg, self.np_random
        kind = opts.get("surface", cfg.surface_kind)
        if "joints" in opts:
            q3, q4 = opts["joints"]
        else:
            jitter = rng.uniform(-cfg.start_joint_jitter, cfg.start_joint_jitter, size=2)
            q3, q4 = cfg.arm.q3_nominal + jitter[0], cfg.arm.q4_nominal + jitter[1]
        arm = ArmState.at(q3, q4, cfg.arm)
        default_speed = 0.0 if kind == "finger" else cfg.base_speed
        base_speed = opts.get("base_speed", default_speed)
        camera = draw_camera(rng, self.optics)
        penetration = opts.get("penetration")
        if penetration is None:
            penetration = float(rng.uniform(*cfg.start_penetration))
        world = WorldState(
            arm=arm, base_x=0.0, base_speed=base_speed, t=0, surface=None, camera=camera
        )  # type: ignore[arg-type]
        pose = sensor_pose(world, cfg.arm)
        surface = sample_surface(kind, rng, cfg.surface, origin=pose.x * MM_PER_M)
        gap = max_intrusion(pose, surface, 0, self.optics)
        surface = surface.with_offset((penetration - gap) / math.cos(pose.tilt))
        # the actuator's position errors: their own seed, drawn last, only when they are on
        noise_seed = int(rng.integers(0, 2**63 - 1)) if cfg.arm.position_noise > 0 else None
        self._world = replace(world, surface=surface, noise_seed=noise_seed)
        self._probe = None
        obs, info = self._observe(limit_hit=False)
        return obs, info

    # ------------------------------------------------------------------- step
    def _fast(self) -> bool:
        """Whether observations use the fast 64x48 path (no 640x480 frame is needed)."""
        cfg = self.cfg
        return cfg.fast_observation and not cfg.return_frame and self.render_mode is None

    def _observe(
        self, limit_hit: bool, probed: tuple[int, Contact, NDArray[np.uint8]] | None = None
    ) -> tuple[dict, dict]:
        """Render the current world, then build obs and info.

        ``probed`` is ``(k, contact, image)`` of this very state from :meth:`probe_actions`; it
        is used when the noise index drawn now is ``k`` (the fast path gives the same bytes).
        """
        world, cfg = self._world, self.cfg
        k = int(self.np_random.integers(cfg.gelsight.noise_bank_size))
        frame, fast = None, self._fast()
        if fast and probed is not None and probed[0] == k:
            contact, image = probed[1], probed[2].copy()
        elif fast:
            contact = contact_of(world, cfg.arm, self.optics)
            image = fast_image(contact, world.camera, k, self.optics)
        else:
            contact = contact_of(world, cfg.arm, self.optics)
            frame = render_frame(contact, world.camera, k, self.optics)
            image = preprocess(frame, cfg.contact)
        rate = float(world.camera.background.contact_rate(image))
        pose = sensor_pose(world, cfg.arm)
        self._contact, self._frame = contact, frame
        obs = {"tactile": image, "joints": world.arm.as_observation()}
        info = {
            "contact_rate": rate,
            "reward_band": in_band(rate, cfg.reward),
            "penetration": contact.max_penetration,
            "contact_force": contact.force,
            "contact_area": contact.area,
            "limit_hit": limit_hit,
            "unsafe": contact.max_penetration > cfg.gelsight.unsafe_penetration,
            "sensor_pose": (pose.x * MM_PER_M, pose.z * MM_PER_M, pose.tilt),
            "surface": world.surface.kind,
            "t": world.t,
        }
        self._obs, self._info = obs, dict(info)
        if cfg.return_frame and frame is not None:
            info["frame"] = frame
        tactile = image[None].copy() if self.channel_axis else image.copy()
        return {"tactile": tactile, "joints": obs["joints"].copy()}, info

    def step(self, action: int) -> tuple[dict, float, bool, bool, dict]:
        """Execute ``action`` (0..8); return ``(obs, reward, terminated, truncated, info)``."""
        if self._world is None:
            raise RuntimeError("call reset() before step()")
        if isinstance(action, np.ndarray) and action.shape == ():
            action = action.item()
        joint_steps(action)  # validates: TypeError / ValueError with the reason
        probed = None
        if self._probe is not None and self._probe[0] is self._world:
            _, k, contacts, images = self._probe
            probed = (k, contacts[int(action)], images[int(action)])
        self._probe = None
        self._world, limit_hit = advance(self._world, int(action), self.cfg.arm)
        obs, info = self._observe(limit_hit, probed)
        rew = float(eq2_reward(info["contact_rate"], self.cfg.reward))
        return obs, rew, bool(info["unsafe"]), False, info

    # ---------------------------------------------------------- ground truth
    def probe_actions(self) -> NDArray[np.float64]:
        """The ContactRate each of the 9 actions would give from the current state.

        Uses the fast path and the camera noise the next step would draw (from a copy of the
        generator): deterministic, consumes no randomness, leaves the state as it was. With the
        fast observation path, the next :meth:`step` reuses the probed contact of its action
        (the same bytes, rendered once).

        Returns:
            Array of shape (9,), float64, ContactRate (Eq. 1) of s' for actions 0..8.
        """
        if self._world is None:
            raise RuntimeError("call reset() before probe_actions()")
        state = self.np_random.bit_generator.state  # a copy; restored after the draw
        k = int(self.np_random.integers(self.cfg.gelsight.noise_bank_size))
        self.np_random.bit_generator.state = state
        world = self._world
        poses = action_poses(world, self.cfg.arm)
        contacts = surface_contacts(poses, world.surface, world.t + 1, self.optics)
        images = fast_images(contacts, world.camera, k, self.optics)
        self._probe = (world, k, contacts, images)
        return np.asarray(world.camera.background.contact_rate(images), dtype=np.float64)

    @property
    def background_image(self) -> NDArray[np.uint8]:
        """This episode's stored no-contact image (Sec. III-A), (48, 64) uint8, read-only.

        ContactRate (Eq. 1) of every observation of the episode is computed against it; it is
        drawn with the camera at :meth:`reset`.
        """
        if self._world is None:
            raise RuntimeError("call reset() before reading the background")
        return np.asarray(self._world.camera.background.image)

    def get_state(self) -> EnvSnapshot:
        """An immutable snapshot of the exact state, the random generator's included."""
        if self._world is None:
            raise RuntimeError("call reset() before get_state()")
        obs = {"tactile": _frozen(self._obs["tactile"]), "joints": _frozen(self._obs["joints"])}
        return EnvSnapshot(
            world=self._world,
            rng_state=copy.deepcopy(self.np_random.bit_generator.state),
            obs=obs,
            info=dict(self._info),
        )

    def set_state(self, snapshot: EnvSnapshot) -> None:
        """Restore a snapshot from :meth:`get_state`; the next step is then bit-identical."""
        if not isinstance(snapshot, EnvSnapshot):
            raise TypeError(f"set_state takes an EnvSnapshot, got {type(snapshot).__name__}")
        self._world = snapshot.world
        self.np_random.bit_generator.state = copy.deepcopy(snapshot.rng_state)
        self._obs = {k: v.copy() for k, v in snapshot.obs.items()}
        self._info = dict(snapshot.info)
        self._contact = None
        self._frame = None
        self._probe = None

    # ----------------------------------------------------------------- render
    def render(self) -> NDArray[np.uint8] | None:
        """``rgb_array``: the arm and the tactile frame side by side, the state in words below.

        A 532 x 1120 RGB image: the side view of arm, sensor and surface (480 x 480) beside the
        tactile frame (480 x 640), over a band of text (penetration, force, tilt).
        """
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self._world is None:
            raise RuntimeError("call reset() before render()")
        if self._frame is None:
            if self._contact is None:
                self._contact = contact_of(self._world, self.cfg.arm, self.optics)
            self._frame = render_frame(self._contact, self._world.camera, 0, self.optics)
        return _draw_view(self._world, self._frame, self._info, self.cfg)


# Layout of the render view: drawing constants only (pixels, colours), no physics
_VIEW_H = 480
_SIDE_W = 480
_ARM_SCALE = 700.0  # px per m in the whole-arm panel
_ZOOM_SCALE = 12.0  # px per mm in the close-up of the gel
_ZOOM_HALF_WIDTH = 18.0  # mm shown each side of the sensor in the close-up
_ARM_X_MIN = -0.05  # m, left end of the surface drawn in the whole-arm panel
_PROFILE_SAMPLES = 300
_SURFACE_BGR = (60, 110, 160)
_ARM_BGR = (200, 200, 200)
_GEL_BGR = (80, 200, 80)
_TEXT_BGR = (255, 255, 255)
_TEXT_SCALE = 0.8  # OpenCV font scale: about 17 px capitals, legible at half size on a page
_CAPTION_H = 52  # px, the band of text below the two panels
_IN_BAND_BGR = (0, 220, 0)
_OUT_OF_BAND_BGR = (0, 0, 255)


def _draw_view(
    world: WorldState, frame: NDArray[np.uint8], info: dict, cfg: EnvConfig
) -> NDArray[np.uint8]:
    half = _VIEW_H // 2
    side = np.zeros((_VIEW_H, _SIDE_W, 3), dtype=np.uint8)
    q = world.arm.positions
    pts = joint_positions(q[1], q[2], q[3], cfg.arm)  # m, relative to joint 2
    pose = sensor_pose(world, cfg.arm)
    # whole arm: joint 2 at (60, 130), x right, z up
    org = np.array([60.0, 130.0])

    def to_arm_px(p: NDArray) -> tuple[int, int]:
        return int(org[0] + p[0] * _ARM_SCALE), int(org[1] - p[1] * _ARM_SCALE)

    xs = np.linspace(_ARM_X_MIN, (_SIDE_W - org[0]) / _ARM_SCALE, _PROFILE_SAMPLES)
    zs = world.surface.profile(xs * MM_PER_M + world.base_x, world.t) / MM_PER_M
    poly = np.array([to_arm_px((x, z)) for x, z in zip(xs, zs, strict=True)], np.int32)
    cv2.polylines(side, [poly], False, _SURFACE_BGR, 2)
    for a, b in itertools.pairwise(pts):
        cv2.line(side, to_arm_px(a), to_arm_px(b), _ARM_BGR, 3)
    for p in pts[:-1]:
        cv2.circle(side, to_arm_px(p), 5, _ARM_BGR, -1)
    cv2.putText(
        side,
        "youBot joints 2-5 + GelSight",
        (10, 28),
        cv2.FONT_HERSHEY_SIMPLEX,
        _TEXT_SCALE,
        _TEXT_BGR,
        2,
        cv2.LINE_AA,
    )
    # close-up of the gel against the surface, centred on the sensor
    cx, cz = pose.x * MM_PER_M, pose.z * MM_PER_M
    corg = np.array([_SIDE_W / 2, half + half / 2])

    def to_zoom_px(x: float, z: float) -> tuple[int, int]:
        return int(corg[0] + (x - cx) * _ZOOM_SCALE), int(corg[1] - (z - cz) * _ZOOM_SCALE)

    xz = np.linspace(cx - _ZOOM_HALF_WIDTH, cx + _ZOOM_HALF_WIDTH, _PROFILE_SAMPLES)
    zz = world.surface.height(xz, 0.0, world.t)
    cv2.polylines(
        side,
        [np.array([to_zoom_px(x, z) for x, z in zip(xz, zz, strict=True)], np.int32)],
        False,
        _SURFACE_BGR,
        2,
    )
    half_gel = 0.5 * cfg.gel_length * MM_PER_M  # mm
    ends = [
        to_zoom_px(cx + ui * math.cos(pose.tilt), cz + ui * math.sin(pose.tilt))
        for ui in (-half_gel, half_gel)
    ]
    cv2.line(side, ends[0], ends[1], _GEL_BGR, 3)
    cv2.line(side, (0, half), (_SIDE_W, half), _ARM_BGR, 1)
    tactile = frame.copy()
    band = info["reward_band"]
    colour = _IN_BAND_BGR if band else _OUT_OF_BAND_BGR
    cv2.putText(
        tactile,
        f"ContactRate {info['contact_rate']:.1f}",
        (10, 44),
        cv2.FONT_HERSHEY_SIMPLEX,
        1.3,
        colour,
        3,
        cv2.LINE_AA,
    )
    view = np.concatenate([side, tactile], axis=1)
    # the state in words, in a band of its own below both panels (legible when scaled down)
    caption = np.zeros((_CAPTION_H, view.shape[1], 3), dtype=np.uint8)
    text = (
        f"surface {world.surface.kind}, t = {world.t}   penetration "
        f"{info['penetration']:.3f} mm   force {info['contact_force']:.2f} N   tilt "
        f"{math.degrees(pose.tilt):.2f} deg"
    )
    cv2.putText(
        caption,
        text,
        (10, _CAPTION_H - 18),
        cv2.FONT_HERSHEY_SIMPLEX,
        _TEXT_SCALE,
        _TEXT_BGR,
        2,
        cv2.LINE_AA,
    )
    return cv2.cvtColor(np.concatenate([view, caption], axis=0), cv2.COLOR_BGR2RGB)


def env_config(values: dict[str, Any]) -> EnvConfig:
    """An :class:`EnvConfig` from plain data: ``dataclasses.asdict`` of one, or its JSON.

    Nested configs are dicts, tuples may be lists (as JSON gives them back); a missing field
    takes its default, an unknown one is a ``TypeError`` naming it, a bad value the config's
    own ``ValueError``. This is how a serialised ``EnvSpec`` (Minari's, for one) makes the
    environment again.
    """
    return from_plain(EnvConfig, values, "cfg")


for _id, _channel_axis in ((ENV_ID_V0, False), (ENV_ID, True)):
    if _id not in gym.registry:
        gym.register(
            id=_id,
            entry_point="sfdqn.env:SurfaceFollowEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs={"channel_axis": _channel_axis},
        )
