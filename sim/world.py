"""The simulated world: one PyBullet client (DIRECT, deformable) holding a furniture scene and settled garments.

``World.build_scene`` draws a layout and garments from a random generator, drops the
garments with random poses and steps the cloth until it rests; ``World.capture``
renders the settled scene under a ladder of illumination settings. The robot arm and
the grasp loop build on the same world.
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient
from scipy.spatial.distance import pdist

from graspall.imaging import GREY_WEIGHTS
from sim.camera import OverheadCamera
from sim.config import SimConfig
from sim.depth_sensor import apply_depth_noise
from sim.garments import GarmentSample, cloths_crossing, fold_vertices, sample_garment, stable_stiffness
from sim.lighting import IlluminationSetting, record, render_group, sample_ladder
from sim.scenes import SceneLayout, build_layout, sample_layout
from sim.textures import save_texture


# A parked garment falls freely from PARKING_HEIGHT_M above where it lay, moved PARKING_SPACING_M x its
# instance id along world x: beyond the room (an 8 m floor) and apart from every other parked garment.
PARKING_SPACING_M, PARKING_HEIGHT_M = 1000.0, 10_000.0
BLOWN_UP_SPEED_MPS = 10.0  # a drop from 0.5 m lands at 3 m/s; anything far faster is an exploding cloth
BLOWN_UP_STRETCH = 2.0  # cloth springs stretch by a few percent: two vertices twice their flat span apart is a blow-up


def lies_on_furniture(layout: SceneLayout, vertices: np.ndarray) -> bool:
    """Does most of a cloth lie on the layout's sofa or bed (within its outline, not below its seat by more than 15 cm)?"""
    lo, hi = layout.furniture_bounds
    on_top = np.all((vertices[:, :2] >= lo) & (vertices[:, :2] <= hi), axis=1) & (vertices[:, 2] > layout.surface.centre[2] - 0.15)
    return bool(on_top.mean() >= 0.5)


def overlap_from_above(a: np.ndarray, b: np.ndarray) -> bool:
    """Do two point sets' bounding boxes overlap seen from above (x, y)?"""
    return bool(np.all(a[:, :2].min(axis=0) <= b[:, :2].max(axis=0)) and np.all(b[:, :2].min(axis=0) <= a[:, :2].max(axis=0)))


def _any_stacked(shapes: list[np.ndarray]) -> bool:
    return any(overlap_from_above(a, b) for i, a in enumerate(shapes) for b in shapes[i + 1:])


def crossing_pairs(client, garments: list["Garment"]) -> list[tuple["Garment", "Garment"]]:
    """The pairs of garments whose cloths pass through each other (``cloths_crossing``), in drop order."""
    shapes = [(g, g.vertices(client)) for g in garments]
    return [(a, b) for i, (a, va) in enumerate(shapes) for b, vb in shapes[i + 1:]
            if overlap_from_above(va, vb) and cloths_crossing(va, a.sample.mesh.faces, vb, b.sample.mesh.faces) > 0]


class SceneSetupError(RuntimeError):
    """The garments would not settle into a usable scene after the configured retries."""


@dataclass
class Garment:
    """A garment living in the world as a soft body."""
    body: int
    instance_id: int  # 1..n in drop order; the instance mask's value
    category: str
    category_id: int  # 1..K from the config's category list; the semantic mask's value
    sample: GarmentSample = field(repr=False)
    parked: np.ndarray | None = field(default=None, repr=False)  # (V, 3) where it lies while parked (``park``)

    def vertices(self, client) -> np.ndarray:
        """(V, 3) world positions of the cloth vertices (where it lies, while it is parked)."""
        if self.parked is not None:
            return self.parked.copy()
        _, verts = client.getMeshData(self.body, -1, flags=pybullet.MESH_DATA_SIMULATION_MESH)
        return np.asarray(verts, dtype=np.float64)

    def blown_up(self, client) -> bool:
        """Has the simulation torn this cloth apart (PyBullet's soft-body blow-up, docs/pybullet_cloth.md)?
        Non-finite vertices, or two of them more than ``BLOWN_UP_STRETCH`` times their mesh's widest flat span apart."""
        v = self.vertices(client)
        if not np.all(np.isfinite(v)):
            return True
        return pdist(v).max() > BLOWN_UP_STRETCH * pdist(self.sample.mesh.vertices).max()  # V is a few hundred

    def park(self, client) -> None:
        """Move the cloth out of everyone's reach, so that it touches nothing while it is parked.

        Cloth in contact costs several times what free cloth does (docs/pybullet_cloth.md); parked,
        it falls freely, far from the scene and from every other parked garment (each has its
        own place, by instance id), and is not drawn. ``unpark`` puts it back, still.
        """
        self.parked = self.vertices(client)
        away = np.array([PARKING_SPACING_M * self.instance_id, 0.0, PARKING_HEIGHT_M])
        client.resetMeshData(self.body, vertices=(self.parked + away).tolist())

    def unpark(self, client) -> None:
        """Put a parked garment back exactly where it lay, at rest (its fall's velocity taken away)."""
        client.resetBaseVelocity(self.body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])  # zeroes every node's velocity
        client.resetMeshData(self.body, vertices=self.parked.tolist())
        self.parked = None


