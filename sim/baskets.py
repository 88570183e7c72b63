"""Per-category baskets on the floor around the arm: layout, PyBullet bodies, and "is it inside".

Each garment category has its own open bin (the paper's protocol); bins stand on two arcs
around the arm's base on the side away from the furniture, within top-down reach.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.config import BasketConfig
from sim.scenes import to_local_xy

WALL_M = 0.01


@dataclass
class Basket:
    name: str  # the category it collects
    centre: np.ndarray  # (3,) world, centre of the floor of the bin
    yaw: float
    size: float
    height: float

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Which (N, 3) world points lie within the bin's walls and below its rim."""
        local = to_local_xy(points, self.centre[:2], self.yaw)
        return (np.all(np.abs(local) <= self.size / 2, axis=1) & (points[:, 2] >= self.centre[2] - 0.01)
                & (points[:, 2] <= self.centre[2] + self.height))

    def release_point(self, above_rim: float) -> np.ndarray:
        return self.centre + np.array([0.0, 0.0, self.height + above_rim])


def basket_layout(categories: list[str], T_world_base: np.ndarray, cfg: BasketConfig) -> list[Basket]:
    """Bins on an inner and an outer arc behind the arm (its base x axis points into the furniture).

    Each bin stands on a stand so that its rim is ``rim_below_base_m`` under the arm's base:
    low bins on the floor are out of the RM65-B's reach with the gripper pointing down.
    """
    floor_z = max(0.0, T_world_base[2, 3] - cfg.rim_below_base_m - cfg.height_m)
    n = len(categories)
    inner = min(3, n)
    slots = [(cfg.inner_radius_m, a) for a in np.linspace(135, 225, inner)] if inner > 1 else [(cfg.inner_radius_m, 180.0)]
    outer = n - inner
    if outer:
        slots += [(cfg.outer_radius_m, a) for a in np.linspace(105, 255, outer)]
    yaw = float(np.arctan2(T_world_base[1, 0], T_world_base[0, 0]))
    out = []
    for name, (r, angle) in zip(categories, slots):
        a = np.deg2rad(angle)
        p = T_world_base @ np.array([r * np.cos(a), r * np.sin(a), 0.0, 1.0])
        out.append(Basket(name, np.array([p[0], p[1], floor_z]), yaw + a, cfg.size_m, cfg.height_m))
    return out


def build_basket(client, basket: Basket, colour: tuple[float, float, float]) -> int:
    """One static multi-shape body: a stand down to the floor, the bin's floor and four walls."""
    h, s, w = basket.height, basket.size, WALL_M
    parts = [((0, 0, w / 2), (s / 2, s / 2, w / 2))]
    if basket.centre[2] > 0.01:
        stand = basket.centre[2]
        parts.append(((0, 0, -stand / 2), (s / 2 - 0.02, s / 2 - 0.02, stand / 2)))
    for sx, sy, hx, hy in ((1, 0, w / 2, s / 2), (-1, 0, w / 2, s / 2), (0, 1, s / 2, w / 2), (0, -1, s / 2, w / 2)):
        parts.append(((sx * (s / 2 - w / 2), sy * (s / 2 - w / 2), h / 2), (hx, hy, h / 2)))
    cols = [client.createCollisionShape(client.GEOM_BOX, halfExtents=list(he)) for _, he in parts]
    vis = [client.createVisualShape(client.GEOM_BOX, halfExtents=list(he), rgbaColor=[*colour, 1]) for _, he in parts]
    quat = client.getQuaternionFromEuler([0, 0, basket.yaw])
    return client.createMultiBody(
        baseMass=0, basePosition=basket.centre.tolist(), baseOrientation=quat,
        linkMasses=[0] * len(parts), linkCollisionShapeIndices=cols, linkVisualShapeIndices=vis,
        linkPositions=[list(p) for p, _ in parts], linkOrientations=[[0, 0, 0, 1]] * len(parts),
        linkInertialFramePositions=[[0, 0, 0]] * len(parts), linkInertialFrameOrientations=[[0, 0, 0, 1]] * len(parts),
        linkParentIndices=[0] * len(parts), linkJointTypes=[client.JOINT_FIXED] * len(parts),
        linkJointAxis=[[0, 0, 1]] * len(parts))
