"""The RM65-B kinematics: forward kinematics agrees with Realman's SDK; top-down IK reaches and refuses correctly."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sim.rm65b import JOINT_LIMITS, UnreachableError, forward_kinematics, pose_to_sdk, solve_top_down

Algo = pytest.importorskip("Robotic_Arm.rm_robot_interface", reason="Realman SDK (robotic-arm) not installed")


def test_forward_kinematics_matches_the_realman_sdk():
    sdk = Algo.Algo(Algo.rm_robot_arm_model_e.RM_MODEL_RM_65_E, Algo.rm_force_type_e.RM_MODEL_RM_B_E)
    rng = np.random.default_rng(0)
    worst_mm, worst_deg = 0.0, 0.0
    for _ in range(300):
        q = rng.uniform(-JOINT_LIMITS, JOINT_LIMITS)
        ours = forward_kinematics(q)
        theirs = sdk.rm_algo_forward_kinematics(np.rad2deg(q).tolist(), flag=1)
        worst_mm = max(worst_mm, 1000 * float(np.linalg.norm(ours[:3, 3] - np.array(theirs[:3]))))
        r_theirs = Rotation.from_euler("xyz", theirs[3:6])
        worst_deg = max(worst_deg, float(np.rad2deg((Rotation.from_matrix(ours[:3, :3]).inv() * r_theirs).magnitude())))
    assert worst_mm < 1.0 and worst_deg < 0.1, f"FK differs from the SDK by {worst_mm:.3f} mm, {worst_deg:.3f} deg"


def test_zero_pose_is_straight_up():
    T = forward_kinematics(np.zeros(6))
    assert T[:3, 3] == pytest.approx([0, 0, 0.8505], abs=1e-4)
    assert len(pose_to_sdk(T)) == 6


def test_top_down_ik_reaches_points_across_the_workspace():
    home = np.deg2rad([0, -30, -60, 0, -80, 0])
    points = [np.array([r * np.cos(a), r * np.sin(a), z]) for r in (0.25, 0.35, 0.42)
              for a in np.linspace(-np.pi, np.pi, 8, endpoint=False) for z in (-0.05, 0.05)]
    for p in points:
        sol = solve_top_down(p, home)
        T = forward_kinematics(sol.q, tcp=True)
        assert np.linalg.norm(T[:3, 3] - p) < 0.002, p
        assert T[:3, 2] @ np.array([0, 0, -1.0]) > np.cos(np.deg2rad(1.0)), "gripper not pointing down"
        assert np.all(np.abs(sol.q) <= JOINT_LIMITS + 1e-9)


@pytest.mark.parametrize("point,why", [
    ([0.9, 0.0, 0.0], "beyond the arm's reach"),
    ([0.5, 0.2, -0.1], "no top-down grasp"),  # within reach, but not with the wrist above it
])
def test_unreachable_targets_are_refused_with_the_target_named(point, why):
    with pytest.raises(UnreachableError, match=why) as info:
        solve_top_down(np.array(point), np.zeros(6))
    assert str(point[0]) in str(info.value)


def test_urdf_in_pybullet_moves_like_the_kinematic_table(tmp_path):
    import pybullet
    from pybullet_utils.bullet_client import BulletClient
    from sim.rm65b import write_urdf
    c = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        arm = c.loadURDF(str(write_urdf(tmp_path / "rm65b.urdf")), useFixedBase=True)
        names = {c.getJointInfo(arm, i)[1].decode(): i for i in range(c.getNumJoints(arm))}
        links = {c.getJointInfo(arm, i)[12].decode(): i for i in range(c.getNumJoints(arm))}
        arm_joints = [names[f"joint_{k}"] for k in range(1, 7)]
        limits = [c.getJointInfo(arm, j)[8:10] for j in arm_joints]
        assert np.allclose([hi for _, hi in limits], JOINT_LIMITS, atol=1e-5)
        rng = np.random.default_rng(1)
        for _ in range(50):
            q = rng.uniform(-JOINT_LIMITS, JOINT_LIMITS)
            for j, v in zip(arm_joints, q):
                c.resetJointState(arm, j, v)
            pos, orn = c.getLinkState(arm, links["link_6"], computeForwardKinematics=True)[4:6]
            T = forward_kinematics(q)
            assert np.allclose(pos, T[:3, 3], atol=1e-5)
            assert np.allclose(np.array(c.getMatrixFromQuaternion(orn)).reshape(3, 3), T[:3, :3], atol=1e-5)
            tcp = c.getLinkState(arm, links["tcp"], computeForwardKinematics=True)[4]
            assert np.allclose(tcp, forward_kinematics(q, tcp=True)[:3, 3], atol=1e-5)
    finally:
        c.disconnect()
