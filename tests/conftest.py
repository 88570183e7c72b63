"""Shared fixtures: small, fast sim configs for tests (the defaults are for real datasets)."""
from __future__ import annotations

import pytest

from sim.config import SimConfig, validate


def tiny_config(**scene) -> SimConfig:
    """A quick config: 96 px, 4 light levels, 1-2 garments, short settling."""
    cfg = SimConfig()
    cfg.camera.size = 96
    cfg.lighting.levels = 4
    cfg.scene.garments_min, cfg.scene.garments_max = 1, 2
    cfg.scene.settle_max_s = 0.8
    cfg.scene.settle_min_s = 0.3
    for key, value in scene.items():
        setattr(cfg.scene, key, value)
    return validate(cfg)


@pytest.fixture
def tiny_cfg() -> SimConfig:
    return tiny_config()
