"""A tiny generated dataset shared by the model tests (6 scenes, 4 illuminations, 64 px)."""
from __future__ import annotations

import pytest

from sim.generate import generate
from tests.conftest import tiny_config


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    cfg = tiny_config()
    cfg.camera.size = 64
    cfg.dataset.scenes = 6
    cfg.dataset.seed = 3
    cfg.dataset.test_fraction = 0.34
    out = tmp_path_factory.mktemp("migg_tiny")
    generate(cfg, out, workers=1, quiet=True)
    return out
