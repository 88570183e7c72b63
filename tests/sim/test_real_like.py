"""The real-like camera and fabrics: off by default (the training sim is untouched), each effect as described."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from graspall.config import ConfigError
from sim.config import SimConfig, load_sim_config, sim_config_from_dict, validate
from sim.lighting import degrade, record
from sim.optics import filmic, jpeg_round_trip, lens, vignette
from sim.textures import ALL_PATTERNS, PATTERNS, fabric_texture
from tests.conftest import ROOT


def radiance(seed: int = 1, size: int = 64) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.0, 0.3, (size, size, 3))


def test_with_the_optics_off_a_frame_is_exactly_the_sensor_model():
    cfg = validate(SimConfig())
    a = record(radiance(), cfg, np.random.default_rng(0))
    b = degrade(radiance(), cfg.sensor, np.random.default_rng(0))
    assert np.array_equal(a.rgb, b.rgb) and a.gain == b.gain


def test_vignetting_darkens_the_corners_and_blur_smooths():
    v = vignette((65, 65), 0.35)
    assert v[32, 32] == pytest.approx(1.0) and v[0, 0] == pytest.approx(0.65) and v[0, 32] > v[0, 0]
    cfg = validate(SimConfig())
    cfg.optics.blur_sigma_px = 1.0
    flat = lens(radiance(), cfg.optics)
    assert np.abs(np.diff(flat, axis=1)).mean() < 0.5 * np.abs(np.diff(radiance(), axis=1)).mean()


def test_the_filmic_response_keeps_black_and_white_and_deepens_the_shadows():
    x = np.linspace(0.0, 1.0, 101)
    y = filmic(x)
    assert y[0] == pytest.approx(0.0) and y[-1] == pytest.approx(1.0) and np.all(np.diff(y) > 0)
    assert y[2] < x[2]  # the toe
    assert y[60] > x[60]  # lifted mid-tones before the shoulder


def test_jpeg_and_white_balance_error_change_the_frame_but_not_much():
    rgb = (np.random.default_rng(0).uniform(0, 255, (64, 64, 3))).astype(np.uint8)
    out = jpeg_round_trip(rgb, 60)
    assert out.shape == rgb.shape and not np.array_equal(out, rgb)
    cfg = validate(SimConfig())
    cfg.optics.white_balance_error = 0.2
    r = radiance()
    ratios = [record(r, cfg, np.random.default_rng(s)).rgb.reshape(-1, 3).mean(0) for s in range(3)]
    red_over_green = [m[0] / m[1] for m in ratios]
    assert np.ptp(red_over_green) > 0.02  # each frame's white balance misjudges the light its own way


def test_the_real_like_config_changes_what_a_real_camera_changes():
    cfg = load_sim_config(ROOT / "configs" / "dataset_real_like.yaml")
    base = SimConfig()
    assert cfg.dataset.seed != base.dataset.seed
    assert cfg.optics.response == "filmic" and cfg.optics.jpeg_quality and cfg.optics.vignetting > 0
    assert cfg.depth_noise.enabled and cfg.sensor.white_balance_k != base.sensor.white_balance_k
    assert set(cfg.scene.fabric_patterns) - set(PATTERNS)  # fabrics the training sim never draws
    assert cfg.lighting.elevation_deg[1] < base.lighting.elevation_deg[0] + 15


@pytest.mark.parametrize("pattern", ALL_PATTERNS)
def test_every_fabric_pattern_draws_a_texture(pattern):
    tex = fabric_texture(np.random.default_rng(0), pattern, 64, period_px=10, saturation=(0.1, 0.5), value=(0.3, 0.8))
    assert tex.shape == (64, 64, 3) and tex.dtype == np.uint8 and tex.std() > 0


@pytest.mark.parametrize("section, key, value, message", [
    ("scene", "fabric_patterns", ["velvet"], "unknown pattern 'velvet'"),
    ("optics", "response", "log", "unknown response 'log'"),
    ("optics", "jpeg_quality", 101, "0 \\(off\\) or a JPEG quality"),
    ("optics", "vignetting", 1.0, "must be in \\[0, 1\\)"),
])
def test_impossible_real_like_settings_are_refused_by_name(section, key, value, message):
    with pytest.raises(ConfigError, match=f"{section}.{key}.*{message}"):
        sim_config_from_dict({section: {key: value}})


def test_the_real_like_trials_use_the_real_like_world_of_the_dataset():
    from graspall.config import load_config, to_dict
    from sim.config import TrialConfig, validate_trials
    trials = validate_trials(load_config(TrialConfig, ROOT / "configs" / "sim_trials_real_like.yaml"))
    data = load_sim_config(ROOT / "configs" / "dataset_real_like.yaml")
    assert Path(data.dataset.cell).name == "sim_trials_real_like.yaml"  # its scenes are built in that cell
    for section in ("camera", "lighting", "sensor", "optics", "depth_noise"):
        assert to_dict(getattr(trials.world, section)) == to_dict(getattr(data, section)), section
    for key in ("fabric_patterns", "fabric_saturation", "fabric_value"):
        assert getattr(trials.world.scene, key) == getattr(data.scene, key), key


def test_the_real_like_cell_is_the_training_cell_seen_by_another_camera():
    """Only the domain's sections differ from the trial cell: not the rail, tubs, protocol or camera mount."""
    from graspall.config import load_config, to_dict
    from sim.config import TrialConfig, validate_trials
    cell = to_dict(validate_trials(load_config(TrialConfig, ROOT / "configs" / "sim_trials.yaml")))
    real_like = to_dict(validate_trials(load_config(TrialConfig, ROOT / "configs" / "sim_trials_real_like.yaml")))
    domain = {"lighting", "sensor", "optics", "depth_noise"}
    for key in ("fabric_patterns", "fabric_saturation", "fabric_value"):
        cell["world"]["scene"].pop(key), real_like["world"]["scene"].pop(key)
    assert {k: v for k, v in real_like["world"].items() if k not in domain} == \
        {k: v for k, v in cell["world"].items() if k not in domain}
    assert {k: v for k, v in real_like.items() if k != "world"} == {k: v for k, v in cell.items() if k != "world"}
