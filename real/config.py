"""Configuration of the bridge (``configs/real.yaml``): server endpoint and keys, safety limits, drivers, loop.

Read with ``graspall.config.load_config`` like every other config, so an unknown key or a
wrong type is an error naming it; ``validate`` refuses impossible limits before anything
moves. Defaults are the RM65-B's controller limits (docs/rm65b.md).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from graspall.config import check_seed, load_config, require
from graspall.hal import validate_grasp_depth
from graspall.protocol import TrialProtocol, validate_protocol

RM65B_JOINT_LIMITS_DEG = [178.0, 130.0, 135.0, 178.0, 128.0, 360.0]


@dataclass
class ServerConfig:
    bind: str = "tcp://127.0.0.1:5555"  # where the robot-side server listens
    keys: str = "~/.graspall/server_keys"  # server key pair and allowed_clients/ (created on first start)
    insecure: bool = False  # plain TCP, no CURVE: only when explicitly asked for (a warning is printed)
    heartbeat_timeout_s: float = 0.25  # the watchdog stops the arm when its client is silent this long in motion
    log: str = "runs/real_server.log"  # every command and refusal, one line each


@dataclass
class SafetyConfig:
    """Enforced by the server whatever a client asks; the cell frame (the arm's base frame with the rail's
    carriage at 0; docs/cell.md), metres."""
    workspace_min_m: list[float] = field(default_factory=lambda: [0.10, -1.40, -0.45])
    workspace_max_m: list[float] = field(default_factory=lambda: [0.70, 1.40, 0.50])
    approach_height_m: list[float] = field(default_factory=lambda: [0.02, 0.30])  # allowed pre-grasp hover range
    # Farthest one command may take the tool centre point (straight line). The default admits any
    # pick from the home pose within the arm's reach at either end of the rail; tighten it on a
    # cell with a smaller workspace.
    max_step_m: float = 3.0
    joint_limits_deg: list[float] = field(default_factory=lambda: list(RM65B_JOINT_LIMITS_DEG))  # +- per joint
    rail_travel_m: list[float] = field(default_factory=lambda: [-1.3, 1.3])  # carriage range the rail may use
    max_speed_percent: float = 50.0  # highest controller speed (1-100 %) a driver may command


@dataclass
class SimDriverConfig:
    trials: str = "configs/sim_trials.yaml"  # the trial world and schedule the twin serves
    realtime: bool = False  # pace motion to the wall clock, as the real arm moves (rehearsing the watchdog)
    # Overrides of the trials file, as run_sim.py's --trials / --rounds / --seed.
    trials_per_bin: int | None = None
    rounds: int | None = None
    seed: int | None = None


@dataclass
class RailDriverConfig:
    """The linear track under the pedestal, driven as the controller's extension axis (``rm_set_expand_pos``).

    ``travel_m: [0, 0]`` is a fixed base. With a rail, ``units_per_m`` converts metres to the
    position unit the controller was configured with for that axis (read it off the
    controller's extension-axis settings); there is no default, the driver refuses to guess.
    """
    travel_m: list[float] = field(default_factory=lambda: [0.0, 0.0])
    units_per_m: float = 0.0
    speed_percent: float = 20.0


@dataclass
class RealmanConfig:
    ip: str = "192.168.1.18"  # the controller's factory address
    port: int = 8080
    speed_percent: float = 20.0
    gripper_speed: int = 500  # 1-1000
    gripper_force: int = 300  # 1-1000
    gripper_timeout_s: float = 3.0
    approach_speed_percent: float = 10.0  # the last descent onto the cloth is slower
    home_joints_deg: list[float] = field(default_factory=lambda: [0.0, 15.0, 85.0, 0.0, 80.0, 0.0])
    tool_down_rpy: list[float] = field(default_factory=lambda: [3.14159, 0.0, 0.0])  # gripper pointing down
    tool_frame: str = ""  # controller tool frame to select at connect (poses are then the gripper's TCP)
    lift_height_m: float = 0.25
    grasp_depth_m: float = 0.01  # TCP this far below the seen surface point, so the fingers straddle the cloth
    # name -> [x, y, z] the middle of that tub's floor in the cell frame. A placement rides the rail to
    # the tub, carries the garment over it at carry_height_m above the floor and lowers it to
    # release_above_floor_m before opening, so the cloth rests on the floor first (docs/cell.md).
    baskets: dict = field(default_factory=dict)
    carry_height_m: float = 0.6
    release_above_floor_m: float = 0.1
    raise_before_carry_m: float = 0.1  # straight up from the lift before the carriage rides, clear of the furniture
    rail: RailDriverConfig = field(default_factory=RailDriverConfig)
    workspace_min_m: list[float] | None = None  # where garments lie (the loop's region of interest)
    workspace_max_m: list[float] | None = None


@dataclass
class CameraConfig:
    driver: str = "realsense"  # realsense (pyrealsense2, the [realsense] extra)
    width: int = 640
    height: int = 480
    fps: int = 30
    extrinsics: str = "configs/camera_extrinsics.yaml"  # T_base_cam, written by python -m real.calibrate
    warmup_frames: int = 15  # auto-exposure settles before the first frame is used
    frame_timeout_s: float = 5.0  # no frame set within this long is an error naming the camera
    playback: str = ""  # a RealSense recording (.db3 / .bag) to replay instead of the live camera


@dataclass
class DriverConfig:
    name: str = "sim"  # sim | realman
    sim: SimDriverConfig = field(default_factory=SimDriverConfig)
    realman: RealmanConfig = field(default_factory=RealmanConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)


@dataclass
class ClientConfig:
    timeout_s: float = 5.0  # a non-motion call (observe, state, ...) fails after this
    motion_timeout_s: float = 180.0  # a pick, place or home fails after this
    # the sim twin's next scene (dropping and settling cloth: 2-6 s of physics on a 2-core machine)
    scene_timeout_s: float = 60.0
    heartbeat_s: float = 0.05  # heartbeat period while a motion runs (at most a third of the watchdog's timeout)
    server_lost_s: float = 2.0  # no heartbeat reply this long: the server is lost


@dataclass
class CellConfig:
    attempts: int = 10  # attempts on a real cell (no scene schedule there; the sim twin sends its own budgets)


@dataclass
class BridgeConfig:
    server: ServerConfig = field(default_factory=ServerConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    driver: DriverConfig = field(default_factory=DriverConfig)
    client: ClientConfig = field(default_factory=ClientConfig)
    protocol: TrialProtocol = field(default_factory=TrialProtocol)  # a real cell's; the sim twin sends its own
    cell: CellConfig = field(default_factory=CellConfig)


def validate(cfg: BridgeConfig) -> BridgeConfig:
    s, c = cfg.safety, cfg.client
    require(len(s.workspace_min_m) == 3 and len(s.workspace_max_m) == 3
             and all(lo < hi for lo, hi in zip(s.workspace_min_m, s.workspace_max_m)),
             "safety.workspace_min_m / workspace_max_m", f"must be 3-vectors with min < max, got "
             f"{s.workspace_min_m} / {s.workspace_max_m}")
    require(len(s.approach_height_m) == 2 and 0 <= s.approach_height_m[0] < s.approach_height_m[1],
             "safety.approach_height_m", f"must be [low, high] metres, got {s.approach_height_m}")
    require(s.max_step_m > 0, "safety.max_step_m", f"must be positive, got {s.max_step_m}")
    require(len(s.joint_limits_deg) == 6 and all(0 < x <= hw for x, hw in zip(s.joint_limits_deg, RM65B_JOINT_LIMITS_DEG)),
             "safety.joint_limits_deg", f"must be 6 limits within the controller's {RM65B_JOINT_LIMITS_DEG}, "
             f"got {s.joint_limits_deg}")
    require(0 < s.max_speed_percent <= 100, "safety.max_speed_percent", f"must be in (0, 100], got {s.max_speed_percent}")
    require(len(s.rail_travel_m) == 2 and s.rail_travel_m[0] <= 0 <= s.rail_travel_m[1], "safety.rail_travel_m",
            f"must be [min, max] metres containing 0, got {s.rail_travel_m}")
    r = cfg.driver.realman
    rail = r.rail
    require(len(rail.travel_m) == 2 and rail.travel_m[0] <= 0 <= rail.travel_m[1], "driver.realman.rail.travel_m",
            f"must be [min, max] metres containing 0 ([0, 0]: no rail), got {rail.travel_m}")
    require(s.rail_travel_m[0] <= rail.travel_m[0] and rail.travel_m[1] <= s.rail_travel_m[1],
            "driver.realman.rail.travel_m", f"{rail.travel_m} goes beyond safety.rail_travel_m {s.rail_travel_m}")
    if rail.travel_m[1] > rail.travel_m[0]:
        require(rail.units_per_m > 0, "driver.realman.rail.units_per_m",
                "must be the controller's extension-axis units per metre (> 0) when the rail has travel")
        require(0 < rail.speed_percent <= s.max_speed_percent, "driver.realman.rail.speed_percent",
                f"{rail.speed_percent} % is above safety.max_speed_percent ({s.max_speed_percent} %) or not positive")
    require(r.carry_height_m > r.release_above_floor_m > 0, "driver.realman.carry_height_m",
            f"need carry_height_m > release_above_floor_m > 0, got {r.carry_height_m}, {r.release_above_floor_m}")
    validate_grasp_depth(r.grasp_depth_m, "driver.realman.grasp_depth_m")
    require(0 <= r.raise_before_carry_m <= 0.3, "driver.realman.raise_before_carry_m",
            f"must be in [0, 0.3] m, got {r.raise_before_carry_m}")
    for key in ("speed_percent", "approach_speed_percent"):
        v = getattr(r, key)
        require(0 < v <= s.max_speed_percent, f"driver.realman.{key}",
                 f"{v} % is above safety.max_speed_percent ({s.max_speed_percent} %) or not positive")
    validate_protocol(cfg.protocol)
    if cfg.driver.sim.seed is not None:
        check_seed(cfg.driver.sim.seed, "driver.sim.seed")
    require(cfg.cell.attempts > 0, "cell.attempts", f"must be a positive count, got {cfg.cell.attempts}")
    require(cfg.driver.name in ("sim", "realman"), "driver.name", f"unknown driver '{cfg.driver.name}'; allowed: sim, realman")
    require(0.05 <= cfg.server.heartbeat_timeout_s <= 5.0, "server.heartbeat_timeout_s",
            f"must be in [0.05, 5] s, got {cfg.server.heartbeat_timeout_s}")
    # A few periods per timeout, so one late heartbeat (a busy network, a GC pause) does not stop the arm.
    require(0.01 <= c.heartbeat_s <= cfg.server.heartbeat_timeout_s / 3, "client.heartbeat_s",
            f"{c.heartbeat_s} s must be in [0.01 s, a third of server.heartbeat_timeout_s "
            f"({cfg.server.heartbeat_timeout_s} s)], or one late heartbeat would stop the motion")
    require(c.timeout_s > 0 and c.motion_timeout_s > 0 and c.scene_timeout_s > 0 and c.server_lost_s > c.heartbeat_s,
             "client", "timeouts must be positive and server_lost_s longer than heartbeat_s")
    return cfg


def load_bridge_config(path: str | Path | None) -> BridgeConfig:
    return validate(load_config(BridgeConfig, path))
