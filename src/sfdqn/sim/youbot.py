"""The KUKA youBot arm with a GelSight sensor as end effector (Sec. III-B, IV-A). Chapter 3.

The paper drives joints 3 and 4 of the youBot's 5-joint arm; both are pitch joints in the arm's
vertical plane, as is joint 2. Joints 1 (base yaw) and 5 (wrist roll) stay fixed, so the arm is a
planar chain of three links in the (x, z) plane, x pointing along the mobile base's direction of
travel and z up, with the sensor rigidly mounted at the tip.

Angles follow the youBot's "candle" convention: with all joints at zero every link points straight
up. Link ``k`` points at the absolute angle ``phi_k`` from the vertical, positive towards +x::

    phi_1 = q2,  phi_2 = q2 + q3,  phi_3 = q2 + q3 + q4
    tip   = base + L1 (sin phi_1, cos phi_1) + L2 (sin phi_2, cos phi_2)
                 + (L3 + Ls) (sin phi_3, cos phi_3)

The gel faces along the last link. It faces straight down at ``phi_3 = pi``; its tilt, the angle
of the gel plane against the horizontal (positive when the gel's +x end is higher), is
``tilt = pi - phi_3``.

Each of the 9 actions (:func:`sfdqn.actions.joint_steps`) moves joints 3 and 4 by ``-delta``, 0 or
``+delta``; targets beyond the joint limits are clipped and reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from sfdqn.actions import joint_steps
from sfdqn.config import check_reals, check_tuple

__all__ = [
    "MM_PER_M",
    "NUM_JOINTS",
    "ArmConfig",
    "ArmState",
    "SensorPose",
    "apply_action",
    "forward_kinematics",
    "joint_positions",
    "sensor_displacement_per_step",
]

NUM_JOINTS: int = 5
"""The youBot arm's 5 joints (Sec. IV-A)."""

MM_PER_M: float = 1000.0
"""Unit conversion."""

_MRAD_PER_RAD = 1000.0


