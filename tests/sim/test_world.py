"""The settled world and its renders: masks agree with the garments, camera geometry, light and sensor."""
from __future__ import annotations

import numpy as np
import pytest

from graspall.imaging import luminance
from sim.config import SimConfig
from sim.lighting import degrade, sample_ladder, temperature_rgb
from sim.world import World, crossing_pairs
from tests.conftest import tiny_config


@pytest.fixture(scope="module")
def world():
    cfg = tiny_config(garments_min=3, garments_max=3)
    cfg.camera.size = 128
    with World(cfg) as w:
        yield w


@pytest.fixture(scope="module")
def scene(world):
    rng = np.random.default_rng(11)
    state = world.build_scene(rng, scene_type="bed", categories=["top", "sock", "tie"])
    return state, world.capture(state, rng)


def test_garments_rest_on_the_furniture(world, scene):
    state, _ = scene
    top = state.layout.surface.centre[2]
    for g in state.garments:
        v = g.vertices(world.client)
        assert np.isfinite(v).all()
        assert np.median(v[:, 2]) > top - 0.1, f"{g.category} is not on the bed"


def test_masks_agree_with_rendered_bodies(scene):
    state, cap = scene
    ids_present = set(np.unique(cap.semantic)) - {0}
    assert ids_present <= {g.category_id for g in state.garments}
    assert ids_present, "no garment is visible from the overhead camera"
    for g in state.garments:
        body_px = cap.body_ids == g.body
        assert (cap.instance == g.instance_id).sum() == body_px.sum()
        assert np.all(cap.semantic[body_px] == g.category_id), f"{g.category} pixels carry another id"
    garment_bodies = {g.body for g in state.garments}
    background = ~np.isin(cap.body_ids, list(garment_bodies))
    assert np.all(cap.semantic[background] == 0) and np.all(cap.instance[background] == 0)


def test_depth_deprojects_onto_the_garments(scene):
    state, cap = scene
    cam = state.camera
    K, T = cam.intrinsics, cam.T_world_cam
    g = max(state.garments, key=lambda g: (cap.instance == g.instance_id).sum())
    v, u = np.nonzero(cap.instance == g.instance_id)
    z = cap.depth[v, u]
    pts_cam = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z, np.ones_like(z)])
    pts = (T @ pts_cam)[:3].T
    lo = state.layout.surface.centre[2] - 0.2
    assert np.all(pts[:, 2] > lo) and np.all(pts[:, 2] < state.layout.surface.centre[2] + 0.3)
    assert np.all(cap.depth > 0), "walls and floor fill the view: no invalid depth without the sensor model"


def test_luminance_falls_monotonically_across_the_group(scene):
    _, cap = scene
    lum = cap.luminance
    assert all(a > b for a, b in zip(lum, lum[1:])), f"luminance ladder not monotonic: {lum}"
    assert lum[0] > 5 * lum[-1]
    assert all(abs(luminance(img) - l) < 1e-6 for img, l in zip(cap.rgb, lum))


def test_depth_and_masks_are_shared_by_the_group(scene):
    _, cap = scene
    assert len(cap.rgb) == len(cap.settings) == 4
    assert cap.depth.dtype == np.float32 and cap.semantic.dtype == np.uint8 and cap.instance.dtype == np.uint8
    assert all(img.shape == (*cap.depth.shape, 3) and img.dtype == np.uint8 for img in cap.rgb)


def test_renderer_shading_is_linear_in_the_light_coefficients(world, scene):
    state, _ = scene
    cam, c = state.camera, world.client
    args = dict(light_direction=np.array([0.3, 0.2, 1.0]), light_colour=np.array([1.0, 0.8, 0.6]), shadow=True)
    full = cam.render(c, ambient=0.3, diffuse=0.5, specular=0.05, **args).rgb
    amb = cam.render(c, ambient=1.0, diffuse=0.0, specular=0.0, **args).rgb
    direct = cam.render(c, ambient=0.0, diffuse=0.5, specular=0.05, **args).rgb
    assert np.abs(full - (0.3 * amb + direct)).max() < 2.5 / 255


def test_default_ladder_spans_near_black_to_indoor_bright():
    cfg = SimConfig()
    cfg.camera.size = 96
    cfg.scene.garments_min = cfg.scene.garments_max = 1
    lums = []
    with World(cfg) as w:
        for seed in range(3):
            rng = np.random.default_rng(seed)
            lums.extend(w.capture(w.build_scene(rng), rng).luminance)
    assert min(lums) < 10 and max(lums) > 120, f"luminance range {min(lums):.1f}-{max(lums):.1f}"


