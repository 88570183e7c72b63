"""Configuration of the simulated world and the dataset generator, with validation.

Each section is a dataclass whose fields carry unit and reason; YAML only fills them
(``graspall.config.from_dict``), and ``validate`` rejects impossible values with the
key name and the allowed values before any work starts.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from graspall.config import (ConfigError, check_seed, deep_merge, from_dict, load_config, project_path, read_yaml,
                             require)
from graspall.hal import validate_grasp_depth
from graspall.protocol import TrialProtocol, validate_protocol

GARMENT_CATEGORIES: tuple[str, ...] = (
    "top", "trousers", "brief", "skirt", "sock", "glove", "hat", "tie", "scarf",
)  # the nine categories the paper names; semantic id = position in the config's list + 1
SCENE_TYPES: tuple[str, ...] = ("sofa", "bed")  # the paper's living-room sofa and bedroom bed
PEDESTAL_HALF_M = 0.08  # half side of the square pedestal (carriage column) the arm stands on


@dataclass
class SceneConfig:
    types: list[str] = field(default_factory=lambda: list(SCENE_TYPES))  # drawn uniformly per scene
    categories: list[str] = field(default_factory=lambda: list(GARMENT_CATEGORIES))  # mask ids 1..K in this order
    garments_min: int = 1  # garments per scene, inclusive range (paper scenes hold a few)
    garments_max: int = 4
    drop_height_m: list[float] = field(default_factory=lambda: [0.08, 0.25])  # above the surface, before settling
    max_tilt_deg: float = 50.0  # random roll/pitch at the drop, so garments land folded
    fold_probability: float = 0.6  # chance a garment starts partly folded (wrinkles, double layers)
    furniture_jitter_m: float = 0.05  # position jitter of the furniture, per axis
    furniture_yaw_jitter_deg: float = 4.0
    physics_dt: float = 1.0 / 300.0  # s; 1/240 rests at the margin (docs/pybullet_cloth.md); 1/300 halves cloth-cloth blow-ups
    settle_max_s: float = 1.6  # s of simulated time at most
    settle_min_s: float = 0.5  # s before the stillness test may stop settling
    settle_speed_mps: float = 0.05  # settled when no vertex moves faster than this
    setup_retries: int = 3  # new layouts tried when a settle fails (garment blown up or off the furniture)
    # Cloth falling onto cloth at the full step can pass through it (its contact misses), and a pair so
    # tangled lifts together as no real pair would (docs/pybullet_cloth.md). Where garments start
    # stacked, the first ``stacked_fall_s`` of the settle is stepped ``stacked_fall_substeps`` times finer,
    # and a settled layout whose cloths still cross is tried again (``reject_crossing_cloth``).
    stacked_fall_s: float = 0.5  # s of simulated time
    stacked_fall_substeps: int = 8  # physics steps per physics_dt while it falls (1: no finer steps)
    reject_crossing_cloth: bool = True
    # A named category's mesh edge length (sim.garments.GARMENT_SPECS) times its factor here; the rest
    # keep theirs. A cloth step costs what the engine's implicit solve over its vertices costs, so
    # coarser meshes are faster (docs/pybullet_cloth.md, "Where a step's time goes"); finer ones drape
    # in more detail, and a narrow garment meshed coarser than its width no longer hangs as cloth does.
    mesh_spacing_scale: dict[str, float] = field(default_factory=dict)
    # Fabric looks. Empty ``fabric_patterns`` = each category's own mix of the four procedural
    # patterns; a list (any of sim.textures.ALL_PATTERNS) is drawn uniformly instead (the
    # real-like domain uses heather, gingham and dots the training sim never shows).
    fabric_patterns: list[str] = field(default_factory=list)
    fabric_saturation: list[float] = field(default_factory=lambda: [0.25, 0.9])  # HSV saturation of fabric colours
    fabric_value: list[float] = field(default_factory=lambda: [0.25, 0.95])  # HSV value (brightness)


@dataclass
class CameraConfig:
    size: int = 256  # px, square images (512 in the paper-scale config)
    fov_deg: float = 60.0  # vertical field of view
    near_m: float = 0.1
    far_m: float = 4.0
    height_m: float = 2.0  # camera above the floor, over the centre of the work surface
    offset_m: list[float] = field(default_factory=lambda: [0.0, 0.0])  # x, y of the camera from the surface centre
    target_offset_m: list[float] = field(default_factory=lambda: [0.0, 0.0])  # where it looks, from the surface centre
    up: list[float] = field(default_factory=lambda: [0.0, 1.0, 0.0])  # world direction that is "up" in the image


@dataclass
class LightingConfig:
    levels: int = 8  # K illumination settings per scene; a group shares geometry, depth and masks
    intensity_max: list[float] = field(default_factory=lambda: [0.6, 0.85])  # brightest setting's light scale
    intensity_min: list[float] = field(default_factory=lambda: [0.0015, 0.003])  # darkest setting's light scale
    spacing_exponent: float = 3.0  # levels are even in intensity ** (1/this): more of them in the dark
    intensity_jitter: float = 0.15  # relative jitter of the inner log-spaced levels (keeps their order)
    ambient_coeff: list[float] = field(default_factory=lambda: [0.35, 0.55])  # renderer ambient at full scale
    diffuse_coeff: list[float] = field(default_factory=lambda: [0.45, 0.7])  # renderer diffuse at full scale
    specular_coeff: float = 0.05
    elevation_deg: list[float] = field(default_factory=lambda: [35.0, 85.0])  # light direction above the horizon
    direction_jitter_deg: float = 12.0  # per-setting wobble of the group's light direction
    bright_temperature_k: list[float] = field(default_factory=lambda: [5000.0, 6500.0])  # daylight end
    dark_temperature_k: list[float] = field(default_factory=lambda: [2500.0, 3500.0])  # warm lamp end
    shadows: bool = True


@dataclass
class SensorConfig:
    """Camera-side degradation applied after rendering: what makes a dark frame look dark."""
    white_balance_k: float = 5500.0  # fixed camera white balance; other light temperatures tint the image
    full_well_e: float = 3000.0  # electrons at a unit-radiance pixel; sets shot noise
    read_noise_e: float = 4.0  # electrons rms, amplified by gain
    auto_gain_strength: float = 0.4  # 0 = fixed gain, 1 = full auto-exposure; partial keeps order
    target_mean: float = 0.18  # linear mean the auto-exposure aims for
    max_gain: float = 8.0  # ISO ceiling: below this the image just gets darker
    adc_bits: int = 10  # quantisation before gain, so dark frames band
    black_level: float = 0.012  # fraction of full scale subtracted and crushed to 0
    gamma: float = 2.2  # display encoding of the linear sensor signal


@dataclass
class OpticsConfig:
    """What a real lens and camera pipeline add to the sensor model; all off by default (the training sim).

    The real-like domain (configs/dataset_real_like.yaml) turns them on, so that adaptation is
    measured on images that differ from the training sim the way a real camera's do.
    """
    vignetting: float = 0.0  # relative light fall-off at the image corner (cos^4-like, radial)
    blur_sigma_px: float = 0.0  # Gaussian lens blur of the scene radiance, at the frame's size
    response: str = "gamma"  # gamma (pure power law) | filmic (a camera's S-shaped tone curve before gamma)
    white_balance_error: float = 0.0  # std of the log red/blue gain error of the auto white balance, per frame
    jpeg_quality: int = 0  # 0 = lossless PNG frames; 1-100 = JPEG-compress each frame at that quality


@dataclass
class DepthNoiseConfig:
    """Optional RGB-D depth sensor model (off by default; for testing depth enhancement)."""
    enabled: bool = False
    sigma_m: float = 0.001  # noise floor
    sigma_per_m2: float = 0.0012  # grows with the square of range, as structured light does
    edge_jump_m: float = 0.02  # a depth step larger than this is an edge; holes appear beside it
    edge_hole_probability: float = 0.5
    dark_albedo: float = 0.08  # surfaces darker than this (linear) lose returns
    dark_hole_probability: float = 0.4
    glancing_deg: float = 70.0  # surfaces seen more obliquely than this lose returns
    glancing_hole_probability: float = 0.6


@dataclass
class DatasetConfig:
    scenes: int = 300  # a few hundred scenes x 8 levels = a few thousand images
    test_fraction: float = 0.15  # split by scene: no scene in both
    seed: int = 0
    # A trial config (e.g. configs/sim_trials.yaml) whose cell every scene is built in: the rail,
    # the arm at its home (observation) pose, the tubs, garments laid in the cell's drop patch,
    # seen by the trials' camera. Its ``world`` section is this config's base: keys given here
    # override it. Empty: the bare furniture scene.
    cell: str = ""


@dataclass
class SimConfig:
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    lighting: LightingConfig = field(default_factory=LightingConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    optics: OpticsConfig = field(default_factory=OpticsConfig)
    depth_noise: DepthNoiseConfig = field(default_factory=DepthNoiseConfig)


def _range(values: list[float], key: str, low: float, high: float) -> None:
    require(len(values) == 2, key, f"expected [min, max], got {values}")
    require(low <= values[0] <= values[1] <= high, key,
             f"expected {low} <= min <= max <= {high}, got {values}")


def validate(cfg: SimConfig) -> SimConfig:
    """Raise ``ConfigError`` naming the first impossible value; return ``cfg`` unchanged otherwise."""
    s, c, l, n, d = cfg.scene, cfg.camera, cfg.lighting, cfg.sensor, cfg.dataset
    require(d.scenes > 0, "dataset.scenes", f"must be a positive count, got {d.scenes}")
    require(0.0 <= d.test_fraction < 1.0, "dataset.test_fraction", f"must be in [0, 1), got {d.test_fraction}")
    check_seed(d.seed, "dataset.seed")
    require(len(s.types) > 0, "scene.types", f"must name at least one of {list(SCENE_TYPES)}")
    for i, t in enumerate(s.types):
        require(t in SCENE_TYPES, f"scene.types[{i}]", f"unknown scene type '{t}'; allowed: {list(SCENE_TYPES)}")
    require(len(s.categories) > 0, "scene.categories", f"must name at least one of {list(GARMENT_CATEGORIES)}")
    for i, cat in enumerate(s.categories):
        require(cat in GARMENT_CATEGORIES, f"scene.categories[{i}]",
                 f"unknown category '{cat}'; allowed: {list(GARMENT_CATEGORIES)}")
    require(len(set(s.categories)) == len(s.categories), "scene.categories", "lists a category twice")
    require(s.garments_min > 0, "scene.garments_min", f"must be a positive count, got {s.garments_min}")
    require(s.garments_max >= s.garments_min, "scene.garments_max",
             f"must be >= scene.garments_min ({s.garments_min}), got {s.garments_max}")
    require(s.garments_max <= 8, "scene.garments_max", f"at most 8 garments fit the work surface, got {s.garments_max}")
    _range(s.drop_height_m, "scene.drop_height_m", 0.0, 1.0)
    require(0 <= s.max_tilt_deg <= 90, "scene.max_tilt_deg", f"must be in [0, 90], got {s.max_tilt_deg}")
    require(0 <= s.fold_probability <= 1, "scene.fold_probability", f"must be in [0, 1], got {s.fold_probability}")
    require(0 < s.physics_dt <= 1 / 120, "scene.physics_dt",
             f"must be in (0, 1/120] s (coarser steps let cloth sink), got {s.physics_dt}")
    require(0 < s.settle_min_s <= s.settle_max_s, "scene.settle_max_s",
             f"need 0 < settle_min_s <= settle_max_s, got {s.settle_min_s}, {s.settle_max_s}")
    require(s.settle_speed_mps > 0, "scene.settle_speed_mps", f"must be positive, got {s.settle_speed_mps}")
    require(s.setup_retries >= 0, "scene.setup_retries", f"must be >= 0, got {s.setup_retries}")
    require(0 <= s.stacked_fall_s <= s.settle_max_s, "scene.stacked_fall_s",
            f"must be in [0, scene.settle_max_s = {s.settle_max_s}] s, got {s.stacked_fall_s}")
    for category, factor in s.mesh_spacing_scale.items():
        require(category in GARMENT_CATEGORIES, f"scene.mesh_spacing_scale.{category}",
                f"unknown category; allowed: {list(GARMENT_CATEGORIES)}")
        require(isinstance(factor, (int, float)) and 0.5 <= factor <= 2.0, f"scene.mesh_spacing_scale.{category}",
                f"must be in [0.5, 2] (a multiple of the category's mesh edge length), got {factor!r}")
    require(isinstance(s.stacked_fall_substeps, int) and 1 <= s.stacked_fall_substeps <= 32,
            "scene.stacked_fall_substeps", f"must be an integer in [1, 32], got {s.stacked_fall_substeps}")
    require(s.furniture_jitter_m >= 0, "scene.furniture_jitter_m", f"must be >= 0, got {s.furniture_jitter_m}")
    from sim.textures import ALL_PATTERNS
    for i, pattern in enumerate(s.fabric_patterns):
        require(pattern in ALL_PATTERNS, f"scene.fabric_patterns[{i}]",
                f"unknown pattern '{pattern}'; allowed: {list(ALL_PATTERNS)}")
    _range(s.fabric_saturation, "scene.fabric_saturation", 0.0, 1.0)
    _range(s.fabric_value, "scene.fabric_value", 0.0, 1.0)

    require(16 <= c.size <= 2048, "camera.size", f"must be an image side in [16, 2048] px, got {c.size}")
    require(1.0 <= c.fov_deg <= 150.0, "camera.fov_deg", f"must be in [1, 150] degrees, got {c.fov_deg}")
    require(c.near_m > 0, "camera.near_m", f"must be positive, got {c.near_m}")
    require(c.far_m > c.near_m, "camera.far_m", f"must exceed camera.near_m ({c.near_m}), got {c.far_m}")
    require(c.far_m * 1000 <= 65535, "camera.far_m", f"must be <= 65.535 m to fit uint16 mm depth, got {c.far_m}")
    require(len(c.offset_m) == 2 and len(c.target_offset_m) == 2, "camera.offset_m",
             "offset_m and target_offset_m are [x, y] pairs")
    require(len(c.up) == 3, "camera.up", f"expected [x, y, z], got {c.up}")
    # The camera must be above the work surface (furniture tops are below 1 m) and the up
    # vector must not be parallel to the viewing direction, or the view is undefined.
    require(1.0 < c.height_m <= 5.0, "camera.height_m", f"must be in (1, 5] m, above the furniture, got {c.height_m}")
    view = [c.target_offset_m[0] - c.offset_m[0], c.target_offset_m[1] - c.offset_m[1], 0.5 - c.height_m]
    norm_v = math.sqrt(sum(v * v for v in view))
    norm_u = math.sqrt(sum(u * u for u in c.up))
    require(norm_u > 0, "camera.up", "must be a non-zero vector")
    cos = abs(sum(a * b for a, b in zip(view, c.up))) / (norm_v * norm_u)
    require(cos < 0.99, "camera.up", f"is parallel to the viewing direction {view}; pick a horizontal up vector")

    require(2 <= l.levels <= 32, "lighting.levels", f"must be in [2, 32] settings per scene, got {l.levels}")
    _range(l.intensity_max, "lighting.intensity_max", 1e-4, 4.0)
    _range(l.intensity_min, "lighting.intensity_min", 1e-5, 4.0)
    require(l.intensity_min[1] < l.intensity_max[0], "lighting.intensity_min",
             f"must stay below lighting.intensity_max {l.intensity_max}, got {l.intensity_min}")
    require(1.0 <= l.spacing_exponent <= 8.0, "lighting.spacing_exponent", f"must be in [1, 8], got {l.spacing_exponent}")
    require(0 <= l.intensity_jitter < 0.5, "lighting.intensity_jitter", f"must be in [0, 0.5), got {l.intensity_jitter}")
    _range(l.ambient_coeff, "lighting.ambient_coeff", 0.0, 1.0)
    _range(l.diffuse_coeff, "lighting.diffuse_coeff", 0.0, 1.0)
    require(0 <= l.specular_coeff <= 1, "lighting.specular_coeff", f"must be in [0, 1], got {l.specular_coeff}")
    _range(l.elevation_deg, "lighting.elevation_deg", 5.0, 90.0)
    _range(l.bright_temperature_k, "lighting.bright_temperature_k", 1000.0, 40000.0)
    _range(l.dark_temperature_k, "lighting.dark_temperature_k", 1000.0, 40000.0)

    require(1000 <= n.white_balance_k <= 40000, "sensor.white_balance_k", f"must be in [1000, 40000] K, got {n.white_balance_k}")
    require(n.full_well_e > 0, "sensor.full_well_e", f"must be positive, got {n.full_well_e}")
    require(n.read_noise_e >= 0, "sensor.read_noise_e", f"must be >= 0, got {n.read_noise_e}")
    require(0 <= n.auto_gain_strength < 1, "sensor.auto_gain_strength",
             f"must be in [0, 1): full auto-exposure would erase the luminance ladder, got {n.auto_gain_strength}")
    require(n.max_gain >= 1, "sensor.max_gain", f"must be >= 1, got {n.max_gain}")
    require(0 < n.target_mean < 1, "sensor.target_mean", f"must be in (0, 1), got {n.target_mean}")
    require(8 <= n.adc_bits <= 16, "sensor.adc_bits", f"must be in [8, 16], got {n.adc_bits}")
    require(0 <= n.black_level < 0.5, "sensor.black_level", f"must be in [0, 0.5), got {n.black_level}")
    require(0.5 <= n.gamma <= 4, "sensor.gamma", f"must be in [0.5, 4], got {n.gamma}")
    o = cfg.optics
    require(0 <= o.vignetting < 1, "optics.vignetting", f"must be in [0, 1), got {o.vignetting}")
    require(0 <= o.blur_sigma_px <= 5, "optics.blur_sigma_px", f"must be in [0, 5] px, got {o.blur_sigma_px}")
    require(o.response in ("gamma", "filmic"), "optics.response", f"unknown response '{o.response}'; allowed: ['gamma', 'filmic']")
    require(0 <= o.white_balance_error <= 0.5, "optics.white_balance_error",
            f"must be in [0, 0.5] (log gain std), got {o.white_balance_error}")
    require(o.jpeg_quality == 0 or 1 <= o.jpeg_quality <= 100, "optics.jpeg_quality",
            f"must be 0 (off) or a JPEG quality in [1, 100], got {o.jpeg_quality}")
    return cfg


def validate_trials(cfg: "TrialConfig") -> "TrialConfig":
    """Raise ``ConfigError`` for an impossible trial setting (and any impossible world setting)."""
    validate(cfg.world)
    a, b = cfg.arm, cfg.baskets
    validate_protocol(cfg.protocol)
    check_seed(cfg.seed, "seed")
    require(0 < a.speed_scale <= 1, "arm.speed_scale", f"must be in (0, 1], got {a.speed_scale}")
    require(0 < a.lower_speed_scale <= 1, "arm.lower_speed_scale", f"must be in (0, 1], got {a.lower_speed_scale}")
    require(a.lift_height_m > 0, "arm.lift_height_m", f"must be positive, got {a.lift_height_m}")
    require(a.carry_height_m > 0, "arm.carry_height_m", f"must be positive (above the base), got {a.carry_height_m}")
    require(0 < a.carry_radius_m <= 0.6, "arm.carry_radius_m",
            f"must be in (0, 0.6] m (the TCP off the arm's axis, within its reach), got {a.carry_radius_m}")
    require(0 <= a.standoff_m <= 1.0, "arm.standoff_m",
            f"must be in [0, 1.0] m (the rail in front of the furniture edge, not inside it), got {a.standoff_m}")
    require(0 <= a.base_above_surface_m <= 1.0, "arm.base_above_surface_m",
            f"must be in [0, 1.0] m (the pedestal puts the base over the seat or mattress), got {a.base_above_surface_m}")
    validate_grasp_depth(a.grasp_depth_m, "arm.grasp_depth_m")
    require(0 < cfg.settle_after_place_s <= 10, "settle_after_place_s",
            f"must be in (0, 10] s (the released garment falls before the judge looks), got {cfg.settle_after_place_s}")
    r = cfg.rail
    _range(r.travel_m, "rail.travel_m", -5.0, 5.0)
    require(r.travel_m[0] <= 0 <= r.travel_m[1], "rail.travel_m", f"must contain 0 (the cell origin), got {r.travel_m}")
    require(r.speed_mps > 0, "rail.speed_mps", f"must be positive, got {r.speed_mps}")
    for name in cfg.world.scene.types:
        require(name in r.centre_along_edge_m, "rail.centre_along_edge_m",
                f"has no entry for scene type '{name}'; give one per scene type in {list(cfg.world.scene.types)}")
    p = cfg.pick_area
    for key in ("reach_m", "across_m", "height_m", "drop_reach_m", "drop_across_m"):
        _range(getattr(p, key), f"pick_area.{key}", -5.0, 5.0)
    require(p.reach_m[0] > 0, "pick_area.reach_m", f"must lie in front of the rail (> 0 m), got {p.reach_m}")
    require(p.reach_m[0] <= p.drop_reach_m[0] and p.drop_reach_m[1] <= p.reach_m[1], "pick_area.drop_reach_m",
            f"must lie inside pick_area.reach_m {p.reach_m}, got {p.drop_reach_m}")
    require(p.across_m[0] <= p.drop_across_m[0] and p.drop_across_m[1] <= p.across_m[1], "pick_area.drop_across_m",
            f"must lie inside pick_area.across_m {p.across_m}, got {p.drop_across_m}")
    require(b.width_m > 0.05 and b.depth_m > 0.05 and b.height_m > 0.05, "baskets.width_m",
            "tubs must be larger than 5 cm in every direction")
    for name, w in b.widths_m.items():
        require(name in cfg.world.scene.categories, f"baskets.widths_m.{name}",
                f"is not one of the trial categories {list(cfg.world.scene.categories)}")
        require(isinstance(w, (int, float)) and 0.05 < w <= 1.0, f"baskets.widths_m.{name}",
                f"must be a tub width in (0.05, 1.0] m, got {w!r}")
    require(b.gap_m >= 0, "baskets.gap_m", f"must be >= 0 (a negative gap overlaps neighbouring tubs), got {b.gap_m}")
    require(b.row_offset_m - b.depth_m / 2 >= PEDESTAL_HALF_M + 0.02, "baskets.row_offset_m",
            f"tubs would overlap the pedestal: need row_offset_m - depth_m / 2 >= {PEDESTAL_HALF_M + 0.02} m, "
            f"got {b.row_offset_m - b.depth_m / 2:.3f}")
    require(0 < b.release_above_floor_m < b.floor_below_base_m, "baskets.release_above_floor_m",
            f"must be in (0, floor_below_base_m = {b.floor_below_base_m}) m, got {b.release_above_floor_m}")
    inner = b.depth_m / 2 - 0.05  # the fingers stay 5 cm inside the walls
    for key in ("lower_start_far_m", "lower_end_far_m"):
        require(-inner <= getattr(b, key) <= inner, f"baskets.{key}",
                f"must be in [-(depth_m / 2 - 0.05), depth_m / 2 - 0.05] = [{-inner:.3f}, {inner:.3f}] m, "
                f"got {getattr(b, key)}")
    require(a.swing_settle_s >= 0, "arm.swing_settle_s", f"must be >= 0 s, got {a.swing_settle_s}")
    require(0 < b.inside_fraction < 1, "baskets.inside_fraction", f"must be in (0, 1), got {b.inside_fraction}")
    rest = cfg.rest
    require(0.02 <= rest.clearance_m <= 1.0, "rest.clearance_m", f"must be in [0.02, 1.0] m, got {rest.clearance_m}")
    require(0 < rest.check_every_s <= rest.clearance_m / 3.0, "rest.check_every_s",
            f"must be in (0, clearance_m / 3 m/s = {rest.clearance_m / 3.0:.3f}] s (cloth moving at up to 3 m/s must "
            f"not cross the clearance between two checks), got {rest.check_every_s}")
    return cfg


def load_sim_config(path: str | Path | None) -> SimConfig:
    """Load and validate a dataset/world config; ``None`` gives the validated defaults.

    A config naming ``dataset.cell`` starts from that trial config's ``world`` section, so the
    dataset's camera, scene and light are the trials' own unless this file says otherwise.
    """
    if path is None:
        return validate(SimConfig())
    data = read_yaml(path)
    cell = (data.get("dataset") or {}).get("cell") if isinstance(data.get("dataset"), dict) else None
    if cell:
        world = read_yaml(cell, f"{path}: dataset.cell").get("world") or {}
        data = deep_merge(world, data)
    try:
        cfg = from_dict(SimConfig, data)
    except ConfigError as exc:
        raise ConfigError(f"{project_path(path)}: {exc}") from None
    if cfg.dataset.cell:
        cell_config(cfg)  # the cell itself must load and validate before any scene
    return validate(cfg)


def cell_config(cfg: SimConfig) -> "TrialConfig":
    """The trial config named by ``cfg.dataset.cell``, with ``cfg`` as its world (validated)."""
    try:
        tc = load_config(TrialConfig, cfg.dataset.cell)
        tc.world = cfg
        return validate_trials(tc)
    except ConfigError as exc:
        raise ConfigError(f"dataset.cell {cfg.dataset.cell}: {exc}") from None


def sim_config_from_dict(data: dict) -> SimConfig:
    """Validated config from an already-parsed mapping (tests, manifests)."""
    return validate(from_dict(SimConfig, data))


# --- closed-loop grasp trials (run_sim.py) ---------------------------------------------------------
# The cell frame: origin at the middle of the rail at the arm base's height, x pointing into the
# furniture, y along the rail, z up. With the carriage at s the arm's own base frame is the cell
# frame moved by s along y; everything the loop sees (grasp points, the camera's extrinsics, the
# served region) is in the cell frame. docs/cell.md describes the cell with its numbers.
@dataclass
class RailConfig:
    """The linear track the arm's pedestal rides on, along the furniture's open edge (cell y)."""
    travel_m: list[float] = field(default_factory=lambda: [-1.3, 1.3])  # carriage range (m); [0, 0] = fixed base
    speed_mps: float = 1.2  # peak carriage speed
    # Where the rail's middle sits, from the furniture edge's middle along the cell y axis, per scene
    # type. The bed's cell y points to its foot; its headboard and wall are 1.1-1.35 m from the
    # mattress middle, so its rail (and the row of tubs) moves 0.6 m towards the foot.
    centre_along_edge_m: dict[str, float] = field(default_factory=lambda: {"sofa": 0.0, "bed": 0.6})


@dataclass
class ArmConfig:
    standoff_m: float = 0.05  # rail line this far out from the furniture's open edge
    base_above_surface_m: float = 0.1  # arm base this far above the seat/mattress top (pedestal height)
    speed_scale: float = 0.8  # fraction of the controller's joint speed limits (faster whips held cloth apart)
    grasp_depth_m: float = 0.012  # TCP below the seen surface point, so the pads straddle the cloth
    lift_height_m: float = 0.15  # straight up from the grasp point after the pinch
    carry_height_m: float = 0.6  # TCP above the arm base in the carry pose (gripper level, cloth hanging below)
    carry_radius_m: float = 0.25  # TCP from the arm's axis in the carry pose
    lower_speed_scale: float = 0.5  # fraction of the joint speed limits while lowering cloth into a basket
    swing_settle_s: float = 0.4  # hold still over the tub before lowering, so the cloth's swing from the ride dies down


@dataclass
class PickAreaConfig:
    """Where grasp points are served and where garments are laid; cell frame, from the furniture edge's middle."""
    reach_m: list[float] = field(default_factory=lambda: [0.2, 0.43])  # served: distance in front of the rail (x)
    across_m: list[float] = field(default_factory=lambda: [-0.6, 0.6])  # served: along the edge (y)
    height_m: list[float] = field(default_factory=lambda: [-0.04, 0.25])  # served: above the work surface (z)
    drop_reach_m: list[float] = field(default_factory=lambda: [0.27, 0.36])  # garment centres are dropped in here
    drop_across_m: list[float] = field(default_factory=lambda: [-0.4, 0.4])