@dataclass(frozen=True)
class ArmConfig:
    """Geometry, limits and action step of the youBot arm. Chapter 3.

    Attributes:
        link_2_3: Distance joint 2 -> joint 3, m. Public youBot description (DESIGN.md): 0.155.
        link_3_4: Distance joint 3 -> joint 4, m. Public youBot description: 0.135.
        link_4_5: Distance joint 4 -> joint 5, m. Public youBot description: 0.130.
        sensor_length: Distance joint 5 -> gel surface, m. Assumption: 0.05, the length of a
            GelSight sensor body with its mount (the paper gives none).
        joint_lower: Lower limits of joints 1..5, rad. youBot description: -169, -65, -151,
            -102.5, -167.5 deg.
        joint_upper: Upper limits of joints 1..5, rad. youBot description: +169, +90, +146,
            +102.5, +167.5 deg.
        velocity_limit: Joint speed limit, rad/s. youBot description: pi/2.
        q1: Fixed angle of joint 1, rad. Assumption: 0 (arm plane along the travel direction).
        q2: Fixed angle of joint 2, rad. Assumption: 0.6, leaning the arm forward so that link
            3-4 is near horizontal in the nominal pose and joint 3 mostly lifts the sensor.
        q5: Fixed angle of joint 5, rad. Assumption: 0 (no roll of the sensor).
        q3_nominal: Nominal angle of joint 3, rad. Assumption: 1.3 (link 3-4 at 1.9 rad from
            the vertical, slightly below horizontal).
        q4_nominal: Nominal angle of joint 4, rad. Assumption: ``pi - 1.9``, so that the gel faces
            straight down in the nominal pose.
        delta: Angular shift of one action, rad. Sec. III-B: "0.2 rad by default, adjustable".
            Assumption (default 0.0003): 0.2 rad moves the sensor by several centimetres while
            the simulated gel goes from first touch to the band within ~0.5 mm; see
            :meth:`paper` and the deviations chapter. With this default a joint-3 step moves
            the sensor by about 0.04 mm vertically, about 1/3 of the band's width in
            penetration.
        control_period: Time between two actions, s. Assumption: 0.1 (10 actions per second;
            the paper says the speed limit comes from "the number of predicted actions per
            second" without the number).
        position_noise: Standard deviation, rad, of the position error that each executed
            action leaves in joints 3 and 4 (independent normal errors, drawn per control step
            and the same whatever the action: an error of the actuator, not of the command).
            Assumption: 0, exact position control (the paper gives no figure). A real arm
            positions no better than its encoders: the youBot driver's configuration
            (``youbot_driver``, ``config/youbot-manipulator.cfg``) gives 4000 ticks per motor
            turn and gear ratios of 1:100 (joint 3) and 1:71 (joint 4), one tick 1.6e-5 and
            2.2e-5 rad; gear backlash and the position controller add more, and no reachable
            data sheet states the arm's repeatability. Chapter 10 maps 2e-5 (the encoder tick),
            1e-4 and 3e-4 rad (one default step).
    """

    link_2_3: float = 0.155
    link_3_4: float = 0.135
    link_4_5: float = 0.130
    sensor_length: float = 0.05
    joint_lower: tuple[float, float, float, float, float] = (
        math.radians(-169.0),
        math.radians(-65.0),
        math.radians(-151.0),
        math.radians(-102.5),
        math.radians(-167.5),
    )
    joint_upper: tuple[float, float, float, float, float] = (
        math.radians(169.0),
        math.radians(90.0),
        math.radians(146.0),
        math.radians(102.5),
        math.radians(167.5),
    )
    velocity_limit: float = math.pi / 2
    q1: float = 0.0
    q2: float = 0.6
    q5: float = 0.0
    q3_nominal: float = 1.3
    q4_nominal: float = math.pi - 1.9
    delta: float = 0.0003
    control_period: float = 0.1
    position_noise: float = 0.0

    def __post_init__(self) -> None:
        lengths = ("link_2_3", "link_3_4", "link_4_5", "sensor_length")
        check_reals(self, *lengths, "control_period", "velocity_limit", low=0.0, low_open=True)
        check_reals(self, "delta", low=0.0, high=math.pi, low_open=True)
        check_reals(self, "position_noise", low=0.0, high=0.1)  # 0.1 rad: 6 degrees a step
        check_tuple(self, "joint_lower", "real", length=NUM_JOINTS)
        check_tuple(self, "joint_upper", "real", length=NUM_JOINTS)
        if any(lo >= hi for lo, hi in zip(self.joint_lower, self.joint_upper, strict=True)):
            raise ValueError("ArmConfig: each lower joint limit must be below its upper limit")
        names = ("q1", "q2", "q3_nominal", "q4_nominal", "q5")
        check_reals(self, *names)
        for i, name in enumerate(names):
            q = getattr(self, name)
            if not self.joint_lower[i] <= q <= self.joint_upper[i]:
                raise ValueError(
                    f"ArmConfig.{name}: joint {i + 1} angle {q} lies outside its limits "
                    f"[{self.joint_lower[i]:.3f}, {self.joint_upper[i]:.3f}] rad"
                )

    @classmethod
    def paper(cls) -> ArmConfig:
        """The paper's action step, delta = 0.2 rad (Sec. III-B)."""
        return cls(delta=0.2)

    @property
    def lower(self) -> NDArray[np.float64]:
        """Lower joint limits, shape (5,), rad."""
        return np.asarray(self.joint_lower, dtype=np.float64)

    @property
    def upper(self) -> NDArray[np.float64]:
        """Upper joint limits, shape (5,), rad."""
        return np.asarray(self.joint_upper, dtype=np.float64)


class SensorPose(NamedTuple):
    """Pose of the gel in the arm's plane, relative to the axis of joint 2.

    Attributes:
        x: Horizontal position of the gel centre along the travel direction, m.
        z: Height of the gel centre, m.
        tilt: Angle of the gel plane against the horizontal, rad, positive when its +x end is
            higher (``pi - phi_3``).
    """

    x: float
    z: float
    tilt: float


