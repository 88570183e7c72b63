"""The RM65-B through Realman's official SDK (PyPI ``robotic-arm``), with an RGB-D camera beside it.

Units at the SDK boundary follow docs/rm65b.md: joints in degrees, poses as
``[x, y, z (m), rx, ry, rz (rad)]`` of the tool frame (set the gripper's tool frame on the
controller, or name it in ``driver.realman.tool_frame``), speeds in percent, gripper
values 1-1000. Every joint target is solved offline with the SDK's own inverse
kinematics and passed through the server's safety check before the arm is asked to move;
each tub's carry and release poses are checked that way when the driver is made.
A pick closes the gripper under force control; something is held when the fingers stop
on it (gripper mode 6) rather than closing fully. ``stop`` calls the controller's fastest
stop; the driver then refuses motion until ``home``.

Points arrive in the cell frame (docs/cell.md): with a rail (``driver.realman.rail``) the
driver first drives the carriage, as the controller's extension axis, to the point's
position along the rail (within its travel), then solves the arm for the point relative
to the carriage. A placement rides to the tub, carries the garment over it and lowers it
until the cloth rests on the tub floor before the gripper opens.
"""
from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import yaml

from graspall.hal import (Observation, PickResult, PlaceResult, RobotError, StoppedError, UnknownBasketError,
                          carriage_for)
from real.config import CameraConfig, RealmanConfig
from real.drivers import Driver
from real.safety import Refused, Safety

RETURN_CODES = {1: "the controller refused the command (bad parameter or arm state)", -1: "sending to the controller failed",
                -2: "no reply from the controller (receive failed or timed out)", -3: "the controller's reply could not be parsed",
                -4: "device check failed", -5: "single-thread mode timed out"}
GRIPPER_STOPPED_ON_OBJECT = 6  # rm_gripper_state_t.mode: closing stopped by force control
# The controller's system error codes (docs/realman_json.md, "Error codes"), as the arm state reports them.
CONTROLLER_ERRORS = {
    0x1001: "joint communication fault", 0x1002: "the target angle is beyond a joint's limit",
    0x1003: "the target cannot be reached (a singularity)", 0x1004: "real-time kernel communication fault",
    0x1005: "joint bus fault", 0x1006: "planning kernel fault", 0x1007: "a joint over speed",
    0x1008: "the tool interface board does not answer", 0x1009: "over the speed limit",
    0x100A: "over the acceleration limit", 0x100B: "a joint brake did not open", 0x100C: "over speed while dragged",
    0x100D: "the arm collided", 0x100E: "no such work frame", 0x100F: "no such tool frame",
    0x1010: "a joint lost its enable", 0x1011: "arc planning fault", 0x1012: "self-collision",
    0x1013: "the electronic fence was hit", 0x1014: "beyond a joint's soft limit", 0x2001: "gripper fault",
    0x2002: "dexterous hand fault", 0x2003: "six-axis force sensor fault", 0x2004: "one-axis force sensor fault",
    0x2005: "output current fault", 0x5003: "controller over temperature", 0x5005: "controller over current",
    0x5006: "controller under current", 0x5007: "controller over voltage", 0x5008: "controller under voltage",
    0x5009: "the real-time layer does not answer",
}


def use_flange(algo) -> None:
    """Set the SDK's offline solver back to the flange (no tool). Its tool frame is one per process."""
    from Robotic_Arm.rm_robot_interface import rm_frame_t
    algo.rm_algo_set_toolframe(rm_frame_t("Arm_Tip", [0.0] * 6, 0.0, 0.0, 0.0, 0.0))


def describe(code: int) -> str:
    return RETURN_CODES.get(code, f"unknown return code {code}")


def describe_controller_error(code: int) -> str:
    """A controller error code in words, e.g. '0x1002 (the target angle is beyond a joint's limit)'."""
    return f"0x{code:04X} ({CONTROLLER_ERRORS.get(code, 'an error code this driver does not know')})"


def load_extrinsics(path: str | Path) -> np.ndarray:
    """T_base_cam (4, 4) from the file ``python -m real.calibrate`` writes."""
    p = Path(path)
    if not p.is_file():
        raise RobotError(f"camera extrinsics {p} not found: calibrate first with python -m real.calibrate")
    data = yaml.safe_load(p.read_text()) or {}
    T = np.array(data.get("T_base_cam", []), dtype=float)
    if T.shape != (4, 4) or not np.allclose(T[3], [0, 0, 0, 1]) or not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-4):
        raise RobotError(f"{p}: field 'T_base_cam' must be a 4 x 4 rigid transform, got {data.get('T_base_cam')!r}")
    return T


