"""The RM65-B driver against a recording stand-in for the controller, with the SDK's own offline kinematics."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from graspall.config import ConfigError
from graspall.hal import RobotError, StoppedError
from real.config import BridgeConfig, CameraConfig, RealmanConfig, SafetyConfig, validate
from real.drivers.realman import RealmanDriver, use_flange
from real.safety import Refused, Safety

pytest.importorskip("Robotic_Arm")
from Robotic_Arm.rm_robot_interface import (Algo, rm_force_type_e, rm_inverse_kinematics_params_t,  # noqa: E402
                                            rm_robot_arm_model_e)
from graspall.protocol import TrialProtocol

APPROACH = TrialProtocol().approach_height_m  # the protocol's pre-grasp hover

ALGO = Algo(rm_robot_arm_model_e.RM_MODEL_RM_65_E, rm_force_type_e.RM_MODEL_RM_B_E)
HOME = [0.0, 15.0, 85.0, 0.0, 80.0, 0.0]


class RecordingArm:
    """Answers like a connected controller: joints follow the commanded poses (offline IK), calls are recorded."""

    def __init__(self, gripper_mode: int = 6):
        self.joint, self.calls, self.gripper_mode = list(HOME), [], gripper_mode
        self.codes: dict[str, int] = {}
        self.during: dict[str, callable] = {}  # call name -> side effect while it "runs"

    def _do(self, name, *args):
        self.calls.append((name, *args))
        if name in self.during:
            self.during[name]()
        return self.codes.get(name, 0)

    def _go(self, pose):
        from Robotic_Arm.rm_robot_interface import rm_inverse_kinematics_params_t
        code, q = ALGO.rm_algo_inverse_kinematics(rm_inverse_kinematics_params_t(self.joint, pose, 1))
        if code == 0:
            self.joint = list(q[:6])

    def rm_movej_p(self, pose, v, r, connect, block):
        code = self._do("movej_p", pose, v)
        self._go(pose)
        return code

    def rm_movel(self, pose, v, r, connect, block):
        code = self._do("movel", pose, v)
        self._go(pose)
        return code

    def rm_movej(self, joint, v, r, connect, block):
        self.joint = list(joint)
        return self._do("movej", joint, v)

    def rm_set_expand_pos(self, speed, pos, block):  # the rail, as the controller's extension axis
        code = self._do("rail", speed, pos)
        if code == 0:
            self.expand_pos = pos
        return code

    def rm_get_expand_state(self):
        return 0, {"pos": getattr(self, "expand_pos", 0)}

    def rm_set_gripper_release(self, speed, block, timeout):
        return self._do("release", speed)

    def rm_set_gripper_pick_on(self, speed, force, block, timeout):
        return self._do("pick_on", speed, force)

    def rm_get_gripper_state(self):
        return 0, {"mode": self.gripper_mode}

    def rm_get_current_arm_state(self):
        return 0, {"joint": self.joint, "pose": ALGO.rm_algo_forward_kinematics(self.joint, 1), "err": {}}

    def rm_set_arm_stop(self):
        return self._do("stop")

    def rm_change_tool_frame(self, name):
        self.tool = name
        return self._do("tool_frame", name)

    def rm_get_current_tool_frame(self):
        return 0, {"name": getattr(self, "tool", "Arm_Tip"), "pose": [0.0, 0.0, 0.1, 0.0, 0.0, 0.0], "payload": 0.0,
                   "x": 0.0, "y": 0.0, "z": 0.0}

    def rm_delete_robot_arm(self):
        self.deleted = True
        return 0


class StillCamera:
    def frame(self):
        return np.zeros((4, 4, 3), np.uint8), np.ones((4, 4), np.float32), np.eye(3), 0.0

    def close(self):
        pass


def make(extrinsics, arm=None, safety=None, **cfg):
    # Tub floors behind the arm (cell frame); the fake arm's poses are the flange's (no tool frame).
    rc = RealmanConfig(baskets={"top": [-0.3, -0.1, -0.3], "sock": [-0.3, 0.1, -0.3]}, **cfg)
    return RealmanDriver(rc, CameraConfig(extrinsics=extrinsics), Safety(safety or SafetyConfig()),
                         arm=arm or RecordingArm(), camera=StillCamera(), algo=ALGO)


def motions(arm):
    return [c[0] for c in arm.calls]


def test_a_pick_opens_approaches_descends_slowly_closes_and_lifts(extrinsics):
    arm = RecordingArm()
    d = make(extrinsics, arm, speed_percent=20, approach_speed_percent=5)
    r = d.pick(np.array([0.35, 0.0, 0.05]), approach_height_m=APPROACH)
    assert r.holding and len(r.joint_path) == 3
    assert motions(arm) == ["release", "movej_p", "movel", "pick_on", "movel"]
    above, at, lift = arm.calls[1][1], arm.calls[2][1], arm.calls[4][1]
    assert above[:3] == pytest.approx([0.35, 0.0, 0.17]) and arm.calls[1][2] == 20
    assert at[:3] == pytest.approx([0.35, 0.0, 0.04]) and arm.calls[2][2] == 5  # 1 cm into the cloth, slowly
    assert lift[2] == pytest.approx(0.30) and above[3:] == pytest.approx([3.14159, 0, 0])


def test_a_placement_carries_over_the_tub_and_lowers_the_garment_before_opening(extrinsics):
    arm = RecordingArm()
    d = make(extrinsics, arm, approach_speed_percent=5)
    assert d.pick(np.array([0.35, 0.0, 0.05]), APPROACH).holding
    n = len(arm.calls)
    assert d.place("top").released
    calls = arm.calls[n:]
    assert [c[0] for c in calls] == ["movel", "movej_p", "movel", "release"]
    over, down = calls[1][1], calls[2][1]
    assert over[:3] == pytest.approx([-0.3, -0.1, -0.3 + 0.6])  # carry height over the tub floor
    assert down[:3] == pytest.approx([-0.3, -0.1, -0.3 + 0.1]) and calls[2][2] == 5  # lowered slowly, then opened


def test_set_down_lowers_the_garments_back_to_the_grasp_pose_opens_and_rises_to_the_pose_above(extrinsics):
    arm = RecordingArm()
    d = make(extrinsics, arm, speed_percent=20, approach_speed_percent=5)
    assert d.pick(np.array([0.35, 0.0, 0.05]), APPROACH).holding
    n = len(arm.calls)
    d.set_down()
    calls = arm.calls[n:]
    assert [c[0] for c in calls] == ["movel", "release", "movel"]
    assert calls[0][1][:3] == pytest.approx([0.35, 0.0, 0.04]) and calls[0][2] == 5  # where it pinched, slowly
    assert calls[2][1][:3] == pytest.approx([0.35, 0.0, 0.17]) and calls[2][2] == 20  # clear above the point


def test_with_a_rail_the_carriage_rides_to_the_point_and_the_arm_reaches_relative_to_it(extrinsics):
    arm = RecordingArm()
    rail = {"travel_m": [-1.0, 1.0], "units_per_m": 1000.0, "speed_percent": 15}
    from real.config import RailDriverConfig
    d = make(extrinsics, arm, rail=RailDriverConfig(**rail))
    assert d.pick(np.array([0.35, 0.6, 0.05]), APPROACH).holding
    assert arm.calls[0] == ("rail", 15, 600)  # the carriage first, then the arm
    assert motions(arm)[1:] == ["release", "movej_p", "movel", "pick_on", "movel"]
    assert arm.calls[2][1][:3] == pytest.approx([0.35, 0.0, 0.17])  # the arm's own frame rides with the carriage
    assert d.tcp_base()[1] == pytest.approx(0.6, abs=1e-3)  # the cell frame: carriage + arm
    n = len(arm.calls)
    d.pick(np.array([0.35, 1.2, 0.05]), APPROACH)  # past the rail's end: the arm reaches 0.2 m sideways
    assert arm.calls[n] == ("rail", 15, 1000) and arm.calls[n + 2][1][1] == pytest.approx(0.2)
    cfg = BridgeConfig()
    cfg.driver.realman.rail.travel_m = [-0.5, 0.5]
    with pytest.raises(ConfigError, match="driver.realman.rail.units_per_m"):
        validate(cfg)  # a rail without its controller units is refused, not guessed
    cfg.driver.realman.rail.units_per_m = 1000.0
    cfg.safety.rail_travel_m = [-0.2, 0.2]
    with pytest.raises(ConfigError, match="safety.rail_travel_m"):
        validate(cfg)


def test_fingers_that_close_fully_hold_nothing(extrinsics):
    d = make(extrinsics, RecordingArm(gripper_mode=2))
    r = d.pick(np.array([0.35, 0.0, 0.05]), APPROACH)
    assert not r.holding and r.reason == "nothing between the fingers"


def test_a_controller_error_names_the_step_and_stops_the_sequence(extrinsics):
    arm = RecordingArm()
    arm.codes["movej_p"] = -2
    d = make(extrinsics, arm)
    with pytest.raises(RobotError, match="move above the grasp point: no reply from the controller"):
        d.pick(np.array([0.35, 0.0, 0.05]), APPROACH)
    assert motions(arm) == ["release", "movej_p"]  # never descended


def test_a_stop_during_a_move_is_a_stop_and_no_motion_follows_until_home(extrinsics):
    arm = RecordingArm()
    d = make(extrinsics, arm)
    arm.during["movej_p"] = d.stop  # the server's stop arriving while the blocking move runs
    arm.codes["movej_p"] = 1  # the controller cuts the move short
    with pytest.raises(StoppedError):
        d.pick(np.array([0.35, 0.0, 0.05]), APPROACH)
    n = len(arm.calls)
    with pytest.raises(StoppedError):
        d.place("top")
    assert len(arm.calls) == n  # nothing was sent to the arm
    d.home()
    assert motions(arm)[-1] == "movej" and not d.state()["stopped"]


def test_joint_targets_beyond_the_safety_limits_are_refused_before_moving(extrinsics):
    arm = RecordingArm()
    tight = SafetyConfig(joint_limits_deg=[178, 130, 75, 178, 128, 360])  # elbow held within 75 degrees (tubs: 73)
    d = make(extrinsics, arm, safety=tight)
    r = d.pick(np.array([0.35, 0.0, 0.05]), APPROACH)
    assert not r.holding and "joint_3" in r.reason
    assert arm.calls == []
    assert not d.pick(np.array([0.95, 0.0, 0.1]), APPROACH).holding  # beyond the reach: no IK solution, no motion
    assert arm.calls == []


def test_configuration_faults_are_named(extrinsics, tmp_path):
    with pytest.raises(RobotError, match="real.calibrate"):
        make(str(tmp_path / "missing.yaml"))
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"T_base_cam": [[1, 0], [0, 1]]}))
    with pytest.raises(RobotError, match="T_base_cam"):
        make(str(bad))
    with pytest.raises(Refused, match="max_speed_percent"):
        make(extrinsics, speed_percent=80)
    with pytest.raises(RobotError, match="baskets.top"):
        RealmanDriver(RealmanConfig(baskets={"top": [0, 1]}), CameraConfig(extrinsics=extrinsics),
                      Safety(SafetyConfig()), arm=RecordingArm(), camera=StillCamera(), algo=ALGO)
    cfg = BridgeConfig()
    cfg.driver.realman.speed_percent = 70
    with pytest.raises(ConfigError, match="driver.realman.speed_percent"):
        validate(cfg)
    cfg = BridgeConfig()
    cfg.driver.realman.grasp_depth_m = 0.2  # 20 cm into the sofa under the cloth
    with pytest.raises(ConfigError, match=r"driver.realman.grasp_depth_m: must be in \[0, 0.05\] m"):
        validate(cfg)


def test_a_basket_the_arm_cannot_serve_is_refused_when_the_driver_is_made(extrinsics):
    from real.config import RailDriverConfig
    arm = RecordingArm()
    with pytest.raises(RobotError, match=r"driver.realman.baskets.far: .*no inverse-kinematics solution"):
        RealmanDriver(RealmanConfig(baskets={"top": [-0.3, -0.1, -0.3], "far": [-1.2, 0.0, -0.3]}),
                      CameraConfig(extrinsics=extrinsics), Safety(SafetyConfig()), arm=arm, camera=StillCamera(),
                      algo=ALGO)
    assert arm.calls == []  # refused before the arm was asked to do anything
    assert arm.deleted  # and the connection closed behind the refusal
    tight = SafetyConfig(joint_limits_deg=[178, 30, 135, 178, 128, 360])  # the shoulder cannot lean back to a tub
    with pytest.raises(RobotError, match=r"driver.realman.baskets.top: .*joint_2"):
        make(extrinsics, safety=tight)
    # A tub along the rail is served from the carriage level with it; past the rail's end it is not.
    rail = RailDriverConfig(travel_m=[-1.0, 1.0], units_per_m=1000.0)
    RealmanDriver(RealmanConfig(baskets={"top": [-0.3, 0.9, -0.3]}, rail=rail), CameraConfig(extrinsics=extrinsics),
                  Safety(SafetyConfig()), arm=RecordingArm(), camera=StillCamera(), algo=ALGO)
    with pytest.raises(RobotError, match=r"driver.realman.baskets.top: .*rail.travel_m \[-1.0, 1.0\]"):
        RealmanDriver(RealmanConfig(baskets={"top": [-0.3, 2.0, -0.3]}, rail=rail),
                      CameraConfig(extrinsics=extrinsics), Safety(SafetyConfig()), arm=RecordingArm(),
                      camera=StillCamera(), algo=ALGO)


def test_the_tool_frame_is_selected_at_connect_and_the_offline_solver_uses_it(extrinsics):
    pose = [0.35, 0.0, 0.1, 3.14159, 0.0, 0.0]
    q_flange = np.deg2rad(ALGO.rm_algo_inverse_kinematics(rm_inverse_kinematics_params_t(HOME, pose, 1))[1][:6])
    arm = RecordingArm()
    rc = RealmanConfig(baskets={"top": [-0.3, -0.1, -0.3]}, tool_frame="gripper")
    try:
        d = RealmanDriver(rc, CameraConfig(extrinsics=extrinsics), Safety(SafetyConfig()), arm=arm,
                          camera=StillCamera(), algo=ALGO)
        assert arm.calls == [("tool_frame", "gripper")]
        # the solver now places the tool 0.1 m beyond the flange: the same pose needs other joints
        q_tool = d._plan([pose])[0]
        assert np.max(np.abs(np.array(q_tool) - q_flange)) > np.deg2rad(5)
    finally:  # the SDK's offline solver keeps one tool frame per process: give the other tests the flange back
        use_flange(ALGO)
