"""Server-side safety: every motion is checked against the workspace, step and joint limits before it runs.

The server applies these whatever a client sends; a refused command raises ``Refused``
with the reason, and the arm does not move. Drivers call ``check_joints`` on every joint
target they are about to command, after their own inverse kinematics.
"""
from __future__ import annotations

import numpy as np

from graspall.hal import RobotError
from real.config import SafetyConfig


class Refused(RobotError):
    """A command the safety limits do not allow; nothing moved."""


class Safety:
    def __init__(self, cfg: SafetyConfig):
        self.cfg = cfg
        self.lo, self.hi = np.array(cfg.workspace_min_m), np.array(cfg.workspace_max_m)
        self.joint_limits = np.deg2rad(np.array(cfg.joint_limits_deg))

    def check_point(self, point_base: np.ndarray, tcp_now: np.ndarray | None, what: str = "grasp point") -> None:
        p = np.asarray(point_base, dtype=float)
        outside = [f"{'xyz'[i]} = {p[i]:.3f} m not in [{self.lo[i]:.3f}, {self.hi[i]:.3f}]"
                   for i in range(3) if not self.lo[i] <= p[i] <= self.hi[i]]
        if outside:
            raise Refused(f"{what} {np.round(p, 3).tolist()} is outside the workspace box: {'; '.join(outside)}")
        if tcp_now is not None:
            step = float(np.linalg.norm(p - tcp_now))
            if step > self.cfg.max_step_m:
                raise Refused(f"{what} is {step:.3f} m from the tool's position; one command may move it at most "
                              f"{self.cfg.max_step_m} m (safety.max_step_m)")

    def check_pick(self, point_base: np.ndarray, approach_height_m: float, tcp_now: np.ndarray | None) -> None:
        lo, hi = self.cfg.approach_height_m
        if not lo <= approach_height_m <= hi:
            raise Refused(f"approach height {approach_height_m} m is outside safety.approach_height_m [{lo}, {hi}]")
        self.check_point(point_base, tcp_now)
        self.check_point(np.asarray(point_base, float) + [0, 0, approach_height_m], None, "pre-grasp point")

    def check_joints(self, q_rad: np.ndarray, what: str = "joint target") -> None:
        q = np.asarray(q_rad, dtype=float)
        over = [f"joint_{i + 1} {np.rad2deg(q[i]):.1f} deg beyond +-{np.rad2deg(self.joint_limits[i]):.0f}"
                for i in range(len(q)) if abs(q[i]) > self.joint_limits[i] + 1e-9]
        if over:
            raise Refused(f"{what} breaks the joint limits: {'; '.join(over)}")

    def check_speed(self, percent: float) -> None:
        if not 0 < percent <= self.cfg.max_speed_percent:
            raise Refused(f"speed {percent} % is above safety.max_speed_percent ({self.cfg.max_speed_percent} %)")
