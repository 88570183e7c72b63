"""Shared fixtures: small, fast sim configs for tests (the defaults are for real datasets)."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Callable

import pytest
from filelock import FileLock

from graspall.model.config import ExperimentConfig, ModelConfig, TrainConfig
from sim.config import SimConfig, load_sim_config, validate


ROOT = Path(__file__).resolve().parents[1]


def small_experiment(steps: int, **model) -> ExperimentConfig:
    """A GraspALL that trains in seconds on the tiny dataset (32 px input, width 4), for the model tests."""
    m = ModelConfig(**{"input_size": 32, "width": 4, "heads": 2, "library_size": 2, **model})
    return ExperimentConfig(model=m, train=TrainConfig(steps=steps, batch_size=8, lr=3e-3, checkpoint_every=5,
                                                       log_every=5, threads=1))


@pytest.fixture(scope="module")
def arrays(tiny_dataset):
    """The tiny dataset's training groups at the small experiment's 32 px input."""
    from graspall.data import load_groups
    return load_groups(tiny_dataset, "train", 32, 0.1, (50, 150), progress=False)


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


def made_once(tmp_path_factory, name: str, make: Callable[[Path], None]) -> Path:
    """A folder ``make`` fills once per test session, also when pytest-xdist runs the tests in several processes
    (pyproject's addopts): the first worker to ask makes it under a lock, the others wait for it and read it."""
    if "PYTEST_XDIST_WORKER" not in os.environ:
        folder = tmp_path_factory.mktemp(name)
        make(folder)
        return folder
    shared = tmp_path_factory.getbasetemp().parent  # this session's, above every worker's own
    folder, done = shared / name, shared / f"{name}.done"
    with FileLock(str(shared / f"{name}.lock")):
        if not done.exists():  # a worker that failed to make it left no marker: the next one tries again
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir()
            make(folder)
            done.touch()
    return folder


@pytest.fixture(scope="session")
def reference_trials(tmp_path_factory) -> Path:
    """The main job at its smallest (its default config and shipped checkpoint, 1 trial x 1 round: one attempt per
    luminance bin) on one worker, in a process of its own: the run that the parallel, ONNX and bridge runs must
    reproduce attempt for attempt. Made once per session, since every such run costs about 40 s of cloth physics.

    It is run as a newcomer runs it, ``python /path/to/run_sim.py --out out`` from a folder of their own (the default
    config and checkpoint must come from the project, the output land in that folder), and with ``--rerun`` into
    ``out/trials.rrd``, over a record folder holding an earlier run's record: the recording tests read that file,
    and the runs that must reproduce this one are made without a recording."""
    def run(home: Path) -> None:
        (home / "out" / "record").mkdir(parents=True)
        (home / "out" / "record" / "r9_a0000.json").write_text("{}")  # an earlier run's record: not part of this run
        done = subprocess.run([sys.executable, str(ROOT / "run_sim.py"), "--trials", "1", "--rounds", "1", "--workers",
                               "1", "--out", "out", "--rerun", "out/trials.rrd"], cwd=home, capture_output=True,
                              text=True, timeout=900)
        assert done.returncode == 0, done.stderr[-2000:]

    return made_once(tmp_path_factory, "newcomer", run) / "out"


@pytest.fixture
def tiny_cfg() -> SimConfig:
    return tiny_config()


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    """A tiny generated dataset for the model and adapter tests (6 scenes, 4 illuminations, 64 px)."""
    from sim.generate import generate
    cfg = tiny_config()
    cfg.camera.size = 64
    cfg.dataset.scenes = 6
    cfg.dataset.seed = 3
    cfg.dataset.test_fraction = 0.34
    out = tmp_path_factory.mktemp("migg_tiny")
    generate(cfg, out, workers=1, quiet=True)
    return out


def tiny_real_like_config() -> SimConfig:
    """The real-like domain of configs/dataset_real_like.yaml at the tiny test size."""
    cfg = load_sim_config(ROOT / "configs" / "dataset_real_like.yaml")
    small = tiny_config()
    cfg.camera.size, cfg.lighting.levels = 64, small.lighting.levels
    cfg.scene.garments_min, cfg.scene.garments_max = small.scene.garments_min, small.scene.garments_max
    cfg.scene.settle_max_s, cfg.scene.settle_min_s = small.scene.settle_max_s, small.scene.settle_min_s
    cfg.dataset.scenes, cfg.dataset.test_fraction = 5, 0.4
    return validate(cfg)