@dataclass
class SceneState:
    layout: SceneLayout
    camera: OverheadCamera
    garments: list[Garment]
    furniture: dict[int, str]  # body id -> box name
    settle_s: float  # simulated seconds of settling
    settle_wall_s: float  # wall-clock seconds spent settling, over every layout tried
    attempts: int  # layouts tried before one settled


@dataclass
class Capture:
    """One scene rendered under K settings: the group shares depth and masks."""
    rgb: list[np.ndarray]  # K x (H, W, 3) uint8, brightest first
    luminance: list[float]  # K, mean grey level 0-255
    gain: list[float]  # K, the camera's analogue gain
    settings: list[IlluminationSetting]
    depth: np.ndarray  # (H, W) float32 m, 0 = invalid (sensor model applied if enabled)
    semantic: np.ndarray  # (H, W) uint8, 0 background, 1..K category ids
    instance: np.ndarray  # (H, W) uint8, 0 background, 1..n garment instance ids
    body_ids: np.ndarray  # (H, W) int32 raw renderer body ids (-1 = nothing)


class World:
    """A PyBullet DIRECT client with the deformable world, reset for every scene."""

    def __init__(self, cfg: SimConfig, workdir: Path | None = None, gui: bool = False):
        self.cfg = cfg
        self._tmp = None if workdir is not None else tempfile.TemporaryDirectory(prefix="sim_assets_")
        self.workdir = Path(workdir) if workdir is not None else Path(self._tmp.name)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self._mode = pybullet.GUI if gui else pybullet.DIRECT
        if gui and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
            # PyBullet's GUI exits the whole process when it cannot reach an X server.
            raise RuntimeError("the PyBullet GUI needs a display, and DISPLAY is not set; run without --gui")
        try:
            self.client = BulletClient(connection_mode=self._mode)
        except pybullet.error as exc:
            raise RuntimeError(f"cannot open the PyBullet {'GUI' if gui else 'DIRECT'} client ({exc}); "
                               "the GUI needs a display") from None
        self._max_speed = 0.0  # fastest vertex speed seen in the last settle, m/s
        self._serial = 0  # asset files are named uniquely: PyBullet caches meshes and textures by file name

    def close(self) -> None:
        if self.client is not None:
            self.client.disconnect()
            self.client = None
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _reconnect(self) -> None:
        self.client.disconnect()
        self.client = BulletClient(connection_mode=self._mode)

    def _reset(self) -> None:
        c = self.client
        c.resetSimulation(pybullet.RESET_USE_DEFORMABLE_WORLD)
        c.setGravity(0, 0, -9.81)
        c.setPhysicsEngineParameter(fixedTimeStep=self.cfg.scene.physics_dt, sparseSdfVoxelSize=0.25)

    def _tag(self) -> str:
        self._serial += 1
        return f"a{self._serial:06d}"

    def build_scene(self, rng: np.random.Generator, scene_type: str | None = None,
                    categories: list[str] | None = None,
                    surface_override: Callable[[SceneLayout], SceneLayout] | None = None) -> SceneState:
        """A settled scene; retries with a new layout when the cloth blows up or slides off.

        ``surface_override`` may move the drop patch (the trials use one the arm can reach).
        """
        sc = self.cfg.scene
        last_reason = ""
        settle_wall = 0.0  # over every layout tried, failed ones included
        # The scene type and garment list are drawn once: a retry re-draws only the layout and
        # the drops, so scenes with more (harder to settle) garments are not under-represented.
        st = scene_type or str(rng.choice(sc.types))
        cats = categories or [str(c) for c in rng.choice(
            sc.categories, size=int(rng.integers(sc.garments_min, sc.garments_max + 1)))]
        for attempt in range(1, sc.setup_retries + 2):
            layout = sample_layout(st, sc, rng)
            if surface_override is not None:
                layout = surface_override(layout)
            if attempt > 1:
                self._reconnect()  # an exploded cloth can leave the engine in a state that hangs the next load
            self._reset()
            furniture = build_layout(self.client, layout, self.workdir, self._tag())
            placed: list[np.ndarray] = []
            garments = [self._drop(rng, layout, cat, i + 1, placed) for i, cat in enumerate(cats)]
            t0 = time.perf_counter()
            settle_s = self._fall_finely() if _any_stacked(placed) else 0.0
            settle_s += self._settle(garments)
            settle_wall += time.perf_counter() - t0
            last_reason = self._check_settled(layout, garments)
            if not last_reason:
                return SceneState(layout, OverheadCamera(self.cfg.camera, layout.surface), garments, furniture,
                                  settle_s, settle_wall, attempt)
        raise SceneSetupError(f"no usable scene after {sc.setup_retries + 1} layouts: {last_reason}; "
                              "try smaller scene.drop_height_m or fewer garments")

    def _drop(self, rng: np.random.Generator, layout: SceneLayout, category: str, instance_id: int,
              placed: list[np.ndarray]) -> Garment:
        """Load one garment above the surface; ``placed`` holds the starting vertices of earlier drops.

        The starting pose (tilted, maybe folded) is lifted until its lowest vertex is
        ``drop_height`` above the surface and above every earlier garment it overlaps:
        cloth that starts inside furniture or another cloth explodes.
        """
        sc, c = self.cfg.scene, self.client
        sample = sample_garment(category, rng, sc.fabric_patterns, tuple(sc.fabric_saturation), tuple(sc.fabric_value),
                                sc.mesh_spacing_scale.get(category, 1.0))
        obj = sample.mesh.write_obj(self.workdir / f"{self._tag()}_{category}.obj")
        surface = layout.surface
        local = rng.uniform(-surface.half_size, surface.half_size)
        xy = surface.to_world(local)
        tilt = np.deg2rad(sc.max_tilt_deg)
        orn = c.getQuaternionFromEuler([rng.uniform(-tilt, tilt), rng.uniform(-tilt, tilt), rng.uniform(-np.pi, np.pi)])
        rot = np.array(c.getMatrixFromQuaternion(orn)).reshape(3, 3)
        shape = fold_vertices(sample.mesh.vertices, rng) if rng.uniform() < sc.fold_probability else sample.mesh.vertices
        start = shape @ rot.T + np.array([*xy, 0.0])
        floor_z = surface.centre[2] + rng.uniform(*sc.drop_height_m)
        for other in placed:
            if overlap_from_above(start, other):
                floor_z = max(floor_z, other[:, 2].max() + 0.03)
        start[:, 2] += floor_z - start[:, 2].min()
        placed.append(start)
        params = dict(
            mass=sample.mass_kg,
            useNeoHookean=0, useMassSpring=1, useBendingSprings=1, useSelfCollision=0, useFaceContact=1,
            springElasticStiffness=stable_stiffness(sample.elastic_stiffness, sample.mass_kg,
                                                    len(sample.mesh.vertices), sc.physics_dt),
            springDampingStiffness=sample.damping,
            springBendingStiffness=sample.bending_stiffness, frictionCoeff=sample.friction,
            # Cloth-cloth contact with stiff repulsion blew up 7 of 16 four-garment scenes; at 1 it was 1 of 16.
            collisionMargin=0.006, repulsionStiffness=1.0)
        # Loaded flat at the drop pose (rest lengths come from the flat mesh), then moved to the start shape.
        body = c.loadSoftBody(str(obj), basePosition=[*xy, floor_z], baseOrientation=orn, **params)
        c.resetMeshData(body, vertices=start.tolist())
        tex = c.loadTexture(str(save_texture(sample.texture, self.workdir / f"{self._tag()}_{category}.png")))
        c.changeVisualShape(body, -1, textureUniqueId=tex, flags=pybullet.VISUAL_SHAPE_DOUBLE_SIDED)
        cat_id = self.cfg.scene.categories.index(category) + 1
        return Garment(body, instance_id, category, cat_id, sample)

    def _fall_finely(self) -> float:
        """Step the first ``scene.stacked_fall_s`` at ``physics_dt / stacked_fall_substeps``; simulated seconds.

        Garments that start stacked land on one another at up to 2 m/s, about 7 mm a step at
        ``physics_dt``, more than the cloth's contact margin, and on most such landings one cloth
        passed partly through the other. Finer steps while they fall keep the contact on most of
        them; a layout that still crosses once settled is laid again (``_check_settled``).
        """
        sc, c = self.cfg.scene, self.client
        if sc.stacked_fall_substeps == 1 or sc.stacked_fall_s == 0:
            return 0.0
        c.setPhysicsEngineParameter(fixedTimeStep=sc.physics_dt / sc.stacked_fall_substeps)
        try:
            for _ in range(int(round(sc.stacked_fall_s / sc.physics_dt)) * sc.stacked_fall_substeps):
                c.stepSimulation()
        finally:
            c.setPhysicsEngineParameter(fixedTimeStep=sc.physics_dt)
        return sc.stacked_fall_s

    def _settle(self, garments: list[Garment]) -> float:
        """Step until no cloth vertex moves faster than the threshold (after a minimum time)."""
        sc, c = self.cfg.scene, self.client
        chunk = max(1, int(round(0.05 / sc.physics_dt)))
        steps_max = int(round(sc.settle_max_s / sc.physics_dt))
        steps_min = int(round(sc.settle_min_s / sc.physics_dt))
        prev = np.concatenate([g.vertices(c) for g in garments])
        steps = 0
        self._max_speed = 0.0
        while steps < steps_max:
            for _ in range(chunk):
                c.stepSimulation()
            steps += chunk
            now = np.concatenate([g.vertices(c) for g in garments])
            speed = np.abs(now - prev).max() / (chunk * sc.physics_dt)
            prev = now
            self._max_speed = max(self._max_speed, float(speed)) if np.isfinite(speed) else np.inf
            if not np.isfinite(speed) or speed > BLOWN_UP_SPEED_MPS:
                break  # exploding: the check after settling rejects the layout without wasting more steps
            if steps >= steps_min and speed < sc.settle_speed_mps:
                break
        return steps * sc.physics_dt

    def _check_settled(self, layout: SceneLayout, garments: list[Garment]) -> str:
        """Empty string when every garment rests sanely on the furniture, else why not."""
        for g in garments:
            v = g.vertices(self.client)
            if not np.all(np.isfinite(v)):
                return f"{g.category} cloth blew up (non-finite vertices)"
            if v[:, 2].min() < -0.05 or np.ptp(v, axis=0).max() > 3.0 or self._max_speed > BLOWN_UP_SPEED_MPS:
                return f"{g.category} cloth blew up (fell through the floor or stretched)"
            if not lies_on_furniture(layout, v):
                return f"{g.category} slid off the {layout.scene_type}"
        crossing = crossing_pairs(self.client, garments) if self.cfg.scene.reject_crossing_cloth else []
        if crossing:
            a, b = crossing[0]
            return f"the {a.category} and {b.category} cloth pass through each other"
        return ""

    def capture(self, state: SceneState, rng: np.random.Generator,
                settings: list[IlluminationSetting] | None = None) -> Capture:
        """Render the settled scene under a sampled (or given) illumination ladder."""
        settings = settings or sample_ladder(self.cfg.lighting, rng)
        radiance, base = render_group(self.client, state.camera, settings)
        readings = [record(r, self.cfg, rng) for r in radiance]
        semantic = np.zeros(base.segmentation.shape, dtype=np.uint8)
        instance = np.zeros(base.segmentation.shape, dtype=np.uint8)
        for g in state.garments:
            hit = base.segmentation == g.body
            semantic[hit] = g.category_id
            instance[hit] = g.instance_id
        albedo_grey = base.rgb @ GREY_WEIGHTS
        depth = apply_depth_noise(base.depth, albedo_grey, state.camera.intrinsics, self.cfg.depth_noise, rng)
        return Capture([r.rgb for r in readings], [r.luminance for r in readings], [r.gain for r in readings],
                       settings, depth, semantic, instance, base.segmentation)
