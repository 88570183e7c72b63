"""Household scenes: a living-room sofa and a bedroom bed, with floor and walls, built from boxes.

A scene is first described as data (``SceneLayout``: boxes with colours and textures, the
work surface where garments are dropped), drawn from the seed with layout jitter, then
built in a PyBullet client. Keeping the description separate lets tests and the preview
reason about the layout without a physics engine.
"""
from __future__ import annotations

import colorsys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim.config import SCENE_TYPES, SceneConfig
from sim.textures import save_texture, upholstery_texture, wood_texture


@dataclass
class Box:
    """An axis-aligned (in the furniture frame) static box with a look."""
    name: str
    centre: np.ndarray  # (3,) m, furniture frame
    half_extents: np.ndarray  # (3,) m
    texture: np.ndarray | None = field(default=None, repr=False)  # (T, T, 3) uint8, or None for a plain colour
    colour: tuple[float, float, float] = (1.0, 1.0, 1.0)  # multiplies the texture (RGB 0-1)


def yaw_matrix(yaw: float) -> np.ndarray:
    """(3, 3) rotation about the world z axis by ``yaw`` radians."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def to_world_xy(local: np.ndarray, centre_xy: np.ndarray, yaw: float) -> np.ndarray:
    """World x, y of ``local`` (..., 2) coordinates in a frame at ``centre_xy`` turned by ``yaw``."""
    c, s = np.cos(yaw), np.sin(yaw)
    x, y = local[..., 0], local[..., 1]
    return centre_xy + np.stack([c * x - s * y, s * x + c * y], axis=-1)


def to_local_xy(points: np.ndarray, centre_xy: np.ndarray, yaw: float) -> np.ndarray:
    """(N, 2) coordinates of world points (N, >=2) in a frame at ``centre_xy`` turned by ``yaw``."""
    c, s = np.cos(-yaw), np.sin(-yaw)
    d = points[:, :2] - centre_xy
    return np.column_stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]])


@dataclass
class WorkSurface:
    """Where garments lie: the seat or mattress top, in world coordinates."""
    centre: np.ndarray  # (3,) m, z = top of the surface
    half_size: np.ndarray  # (2,) m, the drop region's half extents along the furniture's x and y
    yaw: float  # rad, furniture yaw; the region is rotated with it

    def to_world(self, local: np.ndarray) -> np.ndarray:
        """World x, y of ``local`` (..., 2) coordinates in the region's own frame."""
        return to_world_xy(local, self.centre[:2], self.yaw)


@dataclass
class SceneLayout:
    scene_type: str
    boxes: list[Box]  # furniture frame
    origin: np.ndarray  # (3,) world position of the furniture frame
    yaw: float  # rad
    surface: WorkSurface
    furniture_bounds: np.ndarray  # (2, 2) world x/y min and max over the furniture, for "fell off" tests
    metadata: dict
    approach: "Approach"


@dataclass
class Approach:
    """Where a robot can stand: the middle of the furniture's open edge, and the way into it."""
    edge_point: np.ndarray  # (3,) world, at the surface height
    inward: np.ndarray  # (2,) world unit vector pointing into the furniture


def _fabric_colour(rng: np.random.Generator, value: tuple[float, float]) -> np.ndarray:
    return np.array(colorsys.hsv_to_rgb(rng.uniform(0, 1), rng.uniform(0.05, 0.6), rng.uniform(*value)))


def _room(rng: np.random.Generator, back_wall_y: float, boxes: list[Box]) -> None:
    """Floor and the two walls a corner-facing camera may see."""
    # Thick, so cloth sliding off the furniture cannot tunnel through it.
    boxes.append(Box("floor", np.array([0.0, 0.0, -0.25]), np.array([4.0, 4.0, 0.25]), wood_texture(rng)))
    wall = _fabric_colour(rng, (0.55, 0.95))
    paint = upholstery_texture(rng, wall * 0.98, 64)
    boxes.append(Box("wall_back", np.array([0.0, back_wall_y + 0.05, 1.25]), np.array([4.0, 0.05, 1.25]), paint))
    side = rng.choice([-1.0, 1.0])
    boxes.append(Box("wall_side", np.array([side * 2.2, 0.0, 1.25]), np.array([0.05, 4.0, 1.25]), paint))