@dataclass(frozen=True)
class ArmState:
    """Joint positions and velocities of the youBot arm.

    Sec. III-B: "the angular and velocity values of each joint".

    Attributes:
        positions: Joints 1..5, shape (5,), rad.
        velocities: Joints 1..5, shape (5,), rad/s.
    """

    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]

    def __post_init__(self) -> None:
        for name in ("positions", "velocities"):
            arr = np.array(getattr(self, name), dtype=np.float64)
            if arr.shape != (NUM_JOINTS,):
                raise ValueError(f"ArmState.{name} must have shape (5,), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"ArmState.{name} contains NaN or infinite values")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def at(cls, q3: float, q4: float, cfg: ArmConfig) -> ArmState:
        """The arm at rest with joints 3 and 4 at ``q3``, ``q4`` and the others fixed."""
        q = np.array([cfg.q1, cfg.q2, q3, q4, cfg.q5], dtype=np.float64)
        if not np.all(np.isfinite(q)):
            raise ValueError(f"joint angles must be finite, got q3={q3}, q4={q4}")
        if np.any(q < cfg.lower) or np.any(q > cfg.upper):
            raise ValueError(
                f"joint angles q3={q3}, q4={q4} lie outside the limits "
                f"joint 3 [{cfg.joint_lower[2]:.3f}, {cfg.joint_upper[2]:.3f}], "
                f"joint 4 [{cfg.joint_lower[3]:.3f}, {cfg.joint_upper[3]:.3f}] rad"
            )
        return cls(q, np.zeros(NUM_JOINTS))

    def as_observation(self) -> NDArray[np.float32]:
        """Positions then velocities of joints 1..5, shape (10,), float32."""
        return np.concatenate([self.positions, self.velocities]).astype(np.float32)


def forward_kinematics(q2: float, q3: float, q4: float, cfg: ArmConfig) -> SensorPose:
    """Pose of the gel centre for joint angles ``q2, q3, q4`` (rad), relative to joint 2's axis.

    Args:
        q2: Joint 2 angle, rad.
        q3: Joint 3 angle, rad.
        q4: Joint 4 angle, rad.
        cfg: Link lengths.

    Returns:
        The sensor pose (x, z in m; tilt in rad).
    """
    phi1 = q2
    phi2 = q2 + q3
    phi3 = q2 + q3 + q4
    last = cfg.link_4_5 + cfg.sensor_length
    x = cfg.link_2_3 * math.sin(phi1) + cfg.link_3_4 * math.sin(phi2) + last * math.sin(phi3)
    z = cfg.link_2_3 * math.cos(phi1) + cfg.link_3_4 * math.cos(phi2) + last * math.cos(phi3)
    return SensorPose(x=x, z=z, tilt=math.pi - phi3)


def joint_positions(q2: float, q3: float, q4: float, cfg: ArmConfig) -> NDArray[np.float64]:
    """Positions of joints 2, 3, 4, 5 and the gel centre in the arm plane, shape (5, 2), m.

    Used to draw the side view.
    """
    phis = (q2, q2 + q3, q2 + q3 + q4)
    lengths = (cfg.link_2_3, cfg.link_3_4, cfg.link_4_5)
    pts = [np.zeros(2)]
    for phi, length in zip(phis, lengths, strict=True):
        pts.append(pts[-1] + length * np.array([math.sin(phi), math.cos(phi)]))
    pts.append(pts[-1] + cfg.sensor_length * np.array([math.sin(phis[2]), math.cos(phis[2])]))
    return np.stack(pts)


def apply_action(
    state: ArmState, action: int, cfg: ArmConfig, error: tuple[float, float] = (0.0, 0.0)
) -> tuple[ArmState, bool]:
    """Execute one of the 9 actions (Sec. III-B) as a position command.

    Joint 3 moves by ``s3 * delta`` and joint 4 by ``s4 * delta`` (signs from
    :func:`sfdqn.actions.joint_steps`), plus the actuator's position ``error`` (rad, joints 3
    and 4; :attr:`ArmConfig.position_noise`); targets beyond a limit are clipped to it. The move
    takes one control period, or longer if that would exceed the joint speed limit; the velocity
    is the mean speed of the move.

    Args:
        state: The arm before the action.
        action: Integer in 0..8.
        cfg: Step size, limits, control period.
        error: Position error of joints 3 and 4 after the move, rad; none by default.

    Returns:
        The arm after the action and whether a joint limit clipped the move.
    """
    s3, s4 = joint_steps(action)
    target = state.positions.copy()
    target[2] += s3 * cfg.delta + error[0]
    target[3] += s4 * cfg.delta + error[1]
    clipped = np.clip(target, cfg.lower, cfg.upper)
    limit_hit = bool(np.any(clipped != target))
    move = clipped - state.positions
    duration = max(cfg.control_period, float(np.max(np.abs(move))) / cfg.velocity_limit)
    return ArmState(clipped, move / duration), limit_hit


def sensor_displacement_per_step(cfg: ArmConfig) -> dict[str, tuple[float, float, float]]:
    """What one action step means at the sensor, from the nominal pose (chapter 3).

    Returns:
        For ``"joint 3"`` and ``"joint 4"``: the change ``(dx, dz, dtilt)`` of the sensor pose
        (mm, mm, mrad) when that joint moves by ``+delta``.
    """
    base = forward_kinematics(cfg.q2, cfg.q3_nominal, cfg.q4_nominal, cfg)
    out = {}
    for name, (d3, d4) in {"joint 3": (cfg.delta, 0.0), "joint 4": (0.0, cfg.delta)}.items():
        p = forward_kinematics(cfg.q2, cfg.q3_nominal + d3, cfg.q4_nominal + d4, cfg)
        out[name] = (
            (p.x - base.x) * MM_PER_M,
            (p.z - base.z) * MM_PER_M,
            (p.tilt - base.tilt) * _MRAD_PER_RAD,
        )
    return out