@dataclass
class BasketConfig:
    """Open tubs in one row behind the rail, one per category, each on a stand."""
    width_m: float = 0.28  # along the row (cell y), for a category ``widths_m`` does not name
    # Per category: a garment held by a pinch hangs about 0.4 m wide, so the large ones get wide tubs.
    widths_m: dict[str, float] = field(default_factory=lambda: {
        "top": 0.42, "trousers": 0.42, "skirt": 0.42, "scarf": 0.36, "tie": 0.28,
        "brief": 0.22, "sock": 0.2, "glove": 0.2, "hat": 0.22})
    # Away from the rail (cell x): the near wall 0.11 m behind the rail line, clear of the cloth that trails
    # back towards the arm after the swing (docs/cell.md, "Deeper tubs").
    depth_m: float = 0.5
    height_m: float = 0.32  # wall height: cloth leaning on a wall slides in; the carry pose clears the rims
    gap_m: float = 0.02  # between neighbouring tubs
    row_offset_m: float = 0.36  # tub centres this far behind the rail line (cell -x)
    floor_below_base_m: float = 0.45  # tub floor this far below the arm base (the stand's height follows)
    release_above_floor_m: float = 0.1  # TCP above the tub floor when the gripper opens: the cloth rests there
    # Lowering (docs/cell.md, "The placement alone"): the swing ends over the tub's far side, where the
    # cloth trailing over the near wall is pulled in; the gripper opens still on the far side of the middle,
    # since moving on towards the near wall slides draped cloth out over it.
    lower_start_far_m: float = 0.1  # TCP this far from the tub's middle towards its far side at the carry height
    lower_end_far_m: float = 0.05  # and this far (negative: towards the near side) when the gripper opens
    inside_fraction: float = 0.5  # success: more than this share of the garment's vertices in its tub


@dataclass
class RestConfig:
    """Resting cloth out of the simulation while another garment moves clear of it (a speed-up, not physics)."""
    park: bool = True  # take resting garments far from the moving cloth out of the simulation
    clearance_m: float = 0.1  # woken when the moving cloth's bounding box comes this near; parked beyond twice this
    check_every_s: float = 0.02  # how often the distance is checked (at 3 m/s cloth moves 6 cm in that time)


@dataclass
class TrialConfig:
    world: SimConfig = field(default_factory=SimConfig)  # scene, camera, light, sensor of the trials
    arm: ArmConfig = field(default_factory=ArmConfig)
    rail: RailConfig = field(default_factory=RailConfig)
    pick_area: PickAreaConfig = field(default_factory=PickAreaConfig)
    baskets: BasketConfig = field(default_factory=BasketConfig)
    protocol: TrialProtocol = field(default_factory=TrialProtocol)  # bins, trials, rounds, the loop's settings
    seed: int = 10_000  # the schedule's scenes and lights; disjoint from dataset seeds by default
    settle_after_place_s: float = 0.6  # before the judge looks: the released garment comes to rest
    rest: RestConfig = field(default_factory=RestConfig)