def _sofa(rng: np.random.Generator) -> tuple[list[Box], np.ndarray, np.ndarray, dict]:
    width, depth = rng.uniform(1.6, 2.0), rng.uniform(0.55, 0.65)
    seat_top = rng.uniform(0.42, 0.48)
    cushions = int(rng.integers(2, 4))
    cover = _fabric_colour(rng, (0.2, 0.8))
    boxes = [Box("sofa_base", np.array([0.0, 0.0, (seat_top - 0.12) / 2]),
                 np.array([width / 2, depth / 2, (seat_top - 0.12) / 2]), upholstery_texture(rng, cover * 0.85))]
    gap = 0.01
    cw = (width - gap * (cushions - 1)) / cushions
    for i in range(cushions):
        x = -width / 2 + cw / 2 + i * (cw + gap)
        boxes.append(Box(f"seat_cushion_{i}", np.array([x, -0.01, seat_top - 0.06]),
                         np.array([cw / 2, depth / 2 - 0.01, 0.06]), upholstery_texture(rng, cover)))
    back_t = rng.uniform(0.18, 0.24)
    back_top = seat_top + rng.uniform(0.35, 0.45)
    boxes.append(Box("backrest", np.array([0.0, depth / 2 + back_t / 2, back_top / 2]),
                     np.array([width / 2 + 0.18, back_t / 2, back_top / 2]), upholstery_texture(rng, cover * 0.9)))
    arm_w, arm_top = rng.uniform(0.14, 0.2), seat_top + rng.uniform(0.15, 0.22)
    for side in (-1, 1):
        boxes.append(Box(f"armrest_{'l' if side < 0 else 'r'}",
                         np.array([side * (width / 2 + arm_w / 2), 0.0, arm_top / 2]),
                         np.array([arm_w / 2, depth / 2, arm_top / 2]), upholstery_texture(rng, cover * 0.9)))
    surface_centre = np.array([0.0, -0.02, seat_top])
    half = np.array([min(0.6, width / 2 - 0.15), depth / 2 - 0.1])
    meta = {"width_m": round(width, 3), "depth_m": round(depth, 3), "seat_height_m": round(seat_top, 3),
            "cushions": cushions, "cover_rgb": np.round(cover, 3).tolist()}
    back_wall = depth / 2 + back_t + rng.uniform(0.05, 0.3)
    approach = (np.array([0.0, -depth / 2, seat_top]), np.array([0.0, 1.0]))  # the robot stands in front
    return boxes, surface_centre, half, {**meta, "back_wall_y": back_wall, "approach": approach}


def _bed(rng: np.random.Generator) -> tuple[list[Box], np.ndarray, np.ndarray, dict]:
    width, length = rng.uniform(1.3, 1.7), rng.uniform(1.95, 2.1)
    top = rng.uniform(0.5, 0.6)
    frame = _fabric_colour(rng, (0.2, 0.6))
    sheet = _fabric_colour(rng, (0.5, 0.95))
    duvet = _fabric_colour(rng, (0.3, 0.9))
    # The bed runs along y with its head at +y; the camera looks at the middle of the mattress.
    head_y = length / 2
    boxes = [
        Box("bed_frame", np.array([0.0, 0.0, 0.12]), np.array([width / 2 + 0.04, length / 2 + 0.04, 0.12]),
            upholstery_texture(rng, frame)),
        Box("mattress", np.array([0.0, 0.0, (top + 0.24) / 2]), np.array([width / 2, length / 2, (top - 0.24) / 2]),
            upholstery_texture(rng, sheet)),
        Box("headboard", np.array([0.0, head_y + 0.05, (top + 0.45) / 2 + 0.1]),
            np.array([width / 2 + 0.05, 0.05, (top + 0.45) / 2 + 0.1]), upholstery_texture(rng, frame * 0.9)),
    ]
    duvet_len = rng.uniform(0.5, 0.8)
    boxes.append(Box("duvet_fold", np.array([0.0, -length / 2 + duvet_len / 2, top + 0.02]),
                     np.array([width / 2 + 0.02, duvet_len / 2, 0.02]), upholstery_texture(rng, duvet)))
    for i, x in enumerate((-width / 4, width / 4)):
        boxes.append(Box(f"pillow_{i}", np.array([x, head_y - 0.25, top + 0.05]),
                         np.array([width / 4 - 0.04, 0.17, 0.05]), upholstery_texture(rng, sheet * 0.95)))
    surface_centre = np.array([0.0, 0.05, top])
    half = np.array([min(0.6, width / 2 - 0.1), 0.35])
    meta = {"width_m": round(width, 3), "length_m": round(length, 3), "mattress_height_m": round(top, 3),
            "sheet_rgb": np.round(sheet, 3).tolist()}
    approach = (np.array([width / 2, 0.05, top]), np.array([-1.0, 0.0]))  # the robot stands at the bed's side
    return boxes, surface_centre, half, {**meta, "back_wall_y": head_y + 0.1 + rng.uniform(0.0, 0.2),
                                         "approach": approach}


