"""The simulated RM65-B with its gripper in the PyBullet world: joint-space motion and a physical pinch.

The arm is position-controlled like the real controller: joint trajectories respect the
controller's speed limits and are followed exactly (the joints are set each physics
step while the cloth is simulated). It stands on a pedestal that rides a linear rail
(the cell frame's y axis, docs/cell.md); the carriage moves with the same smooth profile
under its own speed limit. Closing the gripper pinches the garment the fingers meet: of
the cloth between the finger pads, only the top layer (the garment met nearest the palm,
the first surface the descending fingers touched) is anchored, its vertices between the
pads (or, where a coarse mesh has none there, the corners of the triangle under the jaw's
axis), each to the finger on its side (docs/pybullet_cloth.md: anchors are the working
practice, with robot-cloth collision off for stability). Nothing inside means nothing
is held.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from sim.config import PEDESTAL_HALF_M
from sim.scenes import yaw_matrix
from sim.rm65b import (FINGER_LENGTH_M, FINGER_STROKE_M, JOINT_LIMITS, MAX_SPEED, forward_kinematics,
                       write_urdf)

FINGER_WIDTH_M = 0.02  # pad width across the jaw (the URDF finger box's x size)
PINCH_MARGIN_M = 0.012  # cloth within this of a pad counts as between the fingers (collision margin, cloth thickness)
# Along the gripper axis (TCP frame z, palm to tips): from the finger base to the tips, with the margin.
# The TCP is 15 mm above the tips.
PAD_Z_RANGE_M = (-(FINGER_LENGTH_M - 0.015) - PINCH_MARGIN_M, 0.015 + PINCH_MARGIN_M)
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


HOLD_FORCE = 1e4  # N m / N: joint motors far stronger than any garment's pull


class SimArm:
    """The arm on its rail carriage in a world client.

    ``cell_origin`` / ``cell_yaw`` place the cell frame in the world (the rail's middle at the
    arm base's height); the carriage starts at 0 and moves within ``rail_travel`` (m).
    """

    def __init__(self, client, workdir: Path, cell_origin: np.ndarray, cell_yaw: float, speed_scale: float = 0.6,
                 rail_travel: tuple[float, float] = (0.0, 0.0), rail_speed_mps: float = 0.8):
        self.client = client
        self.base_yaw = float(cell_yaw)
        self.speed_scale = speed_scale  # fraction of the controller's joint speed limits used
        self.rail_travel = (float(rail_travel[0]), float(rail_travel[1]))
        self.rail_speed_mps = float(rail_speed_mps)
        self.rail_s = 0.0  # carriage position along the cell y axis (m)
        self.T_world_cell = np.eye(4)
        self.T_world_cell[:3, :3] = yaw_matrix(cell_yaw)
        self.T_world_cell[:3, 3] = np.asarray(cell_origin, dtype=np.float64)
        self.T_cell_world = np.linalg.inv(self.T_world_cell)
        base_z = self.T_world_cell[2, 3]
        c = client
        quat = c.getQuaternionFromEuler([0, 0, cell_yaw])
        half = [PEDESTAL_HALF_M, PEDESTAL_HALF_M, base_z / 2]
        self.pedestal = c.createMultiBody(0, c.createCollisionShape(c.GEOM_BOX, halfExtents=half),
                                          c.createVisualShape(c.GEOM_BOX, halfExtents=half, rgbaColor=[0.3, 0.3, 0.32, 1]),
                                          basePosition=[*self.T_world_cell[:2, 3], base_z / 2], baseOrientation=quat)
        urdf = write_urdf(Path(workdir) / "rm65b_gripper.urdf")
        self.body = client.loadURDF(str(urdf), self.T_world_cell[:3, 3].tolist(), quat, useFixedBase=True)
        joints = {client.getJointInfo(self.body, i)[1].decode(): i for i in range(client.getNumJoints(self.body))}
        links = {client.getJointInfo(self.body, i)[12].decode(): i for i in range(client.getNumJoints(self.body))}
        self.arm_joints = [joints[f"joint_{k}"] for k in range(1, 7)]
        self.finger_joints = [joints["finger_left_joint"], joints["finger_right_joint"]]
        self.finger_links = {1: links["finger_left"], -1: links["finger_right"]}
        self.tcp_link = links["tcp"]
        self.links = [-1] + list(range(client.getNumJoints(self.body)))
        for link in self.links:  # a stiff, position-controlled arm: nothing rigid pushes it off its path
            client.setCollisionFilterGroupMask(self.body, link, 0, 0)
        self._quat = quat
        self.q = HOME_Q.copy()
        self.opening = FINGER_STROKE_M
        self._apply(self.q, self.opening)
        self.pinch = Pinch()

    @property
    def T_world_base(self) -> np.ndarray:
        """(4, 4) world pose of the arm's base frame: the cell frame moved by the carriage along y."""
        T = self.T_world_cell.copy()
        T[:3, 3] += self.T_world_cell[:3, 1] * self.rail_s
        return T

    def to_cell(self, points_world: np.ndarray) -> np.ndarray:
        """World points (..., 3) in the cell frame."""
        T = self.T_cell_world
        return np.asarray(points_world, dtype=np.float64) @ T[:3, :3].T + T[:3, 3]

    @property
    def base_in_cell(self) -> np.ndarray:
        """(3,) the arm base's origin in the cell frame."""
        return np.array([0.0, self.rail_s, 0.0])

    def ignore_collisions_with(self, body: int) -> None:
        """Robot-cloth contact off on every link and the pedestal: anchored cloth with contact on explodes
        (docs/pybullet_cloth.md); the pedestal is part of the robot."""
        for link in self.links:
            self.client.setCollisionFilterPair(self.body, body, link, -1, 0)
        self.client.setCollisionFilterPair(self.pedestal, body, -1, -1, 0)

    def _place_carriage(self) -> None:
        p = self.T_world_base[:3, 3]
        self.client.resetBasePositionAndOrientation(self.body, p.tolist(), self._quat)
        self.client.resetBasePositionAndOrientation(self.pedestal, [p[0], p[1], p[2] / 2], self._quat)

    def move_rail(self, s_target: float, step: Callable[[], None], dt: float) -> None:
        """Drive the carriage to ``s_target`` (m, cell y) with a cosine profile under the rail's speed limit."""
        lo, hi = self.rail_travel
        if not lo - 1e-9 <= s_target <= hi + 1e-9:
            raise ValueError(f"rail target {s_target:.3f} m is outside the rail's travel [{lo}, {hi}] m")
        delta = float(s_target) - self.rail_s
        if abs(delta) < 1e-6:
            return
        n = max(1, int(np.ceil(abs(delta) * (np.pi / 2) / self.rail_speed_mps / dt)))
        start = self.rail_s
        for i in range(1, n + 1):
            self.rail_s = start + (0.5 - 0.5 * np.cos(np.pi * i / n)) * delta
            self._place_carriage()
            step()

    def hold(self) -> None:
        """Set every joint back to its commanded position, at rest, and have strong position motors hold it there
        (they persist through later steps, the still holds included): the real arm is stiff, while PyBullet's
        default joint motors give way to a hanging garment."""
        self._apply(self.q, self.opening)
        joints = self.arm_joints + self.finger_joints
        self.client.setJointMotorControlArray(self.body, joints, self.client.POSITION_CONTROL,
                                              targetPositions=[*self.q, self.opening, self.opening],
                                              forces=[HOLD_FORCE] * len(joints))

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

    def close_gripper(self, cloths: dict[int, tuple[Callable[[], np.ndarray], np.ndarray]],
                      step: Callable[[], None]) -> Pinch:
        """Close the jaw on the top layer: the garment between the pads whose cloth lies nearest the palm.

        ``cloths`` maps each cloth body to a function returning its (V, 3) world vertices and its
        (F, 3) triangles. The fingers descend onto the garment they meet first; a garment below it
        is pressed under, not lifted, so only the top garment is anchored (``jaw_contact``).
        """
        T_tcp_world = np.linalg.inv(self.tcp_world())
        pinch = Pinch()
        between: dict[int, tuple[np.ndarray, float, np.ndarray]] = {}  # body -> (held vertices, depth met, local)
        for body, (vertices, faces) in cloths.items():
            local = (T_tcp_world[:3, :3] @ vertices().T).T + T_tcp_world[:3, 3]
            contact = jaw_contact(local, faces, self.opening)
            if contact is not None:
                between[body] = (*contact, local)
        if between:  # the top layer: the cloth met nearest the palm
            top = min(between, key=lambda b: between[b][1])
            held, _, local = between[top]
            for i in held:
                side = 1 if local[i, 1] >= 0 else -1
                pinch.anchors.append(self.client.createSoftBodyAnchor(top, int(i), self.body, self.finger_links[side]))
            pinch.vertices[top] = held.tolist()
        self.opening = 0.004 if not pinch.empty else 0.0  # closed on cloth, or on nothing
        self._apply(self.q, self.opening)
        step()
        self.pinch = pinch
        return pinch


def jaw_contact(local: np.ndarray, faces: np.ndarray, opening: float) -> tuple[np.ndarray, float] | None:
    """What a jaw open ``opening`` (m per finger) holds of one cloth, or None when the cloth is not between its pads.

    ``local`` are the cloth's (V, 3) vertices in the TCP frame (x across the pads, y along the
    fingers' travel, z along the gripper axis from the palm to the tips), ``faces`` its (F, 3)
    triangles. Held: the vertices between the pads; where there are none, the corners of the
    triangle the jaw's axis passes through between them. A coarse mesh (a top's vertices lie
    5.5 cm apart, the pads are 2 cm wide) can put no vertex between the pads where its cloth
    plainly runs between them: the triangle under the axis is that cloth. Also returned: the
    depth (local z) at which the descending fingers met the cloth, which decides the top layer.
    """
    half_gap = opening + PINCH_MARGIN_M  # each finger travels ``opening`` from the centre plane
    z_lo, z_hi = PAD_Z_RANGE_M
    inside = ((np.abs(local[:, 0]) <= FINGER_WIDTH_M / 2 + PINCH_MARGIN_M) & (np.abs(local[:, 1]) <= half_gap) &
              (local[:, 2] >= z_lo) & (local[:, 2] <= z_hi))
    if inside.any():
        return np.nonzero(inside)[0], float(local[inside, 2].min())
    crossings = [(face, z) for face, z in axis_crossings(local, faces) if z_lo <= z <= z_hi]
    if not crossings:
        return None
    face, z = min(crossings, key=lambda c: c[1])  # the layer nearest the palm, where the cloth folds over itself
    return np.sort(face), z


def axis_crossings(local: np.ndarray, faces: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """The triangles the gripper's axis (local x = y = 0) passes through, each with the axis's z there.

    ``local`` are the cloth's (V, 3) vertices in the TCP frame, ``faces`` its (F, 3) triangles.
    """
    faces = np.asarray(faces)
    tri = local[faces]  # (F, 3 corners, 3)
    a, b, c = tri[:, 0, :2], tri[:, 1, :2], tri[:, 2, :2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    ok = np.abs(det) > 1e-12  # a triangle seen edge-on has no inside
    safe = np.where(ok, det, 1.0)
    w1 = (-a[:, 0] * (c[:, 1] - a[:, 1]) + (c[:, 0] - a[:, 0]) * a[:, 1]) / safe  # barycentric weights of (0, 0)
    w2 = (-(b[:, 0] - a[:, 0]) * a[:, 1] + a[:, 0] * (b[:, 1] - a[:, 1])) / safe
    w0 = 1.0 - w1 - w2
    hit = ok & (w0 >= 0) & (w1 >= 0) & (w2 >= 0)
    z = w0 * tri[:, 0, 2] + w1 * tri[:, 1, 2] + w2 * tri[:, 2, 2]
    return [(faces[f], float(z[f])) for f in np.nonzero(hit)[0]]