def test_sensor_noise_grows_as_the_light_drops():
    rng = np.random.default_rng(0)
    cfg = SimConfig().sensor
    scene = np.random.default_rng(1).uniform(0.2, 0.6, (64, 64, 3))
    rel_noise = []
    for scale in (1.0, 0.05, 0.01):
        a = degrade(scene * scale, cfg, rng).rgb.astype(float)
        b = degrade(scene * scale, cfg, rng).rgb.astype(float)
        rel_noise.append((a - b).std() / max(0.5 * (a + b).mean(), 1e-6))
    assert rel_noise[0] < rel_noise[1] < rel_noise[2], rel_noise


def test_dark_frame_is_not_a_scaled_bright_frame():
    rng = np.random.default_rng(0)
    cfg = SimConfig().sensor
    scene = np.random.default_rng(2).uniform(0.0, 0.5, (64, 64, 3))
    bright = degrade(scene, cfg, rng).rgb.astype(float)
    dark = degrade(scene * 0.004, cfg, rng).rgb.astype(float)
    scaled = bright * dark.mean() / bright.mean()
    assert (dark == 0).mean() > (np.round(scaled) == 0).mean() + 0.05, "black crush missing"
    assert np.abs(dark - scaled).mean() > 1.0


def test_colour_temperature_warms_and_cools():
    warm, cool = temperature_rgb(2700), temperature_rgb(9000)
    assert warm[0] > warm[2] and cool[2] > cool[0]
    assert np.allclose(temperature_rgb(6600), 1.0, atol=0.05)


def test_ladder_is_ordered_and_warms_as_it_dims():
    ladder = sample_ladder(SimConfig().lighting, np.random.default_rng(5))
    intensities = [s.intensity for s in ladder]
    assert intensities == sorted(intensities, reverse=True) and len(ladder) == 8
    assert ladder[0].temperature_k > ladder[-1].temperature_k


def test_depth_sensor_model_adds_noise_and_holes(scene):
    from sim.config import DepthNoiseConfig
    from sim.depth_sensor import apply_depth_noise
    state, cap = scene
    clean = cap.depth
    albedo = np.full(clean.shape, 0.5)
    assert np.array_equal(apply_depth_noise(clean, albedo, state.camera.intrinsics, DepthNoiseConfig(),
                                            np.random.default_rng(0)), clean), "off by default"
    noisy = apply_depth_noise(clean, albedo, state.camera.intrinsics, DepthNoiseConfig(enabled=True),
                              np.random.default_rng(0))
    holes = (noisy == 0) & (clean > 0)
    assert 0 < holes.mean() < 0.5
    # Holes cluster at depth edges (garment and furniture outlines), not uniformly.
    edges = np.zeros_like(holes)
    edges[:, 1:] |= np.abs(np.diff(clean, axis=1)) > 0.02
    near_edge = np.zeros_like(holes)
    for dy in (-2, -1, 0, 1, 2):
        for dx in (-2, -1, 0, 1, 2):
            near_edge |= np.roll(np.roll(edges, dy, 0), dx, 1)
    assert holes[near_edge].mean() > 3 * holes[~near_edge].mean()
    valid = (noisy > 0) & (clean > 0)
    assert 0.0005 < np.abs(noisy[valid] - clean[valid]).mean() < 0.02
    dark = apply_depth_noise(clean, np.full(clean.shape, 0.01), state.camera.intrinsics,
                             DepthNoiseConfig(enabled=True), np.random.default_rng(0))
    assert (dark == 0).mean() > holes.mean(), "dark surfaces lose more returns"


def test_a_layout_whose_cloths_pass_through_each_other_is_not_a_scene(world, scene):
    state, _ = scene
    top, sock = state.garments[0], state.garments[1]
    assert crossing_pairs(world.client, state.garments) == [], "the settled scene's cloths cross"
    assert world._check_settled(state.layout, state.garments) == ""
    lay = sock.vertices(world.client)
    try:  # stand the sock on its edge through the middle of the top, as cloth that tunnelled would lie
        t = top.vertices(world.client)
        flat = lay - lay.mean(axis=0)
        world.client.resetMeshData(sock.body, vertices=(flat[:, [0, 2, 1]] + t.mean(axis=0)).tolist())
        assert [(a.category, b.category) for a, b in crossing_pairs(world.client, state.garments)] == [("top", "sock")]
        assert world._check_settled(state.layout, state.garments) == "the top and sock cloth pass through each other"
    finally:
        world.client.resetMeshData(sock.body, vertices=lay.tolist())
