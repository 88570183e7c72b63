"""The sim twin: the PyBullet trial world served as if it were the real arm.

It walks the same ``TrialSchedule`` as ``run_sim.py`` (``scene`` builds the next scene,
``outcome`` has the world judge the last attempt), so ``run_real.py`` against it gives
the same trials as ``run_sim.py`` on the same seeds, and every fault of the bridge can be
rehearsed without hardware. Safety limits apply to it exactly as to the real arm.
"""
from __future__ import annotations

import numpy as np

from graspall.config import ConfigError, load_config, to_dict
from graspall.hal import Observation, PickResult, PlaceResult, RobotError
from graspall.protocol import bin_label
from real.config import SimDriverConfig
from real.drivers import Driver
from real.safety import Safety
from sim.backend import SimRobot
from sim.config import TrialConfig, validate_trials
from sim.rm65b import forward_kinematics
from sim.trials import Episode, TrialSchedule, TrialWorld, preflight


class _GuardedSimRobot(SimRobot):
    """A ``SimRobot`` whose every joint target passes the server's safety check first."""

    def __init__(self, tw: TrialWorld, rng: np.random.Generator, safety: Safety, realtime: bool):
        super().__init__(tw, rng)
        self.safety, self.realtime = safety, realtime

    def _move(self, q: np.ndarray, speed_scale: float | None = None) -> list[list[float]]:
        self.safety.check_joints(q)
        return super()._move(q, speed_scale)


class SimTwinDriver(Driver):
    name = "sim"
    capabilities = ("scene", "outcome")

    def __init__(self, cfg: SimDriverConfig, safety: Safety):
        trials = load_config(TrialConfig, cfg.trials)
        for key, value in (("trials", cfg.trials_per_bin), ("rounds", cfg.rounds)):
            if value is not None:
                setattr(trials.protocol, key, value)
        if cfg.seed is not None:
            trials.seed = cfg.seed
        self.trials = validate_trials(trials)
        preflight(self.trials)
        lo, hi = safety.cfg.rail_travel_m
        travel = self.trials.rail.travel_m
        if not (lo <= travel[0] and travel[1] <= hi):
            raise ConfigError(f"{cfg.trials}: rail.travel_m {travel} goes beyond safety.rail_travel_m [{lo}, {hi}] of "
                              "the bridge config; the server would refuse the cell's own rail")
        self.safety = safety
        self.tw = TrialWorld(self.trials)
        self.schedule = TrialSchedule(self.tw, lambda tw, rng: _GuardedSimRobot(tw, rng, safety, cfg.realtime))
        self.episode: Episode | None = None

    @property
    def robot(self) -> SimRobot:
        if self.episode is None:
            raise RobotError("no scene yet: request 'scene' first")
        return self.episode.robot

    @property
    def baskets(self) -> list[str]:
        return list(self.trials.world.scene.categories)

    @property
    def workspace(self) -> tuple[np.ndarray, np.ndarray] | None:
        return None if self.episode is None else self.robot.workspace

    def observe(self) -> Observation:
        return self.robot.observe()

    def pick(self, point_base: np.ndarray, approach_height_m: float) -> PickResult:
        return self.robot.pick(point_base, approach_height_m)  # the server has checked the point

    def place(self, basket: str) -> PlaceResult:
        return self.robot.place(basket)

    def set_down(self) -> None:
        self.robot.set_down()

    def home(self) -> None:
        self.robot.home()

    def stop(self) -> None:
        if self.episode is not None:
            self.robot.stop()

    def tcp_base(self) -> np.ndarray | None:
        if self.episode is None:
            return None
        arm = self.tw.arm  # in the cell frame: the arm's own base rides the rail
        return forward_kinematics(arm.q, tcp=True)[:3, 3] + arm.base_in_cell

    def state(self) -> dict:
        if self.episode is None:
            return {"scene": None, "joints_rad": None, "tcp_base": None, "holding": False, "stopped": False}
        arm = self.tw.arm
        return {"scene": {"round": self.episode.round, "scene": self.episode.scene},
                "joints_rad": [float(x) for x in arm.q], "tcp_base": self.tcp_base().tolist(),
                "holding": not arm.pinch.empty, "stopped": self.robot.stopped}

    def next_scene(self) -> dict:
        self.episode = self.schedule.next_episode()
        if self.episode is None:
            return {"done": True}
        ep, (lo, hi) = self.episode, self.robot.workspace
        return {"done": False, "round": ep.round, "scene": ep.scene, "scene_type": ep.scene_type,
                "bin": bin_label(self.trials.protocol.bins, ep.bin), "budget": ep.budget,
                "workspace": [lo.tolist(), hi.tolist()], "categories": self.baskets,
                # The trial protocol whole, so a client runs exactly what run_sim.py runs.
                "protocol": to_dict(self.trials.protocol)}

    def outcome(self, report: dict) -> dict:
        """Count the attempt in its bin and have the world judge it (``TrialSchedule.judge``): ``report`` holds
        luminance, holding, placed, basket and pixel. ``counted`` is false for the report of a cleared scene."""
        if self.episode is None:
            raise RobotError("no scene yet: request 'scene' first")
        try:
            o = self.schedule.judge(self.episode, report["luminance"], report["holding"], report["placed"],
                                    report["basket"], report.get("pixel"))
        except ValueError as exc:
            raise RobotError(f"outcome: {exc}") from None
        return {"counted": False} if o is None else {"counted": True, **o}

    def close(self) -> None:
        self.tw.close()
