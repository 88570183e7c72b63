"""The simulated RM65-B with its gripper in the PyBullet world: joint-space motion and a physical pinch.

The arm is position-controlled like the real controller: joint trajectories respect the
controller's speed limits and are followed exactly (the joints are set each physics
step while the cloth is simulated). Closing the gripper pinches what is really between
the finger pads: the cloth vertices inside the jaw at closing are anchored to the finger
on their side (reference facts: anchors are the working practice, with robot-cloth
collision off for stability). Nothing inside means nothing is held.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from sim.scenes import yaw_matrix
from sim.rm65b import (FINGER_LENGTH_M, FINGER_STROKE_M, JOINT_LIMITS, MAX_SPEED, forward_kinematics,
                       write_urdf)

FINGER_WIDTH_M = 0.02  # pad width across the jaw (the URDF finger box's x size)
PINCH_MARGIN_M = 0.012  # cloth within this of a pad counts as between the fingers (collision margin, cloth thickness)
# Folded up and turned to face the bins (away from the furniture), so it does not hide the garments.
HOME_Q = np.deg2rad([175.0, -20.0, -80.0, 0.0, -80.0, 0.0])


@dataclass
class Pinch:
    """Cloth vertices held by the closed gripper."""
    anchors: list[int] = field(default_factory=list)  # PyBullet constraint ids
    vertices: dict[int, list[int]] = field(default_factory=dict)  # cloth body -> anchored vertex indices

    @property
    def empty(self) -> bool:
        return not self.anchors

    def main_body(self) -> int | None:
        """The cloth with the most vertices held (the garment that was picked)."""
        return max(self.vertices, key=lambda b: len(self.vertices[b])) if self.vertices else None


class SimArm:
    """The arm loaded into a world client, base at ``base_position`` with ``base_yaw``."""

    def __init__(self, client, workdir: Path, base_position: np.ndarray, base_yaw: float, speed_scale: float = 0.6):
        self.client = client
        self.base_position = np.asarray(base_position, dtype=np.float64)
        self.base_yaw = float(base_yaw)
        self.speed_scale = speed_scale  # fraction of the controller's joint speed limits used
        urdf = write_urdf(Path(workdir) / "rm65b_gripper.urdf")
        quat = client.getQuaternionFromEuler([0, 0, base_yaw])
        self.body = client.loadURDF(str(urdf), self.base_position.tolist(), quat, useFixedBase=True)
        joints = {client.getJointInfo(self.body, i)[1].decode(): i for i in range(client.getNumJoints(self.body))}
        links = {client.getJointInfo(self.body, i)[12].decode(): i for i in range(client.getNumJoints(self.body))}
        self.arm_joints = [joints[f"joint_{k}"] for k in range(1, 7)]
        self.finger_joints = [joints["finger_left_joint"], joints["finger_right_joint"]]
        self.finger_links = {1: links["finger_left"], -1: links["finger_right"]}
        self.tcp_link = links["tcp"]
        self.links = [-1] + list(range(client.getNumJoints(self.body)))
        self.T_world_base = np.eye(4)
        self.T_world_base[:3, :3] = yaw_matrix(base_yaw)
        self.T_world_base[:3, 3] = self.base_position
        self.T_base_world = np.linalg.inv(self.T_world_base)
        self.q = HOME_Q.copy()
        self.opening = FINGER_STROKE_M
        self._apply(self.q, self.opening)
        self.pinch = Pinch()

    def ignore_collisions_with(self, body: int) -> None:
        """Robot-cloth contact off on every link: anchored cloth with contact on explodes (reference facts)."""
        for link in self.links:
            self.client.setCollisionFilterPair(self.body, body, link, -1, 0)

    def _apply(self, q: np.ndarray, opening: float) -> None:
        for j, v in zip(self.arm_joints, q):
            self.client.resetJointState(self.body, j, float(v))
        for j in self.finger_joints:
            self.client.resetJointState(self.body, j, float(opening))

    def tcp_world(self) -> np.ndarray:
        """(4, 4) world pose of the point between the finger pads."""
        return self.T_world_base @ forward_kinematics(self.q, tcp=True)

    def move_joints(self, q_target: np.ndarray, step: Callable[[], None], dt: float) -> list[list[float]]:
        """Go to ``q_target`` along a smooth joint-space path within the speed limits; returns waypoints (rad)."""
        q_target = np.asarray(q_target, dtype=np.float64)
        if np.any(np.abs(q_target) > JOINT_LIMITS + 1e-9):
            raise ValueError(f"joint target {np.round(np.rad2deg(q_target), 1).tolist()} deg is outside the limits")
        delta = q_target - self.q
        # Cosine profile: peak speed is pi/2 x the mean, so the duration keeps the peak under the limit.
        duration = float(np.max(np.abs(delta) * (np.pi / 2) / (MAX_SPEED * self.speed_scale)))
        n = max(1, int(np.ceil(duration / dt)))
        start = self.q.copy()
        path = []
        for i in range(1, n + 1):
            s = 0.5 - 0.5 * np.cos(np.pi * i / n)
            self.q = start + s * delta
            self._apply(self.q, self.opening)
            step()
            if i % 10 == 0 or i == n:
                path.append(self.q.tolist())
        return path

    def open_gripper(self, step: Callable[[], None]) -> None:
        """Open fully, letting go of whatever is held (the cloth then falls by physics)."""
        for anchor in self.pinch.anchors:
            self.client.removeConstraint(anchor)
        self.pinch = Pinch()
        self.opening = FINGER_STROKE_M
        self._apply(self.q, self.opening)
        step()

    def close_gripper(self, cloths: dict[int, Callable[[], np.ndarray]], step: Callable[[], None]) -> Pinch:
        """Close the jaw and anchor the cloth vertices that lie between the pads.

        ``cloths`` maps each cloth body to a function returning its (V, 3) world vertices.
        """
        T_tcp_world = np.linalg.inv(self.tcp_world())
        half_gap = self.opening + PINCH_MARGIN_M  # each finger travels ``opening`` from the centre plane
        z_lo = -(FINGER_LENGTH_M - 0.015) - PINCH_MARGIN_M  # finger base (TCP is 15 mm above the tips)
        z_hi = 0.015 + PINCH_MARGIN_M  # finger tips
        pinch = Pinch()
        for body, vertices in cloths.items():
            v = vertices()
            local = (T_tcp_world[:3, :3] @ v.T).T + T_tcp_world[:3, 3]
            inside = ((np.abs(local[:, 0]) <= FINGER_WIDTH_M / 2 + PINCH_MARGIN_M) &
                      (np.abs(local[:, 1]) <= half_gap) & (local[:, 2] >= z_lo) & (local[:, 2] <= z_hi))
            held = np.nonzero(inside)[0]
            for i in held:
                side = 1 if local[i, 1] >= 0 else -1
                pinch.anchors.append(self.client.createSoftBodyAnchor(body, int(i), self.body, self.finger_links[side]))
            if held.size:
                pinch.vertices[body] = held.tolist()
        self.opening = 0.004 if not pinch.empty else 0.0  # closed on cloth, or on nothing
        self._apply(self.q, self.opening)
        step()
        self.pinch = pinch
        return pinch