def _sdk_arm(cfg: RealmanConfig):
    from Robotic_Arm.rm_robot_interface import RoboticArm, rm_thread_mode_e
    arm = RoboticArm(rm_thread_mode_e.RM_TRIPLE_MODE_E)
    handle = arm.rm_create_robot_arm(cfg.ip, cfg.port)
    if handle.id == -1:
        raise RobotError(f"cannot reach the RM65-B controller at {cfg.ip}:{cfg.port} (driver.realman.ip / port)")
    return arm


def _sdk_algo():
    from Robotic_Arm.rm_robot_interface import Algo, rm_force_type_e, rm_robot_arm_model_e
    return Algo(rm_robot_arm_model_e.RM_MODEL_RM_65_E, rm_force_type_e.RM_MODEL_RM_B_E)


class RealmanDriver(Driver):
    name = "realman"

    def __init__(self, cfg: RealmanConfig, camera_cfg: CameraConfig, safety: Safety, arm=None, camera=None, algo=None):
        self.cfg, self.safety = cfg, safety
        for key in ("speed_percent", "approach_speed_percent"):
            safety.check_speed(getattr(cfg, key))
        self._baskets = {name: self._basket_point(name, p) for name, p in cfg.baskets.items()}
        if not self._baskets:
            raise RobotError("driver.realman.baskets is empty: give each category's release point [x, y, z] (base frame, m)")
        self.T_base_cam = load_extrinsics(camera_cfg.extrinsics)
        self.arm = arm if arm is not None else _sdk_arm(cfg)
        self.algo = algo if algo is not None else _sdk_algo()
        if camera is None:
            from real.drivers.camera import make_camera
            camera = make_camera(camera_cfg)
        self.camera = camera
        self._stopped = threading.Event()
        self._last_pick: dict[str, list[float]] | None = None  # its poses above and at the point (set_down)
        if cfg.tool_frame:
            self._ok(self.arm.rm_change_tool_frame(cfg.tool_frame), f"select tool frame '{cfg.tool_frame}'")
            self._use_tool_frame()
        try:
            self._check_baskets()
        except RobotError:
            self.close()  # the connection and the camera are not left open behind the refusal
            raise

    def _check_baskets(self) -> None:
        """Refuse, before the arm is asked to move, a tub it cannot carry a garment over and lower it into.

        A placement goes to ``carry_height_m`` over the tub's floor and down to ``release_above_floor_m``
        with the carriage level with the tub (``carriage_for``); both poses are solved offline from the
        home joints and checked against the safety limits, as every motion is, so a basket beyond the
        arm's reach is named when the cell is set up, not after a garment has been picked for it.
        """
        c = self.cfg
        home = np.deg2rad(c.home_joints_deg)
        for name, floor_cell in self._baskets.items():
            _, floor = carriage_for(floor_cell, tuple(c.rail.travel_m))
            try:
                self._plan([self._pose(floor + [0, 0, c.carry_height_m]),
                            self._pose(floor + [0, 0, c.release_above_floor_m])], seed=home)
            except Refused as exc:
                raise RobotError(
                    f"driver.realman.baskets.{name}: the arm cannot carry a garment over the tub floor at "
                    f"{np.round(floor_cell, 3).tolist()} (cell frame) and lower it in ({exc}); allowed: a floor point "
                    f"whose poses carry_height_m ({c.carry_height_m} m) and release_above_floor_m "
                    f"({c.release_above_floor_m} m) above it the arm reaches within the safety limits, "
                    f"the carriage within rail.travel_m {c.rail.travel_m}") from exc

    def _use_tool_frame(self) -> None:
        """Give the offline solver the controller's tool frame, so that every joint target it checks against the
        safety limits is the one the controller will move to (poses are then the tool's, not the flange's)."""
        code, frame = self.arm.rm_get_current_tool_frame()
        self._ok(code, f"read tool frame '{self.cfg.tool_frame}'")
        if frame.get("name") != self.cfg.tool_frame:
            raise RobotError(f"the controller reports tool frame {frame.get('name')!r} after selecting "
                             f"{self.cfg.tool_frame!r} (driver.realman.tool_frame)")
        from Robotic_Arm.rm_robot_interface import rm_frame_t
        self.algo.rm_algo_set_toolframe(rm_frame_t(frame["name"], frame["pose"], frame.get("payload", 0.0),
                                                   frame.get("x", 0.0), frame.get("y", 0.0), frame.get("z", 0.0)))

    @staticmethod
    def _basket_point(name: str, p) -> np.ndarray:
        if not isinstance(p, (list, tuple)) or len(p) != 3 or not all(isinstance(x, (int, float)) for x in p):
            raise RobotError(f"driver.realman.baskets.{name}: expected [x, y, z] metres, got {p!r}")
        return np.array(p, dtype=float)

    # --- the interface -------------------------------------------------------------------------------
    @property
    def baskets(self) -> list[str]:
        return list(self._baskets)

    @property
    def workspace(self) -> tuple[np.ndarray, np.ndarray] | None:
        c = self.cfg
        if c.workspace_min_m is None or c.workspace_max_m is None:
            return None
        return np.array(c.workspace_min_m, float), np.array(c.workspace_max_m, float)

    def observe(self) -> Observation:
        rgb, depth, K, stamp = self.camera.frame()
        return Observation(rgb, depth, K, self.T_base_cam.copy(), stamp)

    def pick(self, point_base: np.ndarray, approach_height_m: float) -> PickResult:
        self._check_running()
        s, p = carriage_for(np.asarray(point_base, dtype=float), tuple(self.cfg.rail.travel_m))
        poses = {"above": self._pose(p + [0, 0, approach_height_m]), "at": self._pose(p - [0, 0, self.cfg.grasp_depth_m]),
                 "lift": self._pose(p + [0, 0, self.cfg.lift_height_m])}
        try:
            path = self._plan(list(poses.values()))
        except Refused as exc:
            return PickResult(False, f"unreachable: {exc}")
        c, a = self.cfg, self.arm
        fast, slow = self._speed(c.speed_percent), self._speed(c.approach_speed_percent)
        self._rail(s)
        self._run("open the gripper", a.rm_set_gripper_release, c.gripper_speed, True, self._gripper_timeout())
        self._run("move above the grasp point", a.rm_movej_p, poses["above"], fast, 0, 0, 1)
        self._run("descend", a.rm_movel, poses["at"], slow, 0, 0, 1)
        self._run("close the gripper", a.rm_set_gripper_pick_on, c.gripper_speed, c.gripper_force, True,
                  self._gripper_timeout())
        self._run("lift", a.rm_movel, poses["lift"], fast, 0, 0, 1)
        holding = self._gripper_mode() == GRIPPER_STOPPED_ON_OBJECT
        self._last_pick = {"above": poses["above"], "at": poses["at"]} if holding else None  # what set_down returns to
        return PickResult(holding, "" if holding else "nothing between the fingers", path)

    def place(self, basket: str) -> PlaceResult:
        if basket not in self._baskets:
            raise UnknownBasketError(f"no basket named '{basket}'; this cell has {self.baskets}")
        self._check_running()
        c = self.cfg
        s, floor = carriage_for(self._baskets[basket], tuple(self.cfg.rail.travel_m))
        raised = self._pose(self._tcp_local() + [0, 0, c.raise_before_carry_m])
        over = self._pose(floor + [0, 0, c.carry_height_m])
        down = self._pose(floor + [0, 0, c.release_above_floor_m])
        try:
            self._plan([raised, over, down])  # every target checked before the first moves
        except Refused as exc:
            return PlaceResult(False, basket, f"unreachable on the way to the {basket} basket: {exc}")
        self._run("raise the garment", self.arm.rm_movel, raised, self._speed(c.speed_percent), 0, 0, 1)
        self._rail(s)
        self._run(f"carry over the {basket} basket", self.arm.rm_movej_p, over, self._speed(c.speed_percent), 0, 0, 1)
        self._run("lower into the basket", self.arm.rm_movel, down, self._speed(c.approach_speed_percent), 0, 0, 1)
        self._run("release", self.arm.rm_set_gripper_release, c.gripper_speed, True, self._gripper_timeout())
        self._last_pick = None  # nothing held: a set-down now only opens
        return PlaceResult(True, basket)

    def set_down(self) -> None:
        """Back down to the last pick's grasp pose at the approach speed, open, rise to its pose above the point:
        the poses the pick reached, so nothing new is solved; the carriage has not moved since."""
        self._check_running()
        c = self.cfg
        if self._last_pick is not None:
            self._run("set the garments down", self.arm.rm_movel, self._last_pick["at"], self._speed(c.approach_speed_percent),
                      0, 0, 1)
        self._run("open the gripper", self.arm.rm_set_gripper_release, c.gripper_speed, True, self._gripper_timeout())
        if self._last_pick is not None:
            self._run("rise clear", self.arm.rm_movel, self._last_pick["above"], self._speed(c.speed_percent), 0, 0, 1)

    def home(self) -> None:
        self._stopped.clear()
        q = np.deg2rad(self.cfg.home_joints_deg)
        self.safety.check_joints(q, "home pose")
        self._run("go home", self.arm.rm_movej, list(self.cfg.home_joints_deg), self._speed(self.cfg.speed_percent), 0, 0, 1)

    def stop(self) -> None:
        self._stopped.set()  # first, so that a move this interrupts reports "stopped", not a failure
        code = self.arm.rm_set_arm_stop()
        if code != 0:
            raise RobotError(f"stop: {describe(code)} - use the emergency stop")

    def state(self) -> dict:
        code, s = self.arm.rm_get_current_arm_state()
        if code != 0:
            raise RobotError(f"arm state: {describe(code)}")
        return {"joints_rad": np.deg2rad(s["joint"][:6]).tolist(), "tcp_base": list(s["pose"][:3]),
                "pose": list(s["pose"]), "stopped": self._stopped.is_set(), "error": s.get("err")}

    def tcp_base(self) -> np.ndarray | None:
        """The TCP in the cell frame: the arm's own reading plus the carriage's position."""
        return self._tcp_local() + [0.0, self._rail_position(), 0.0]

    def close(self) -> None:
        self.camera.close()
        self.arm.rm_delete_robot_arm()
        if self.cfg.tool_frame:  # the solver's tool frame is process-wide: give the flange back
            use_flange(self.algo)

    # --- helpers -------------------------------------------------------------------------------------
    @property
    def _has_rail(self) -> bool:
        lo, hi = self.cfg.rail.travel_m
        return hi > lo

    def _tcp_local(self) -> np.ndarray:
        return np.array(self.state()["tcp_base"], dtype=float)

    def _rail_position(self) -> float:
        """Carriage position (m) from the controller's extension-axis state; 0 without a rail."""
        if not self._has_rail:
            return 0.0
        code, s = self.arm.rm_get_expand_state()
        if code != 0:
            raise RobotError(f"rail state: {describe(code)}")
        return float(s["pos"]) / self.cfg.rail.units_per_m

    def _rail(self, s: float) -> None:
        """Drive the carriage to ``s`` metres (blocking), within the rail's and the safety's travel."""
        if not self._has_rail:
            return
        lo, hi = self.safety.cfg.rail_travel_m
        if not lo <= s <= hi:
            raise Refused(f"rail position {s:.3f} m is outside safety.rail_travel_m [{lo}, {hi}]")
        r = self.cfg.rail
        self._run(f"ride the rail to {s:.3f} m", self.arm.rm_set_expand_pos, self._speed(r.speed_percent),
                  int(round(s * r.units_per_m)), 1)

    def _pose(self, p: np.ndarray) -> list[float]:
        return [float(p[0]), float(p[1]), float(p[2]), *map(float, self.cfg.tool_down_rpy)]

    def _plan(self, poses: list[list[float]], seed: np.ndarray | None = None) -> list[list[float]]:
        """Joint solutions (rad) for each pose in turn from ``seed`` (default: the arm's joints now), each
        checked against the safety limits."""
        q = self.state()["joints_rad"] if seed is None else seed
        path = []
        from Robotic_Arm.rm_robot_interface import rm_inverse_kinematics_params_t
        for pose in poses:
            code, q_deg = self.algo.rm_algo_inverse_kinematics(
                rm_inverse_kinematics_params_t(list(np.rad2deg(q)), pose, 1))
            if code != 0:
                raise Refused(f"no inverse-kinematics solution for pose {np.round(pose, 3).tolist()} (code {code})")
            q = np.deg2rad(q_deg[:6])
            self.safety.check_joints(q)
            path.append(q.tolist())
        return path

    def _speed(self, percent: float) -> int:
        self.safety.check_speed(percent)
        return max(1, int(round(percent)))

    def _gripper_timeout(self) -> int:
        return int(round(self.cfg.gripper_timeout_s))

    def _gripper_mode(self) -> int:
        code, s = self.arm.rm_get_gripper_state()
        if code != 0:
            raise RobotError(f"gripper state: {describe(code)}")
        return int(s["mode"])

    def _ok(self, code: int, what: str) -> None:
        if code == 0:
            return
        reason = describe(code)
        if code == 1:  # refused: the controller says why in its arm state's error list
            reason += self._controller_errors()
        raise RobotError(f"{what}: {reason}")

    def _controller_errors(self) -> str:
        try:
            code, s = self.arm.rm_get_current_arm_state()
        except Exception:  # the refusal is the news; a failed follow-up read must not hide it
            return ""
        errors = [int(e) for e in (s.get("err") or {}).get("err", []) if int(e) != 0] if code == 0 else []
        return f"; controller error {', '.join(describe_controller_error(e) for e in errors)}" if errors else ""

    def _check_running(self) -> None:
        if self._stopped.is_set():
            raise StoppedError("the arm was stopped; home() to resume")

    def _run(self, what: str, command, *args) -> None:
        """One blocking SDK command, never issued after a stop; one that a stop cut short reports the stop."""
        if self._stopped.is_set():
            raise StoppedError(f"{what}: the arm was stopped; home() to resume")
        code = command(*args)
        if self._stopped.is_set():
            raise StoppedError(f"{what}: the arm was stopped; home() to resume")
        self._ok(code, what)
