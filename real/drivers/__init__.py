"""What the robot-side server drives: the hal ``Robot`` interface plus state, behind one ``Driver`` class.

``sim`` serves the PyBullet trial world as if it were the real arm (the twin: rehearsal and
tests); ``realman`` drives an RM65-B through the official SDK with an RGB-D camera. Both
take the server's ``Safety`` and check every joint target with it before moving.
"""
from __future__ import annotations

import abc

import numpy as np

from graspall.hal import Robot, RobotError
from real.config import BridgeConfig
from real.safety import Safety


class Unsupported(RobotError):
    """The driver has no such capability (a real cell has no scene schedule)."""


class Driver(Robot):
    name = "driver"
    capabilities: tuple[str, ...] = ()  # beyond the core requests: "scene", "outcome"

    @abc.abstractmethod
    def state(self) -> dict:
        """JSON-ready: joints_rad, tcp_base (m), holding, stopped, and anything driver-specific."""

    def tcp_base(self) -> np.ndarray | None:
        """Tool centre point in the base frame, for the safety step limit (None when unknown)."""
        return None

    def next_scene(self) -> dict:
        raise Unsupported(f"the {self.name} driver has no scene schedule")

    def outcome(self, report: dict) -> dict:
        raise Unsupported(f"the {self.name} driver cannot judge outcomes; ask the operator")

    def close(self) -> None:
        """Release the hardware or the simulation."""


def make_driver(cfg: BridgeConfig, safety: Safety) -> Driver:
    if cfg.driver.name == "sim":
        from real.drivers.sim_twin import SimTwinDriver
        return SimTwinDriver(cfg.driver.sim, safety)
    from real.drivers.realman import RealmanDriver
    return RealmanDriver(cfg.driver.realman, cfg.driver.camera, safety)
