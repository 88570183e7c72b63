"""Per-category baskets on the floor around the arm: layout, PyBullet bodies, and "is it inside".

Each garment category has its own open tub (the paper's protocol). The tubs stand in one
row behind the rail, each on a stand that puts its floor a fixed depth below the arm
base, so the carriage can stop in front of any of them and the arm can lower a held
garment into it until the cloth rests on the tub floor (docs/cell.md).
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
    centre: np.ndarray  # (3,) world, centre of the floor of the tub
    yaw: float  # of the cell frame: the tub's width runs along the rail
    width: float  # along the row
    depth: float  # away from the rail
    height: float

    @property
    def half_extents(self) -> np.ndarray:
        return np.array([self.depth / 2, self.width / 2])

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Which (N, 3) world points lie within the tub's walls and below its rim."""
        local = to_local_xy(points, self.centre[:2], self.yaw)
        return (np.all(np.abs(local) <= self.half_extents, axis=1) & (points[:, 2] >= self.centre[2] - 0.01)
                & (points[:, 2] <= self.centre[2] + self.height))


def tub_widths(categories: list[str], cfg: BasketConfig) -> np.ndarray:
    """(n,) each category's tub width along the row (m)."""
    return np.array([float(cfg.widths_m.get(c, cfg.width_m)) for c in categories])


def row_positions(categories: list[str], cfg: BasketConfig) -> np.ndarray:
    """(n,) tub centres along the row (cell y, m), in the categories' order, the row centred on the rail's middle."""
    w = tub_widths(categories, cfg)
    left_edges = np.concatenate([[0.0], np.cumsum(w + cfg.gap_m)[:-1]])
    centres = left_edges + w / 2
    return centres - (left_edges[-1] + w[-1]) / 2


def basket_layout(categories: list[str], T_world_cell: np.ndarray, cfg: BasketConfig) -> list[Basket]:
    """One tub per category in a row behind the rail (cell -x), in the categories' order along +y."""
    floor_z = max(0.0, T_world_cell[2, 3] - cfg.floor_below_base_m)
    yaw = float(np.arctan2(T_world_cell[1, 0], T_world_cell[0, 0]))
    out = []
    for name, y, w in zip(categories, row_positions(categories, cfg), tub_widths(categories, cfg)):
        p = T_world_cell @ np.array([-cfg.row_offset_m, y, 0.0, 1.0])
        out.append(Basket(name, np.array([p[0], p[1], floor_z]), yaw, float(w), cfg.depth_m, cfg.height_m))
    return out


def build_basket(client, basket: Basket, colour: tuple[float, float, float]) -> int:
    """One static multi-shape body: a stand down to the floor, the bin's floor and four walls."""
    h, w = basket.height, WALL_M
    dx, dy = basket.half_extents
    parts = [((0, 0, w / 2), (dx, dy, w / 2))]
    if basket.centre[2] > 0.01:
        stand = basket.centre[2]
        parts.append(((0, 0, -stand / 2), (dx - 0.02, dy - 0.02, stand / 2)))
    for sx, sy, hx, hy in ((1, 0, w / 2, dy), (-1, 0, w / 2, dy), (0, 1, dx, w / 2), (0, -1, dx, w / 2)):
        parts.append(((sx * (dx - w / 2), sy * (dy - w / 2), h / 2), (hx, hy, h / 2)))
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
