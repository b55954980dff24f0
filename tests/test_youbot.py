import math

import numpy as np
import pytest

from sfdqn.sim.youbot import (
    ArmConfig,
    ArmState,
    apply_action,
    forward_kinematics,
    joint_positions,
    sensor_displacement_per_step,
)

CFG = ArmConfig()
L1, L2, L3 = 0.155, 0.135, 0.130 + 0.05


def test_candle_pose_points_straight_up():
    pose = forward_kinematics(0.0, 0.0, 0.0, CFG)
    assert pose.x == pytest.approx(0.0, abs=1e-12)
    assert pose.z == pytest.approx(L1 + L2 + L3)
    assert pose.tilt == pytest.approx(math.pi)


def test_arm_stretched_forward():
    pose = forward_kinematics(math.pi / 2, 0.0, 0.0, CFG)
    assert pose.x == pytest.approx(L1 + L2 + L3)
    assert pose.z == pytest.approx(0.0, abs=1e-12)
    assert pose.tilt == pytest.approx(math.pi / 2)


def test_right_angle_elbow_by_hand():
    # link 1 up, link 2 forward, last link down: tip at (L2, L1 - L3), gel facing down
    pose = forward_kinematics(0.0, math.pi / 2, math.pi / 2, CFG)
    assert pose.x == pytest.approx(L2)
    assert pose.z == pytest.approx(L1 - L3)
    assert pose.tilt == pytest.approx(0.0, abs=1e-12)


def test_nominal_pose_faces_down():
    pose = forward_kinematics(CFG.q2, CFG.q3_nominal, CFG.q4_nominal, CFG)
    x = L1 * math.sin(0.6) + L2 * math.sin(1.9)
    z = L1 * math.cos(0.6) + L2 * math.cos(1.9) - L3
    assert (pose.x, pose.z) == pytest.approx((x, z))
    assert pose.tilt == pytest.approx(0.0, abs=1e-12)


def test_joint_positions_end_at_the_gel():
    pts = joint_positions(CFG.q2, CFG.q3_nominal, CFG.q4_nominal, CFG)
    pose = forward_kinematics(CFG.q2, CFG.q3_nominal, CFG.q4_nominal, CFG)
    assert pts.shape == (5, 2)
    assert pts[-1] == pytest.approx([pose.x, pose.z])
    lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert lengths == pytest.approx([0.155, 0.135, 0.130, 0.05])


def test_actions_move_joints_3_and_4_by_delta():
    arm = ArmState.at(CFG.q3_nominal, CFG.q4_nominal, CFG)
    for action, (d3, d4) in {0: (-1, -1), 4: (0, 0), 5: (0, 1), 8: (1, 1)}.items():
        nxt, hit = apply_action(arm, action, CFG)
        assert not hit
        assert nxt.positions[2] - arm.positions[2] == pytest.approx(d3 * CFG.delta)
        assert nxt.positions[3] - arm.positions[3] == pytest.approx(d4 * CFG.delta)
        assert nxt.positions[[0, 1, 4]] == pytest.approx(arm.positions[[0, 1, 4]])
        assert nxt.velocities[3] == pytest.approx(d4 * CFG.delta / CFG.control_period)


def test_limits_clip_and_report():
    upper4 = CFG.joint_upper[3]
    arm = ArmState.at(CFG.q3_nominal, upper4 - CFG.delta / 2, CFG)
    nxt, hit = apply_action(arm, 5, CFG)  # joint 4 forward
    assert hit
    assert nxt.positions[3] == upper4
    nxt, hit = apply_action(arm, 3, CFG)  # joint 4 backward: fine
    assert not hit


def test_paper_step_respects_velocity_limit():
    cfg = ArmConfig.paper()
    assert cfg.delta == 0.2
    arm = ArmState.at(cfg.q3_nominal, cfg.q4_nominal, cfg)
    nxt, _ = apply_action(arm, 8, cfg)
    assert np.max(np.abs(nxt.velocities)) == pytest.approx(cfg.velocity_limit)


def test_delta_in_millimetres():
    moves = sensor_displacement_per_step(CFG)
    _, dz3, dtilt3 = moves["joint 3"]
    # joint 3 lifts/lowers the sensor by the horizontal lever joint 3 -> gel (~0.128 m)
    assert abs(dz3) == pytest.approx(L2 * math.sin(1.9) * CFG.delta * 1000, rel=1e-3)
    assert dtilt3 == pytest.approx(-CFG.delta * 1000)
    paper = sensor_displacement_per_step(ArmConfig.paper())
    assert abs(paper["joint 3"][1]) > 10  # centimetres: the DESIGN caveat


def test_bad_inputs():
    arm = ArmState.at(CFG.q3_nominal, CFG.q4_nominal, CFG)
    with pytest.raises(ValueError, match=r"0\.\.8"):
        apply_action(arm, 9, CFG)
    with pytest.raises(TypeError):
        apply_action(arm, 1.5, CFG)
    with pytest.raises(ValueError, match="outside the limits"):
        ArmState.at(10.0, 0.0, CFG)
    with pytest.raises(ValueError, match="finite"):
        ArmState.at(float("nan"), 0.0, CFG)
    with pytest.raises(ValueError, match="delta"):
        ArmConfig(delta=-0.1)
    with pytest.raises(ValueError, match="limits"):
        ArmConfig(q2=3.0)