def sample_layout(scene_type: str, cfg: SceneConfig, rng: np.random.Generator) -> SceneLayout:
    """Draw a furniture layout of ``scene_type`` with colour, texture and position jitter."""
    if scene_type not in SCENE_TYPES:
        raise ValueError(f"unknown scene type '{scene_type}'; allowed: {list(SCENE_TYPES)}")
    boxes, surface_local, half, meta = (_sofa if scene_type == "sofa" else _bed)(rng)
    back_wall_y = meta.pop("back_wall_y")
    edge_local, inward_local = meta.pop("approach")
    origin = np.array([*rng.uniform(-cfg.furniture_jitter_m, cfg.furniture_jitter_m, 2), 0.0])
    yaw = float(np.deg2rad(rng.uniform(-cfg.furniture_yaw_jitter_deg, cfg.furniture_yaw_jitter_deg)))
    room: list[Box] = []
    _room(rng, back_wall_y, room)
    rot = yaw_matrix(yaw)
    centre = origin + rot @ surface_local
    corners = []
    for b in boxes:
        for sx in (-1, 1):
            for sy in (-1, 1):
                corners.append(origin + rot @ (b.centre + b.half_extents * np.array([sx, sy, 0])))
    corners = np.array(corners)
    bounds = np.array([corners[:, :2].min(axis=0), corners[:, :2].max(axis=0)])
    # Room boxes are in the world frame (the house does not move with the furniture).
    for b in room:
        b.name = "room_" + b.name
    layout_boxes = [*boxes, *room]
    meta.update({"origin_m": np.round(origin, 4).tolist(), "yaw_deg": round(float(np.rad2deg(yaw)), 3)})
    approach = Approach(origin + rot @ edge_local, (rot[:2, :2] @ inward_local))
    return SceneLayout(scene_type, layout_boxes, origin, yaw, WorkSurface(centre, half, yaw), bounds, meta, approach)


def build_layout(client, layout: SceneLayout, texture_dir: Path, tag: str) -> dict[int, str]:
    """Create the layout's boxes in ``client`` as static bodies; returns body id -> box name.

    Texture files get names unique to ``tag`` because PyBullet caches files by name.
    """
    rot = yaw_matrix(layout.yaw)
    quat = client.getQuaternionFromEuler([0.0, 0.0, layout.yaw])
    bodies: dict[int, str] = {}
    for i, box in enumerate(layout.boxes):
        in_room = box.name.startswith("room_")
        pos = box.centre if in_room else layout.origin + rot @ box.centre
        orn = [0, 0, 0, 1] if in_room else quat
        col = client.createCollisionShape(client.GEOM_BOX, halfExtents=box.half_extents.tolist())
        vis = client.createVisualShape(client.GEOM_BOX, halfExtents=box.half_extents.tolist(),
                                       rgbaColor=[*box.colour, 1.0])
        body = client.createMultiBody(baseMass=0, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                                      basePosition=pos.tolist(), baseOrientation=orn)
        if box.texture is not None:
            tex = client.loadTexture(str(save_texture(box.texture, texture_dir / f"{tag}_box{i}.png")))
            client.changeVisualShape(body, -1, textureUniqueId=tex)
        client.changeDynamics(body, -1, lateralFriction=1.0)
        bodies[body] = box.name
    return bodies
