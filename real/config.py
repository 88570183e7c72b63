"""Configuration of the bridge (``configs/real.yaml``): server endpoint and keys, safety limits, drivers, loop.

Read with ``graspall.config.load_config`` like every other config, so an unknown key or a
wrong type is an error naming it; ``validate`` refuses impossible limits before anything
moves. Defaults are the RM65-B's controller limits (../shared/reference/rm65b.md).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from graspall.config import load_config, require

RM65B_JOINT_LIMITS_DEG = [178.0, 130.0, 135.0, 178.0, 128.0, 360.0]


@dataclass
class ServerConfig:
    bind: str = "tcp://127.0.0.1:5555"  # where the robot-side server listens
    keys: str = "~/.graspall/server_keys"  # server key pair and allowed_clients/ (created on first start)
    insecure: bool = False  # plain TCP, no CURVE: only when explicitly asked for (a warning is printed)
    heartbeat_timeout_s: float = 1.0  # the watchdog stops the arm when its client is silent this long in motion
    log: str = "runs/real_server.log"  # every command and refusal, one line each


@dataclass
class SafetyConfig:
    """Enforced by the server whatever a client asks; base frame, metres."""
    workspace_min_m: list[float] = field(default_factory=lambda: [0.10, -0.60, -0.45])
    workspace_max_m: list[float] = field(default_factory=lambda: [0.70, 0.60, 0.50])
    approach_height_m: list[float] = field(default_factory=lambda: [0.02, 0.30])  # allowed pre-grasp hover range
    # Farthest one command may take the tool centre point (straight line). The default admits any
    # pick from the home pose within the arm's reach; tighten it on a cell with a smaller workspace.
    max_step_m: float = 1.25
    joint_limits_deg: list[float] = field(default_factory=lambda: list(RM65B_JOINT_LIMITS_DEG))  # +- per joint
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
    baskets: dict = field(default_factory=dict)  # name -> [x, y, z] release point in the base frame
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
    heartbeat_s: float = 0.2  # heartbeat period while a motion runs
    server_lost_s: float = 2.0  # no heartbeat reply this long: the server is lost


@dataclass
class LoopConfig:
    strategy: str = "depth-optimal"
    k: int = 50
    approach_height_m: float = 0.12
    attempts: int = 10  # attempts on a cell without a scene schedule (a real cell)
    bins: list[list[float]] = field(default_factory=lambda: [[0.0, 40.0], [40.0, 80.0], [80.0, 120.0]])


@dataclass
class BridgeConfig:
    server: ServerConfig = field(default_factory=ServerConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    driver: DriverConfig = field(default_factory=DriverConfig)
    client: ClientConfig = field(default_factory=ClientConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)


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
    r = cfg.driver.realman
    for key in ("speed_percent", "approach_speed_percent"):
        v = getattr(r, key)
        require(0 < v <= s.max_speed_percent, f"driver.realman.{key}",
                 f"{v} % is above safety.max_speed_percent ({s.max_speed_percent} %) or not positive")
    require(cfg.driver.name in ("sim", "realman"), "driver.name", f"unknown driver '{cfg.driver.name}'; allowed: sim, realman")
    require(cfg.server.heartbeat_timeout_s > 0, "server.heartbeat_timeout_s", "must be positive")
    require(0 < c.heartbeat_s < cfg.server.heartbeat_timeout_s, "client.heartbeat_s",
             f"must be positive and shorter than server.heartbeat_timeout_s ({cfg.server.heartbeat_timeout_s}), "
             f"or the watchdog would stop every motion")
    require(c.timeout_s > 0 and c.motion_timeout_s > 0 and c.server_lost_s > c.heartbeat_s,
             "client", "timeouts must be positive and server_lost_s longer than heartbeat_s")
    return cfg


def load_bridge_config(path: str | Path | None) -> BridgeConfig:
    return validate(load_config(BridgeConfig, path))
