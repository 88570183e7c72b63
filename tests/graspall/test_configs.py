"""Every shipped model config builds, and each ablation differs from GraspALL in exactly its own switch
(and trains by its recipe, at the ablations' stated reduced budget); every baseline trains by the shipped recipe."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from graspall.config import load_config
from graspall.model import build_model
from graspall.model.config import ExperimentConfig

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
ABLATIONS = {"no_plc": {"plc": "none"}, "no_lrl": {"use_lrl": False}, "no_srl": {"use_srl": False},
             "no_lsc": {"w_sc": 0.0}, "no_lbce": {"w_bce": 0.0}, "histogram_mean": {"plc": "histogram-mean"}}


def experiment(path: Path) -> ExperimentConfig:
    return load_config(ExperimentConfig, path).validate()


def model_fields(path: Path) -> dict:
    return dataclasses.asdict(experiment(path).model)


ABLATION_STEPS = 1500  # the ablation table's budget: a quarter of the 6000 steps shipped when it was made
BASELINES = ("two_stream", "early_fusion", "rgb")


def train_fields(path: Path):
    return experiment(path).train


def assert_trains_as_the_shipped_model_at_the_ablation_budget(path: Path) -> None:
    shipped, other = train_fields(CONFIGS / "graspall.yaml"), train_fields(path)
    assert other.steps == ABLATION_STEPS < shipped.steps
    assert dataclasses.replace(other, steps=shipped.steps) == shipped


@pytest.mark.parametrize("name", sorted(ABLATIONS))
def test_each_ablation_switches_off_exactly_its_part(name):
    full, ablated = model_fields(CONFIGS / "graspall.yaml"), model_fields(CONFIGS / f"models/ablation_{name}.yaml")
    assert {k: v for k, v in ablated.items() if full[k] != v} == ABLATIONS[name]


@pytest.mark.parametrize("name", sorted(ABLATIONS))
def test_each_ablation_trains_as_the_shipped_model_at_the_ablation_budget(name):
    assert_trains_as_the_shipped_model_at_the_ablation_budget(CONFIGS / f"models/ablation_{name}.yaml")


def test_the_paper_model_differs_from_the_shipped_one_in_depth_skips_alone():
    shipped, paper = model_fields(CONFIGS / "graspall.yaml"), model_fields(CONFIGS / "models/graspall_paper.yaml")
    assert {k: v for k, v in paper.items() if shipped[k] != v} == {"depth_skips": False}


def test_the_training_candidates_are_the_shipped_model_trained_otherwise():
    shipped = model_fields(CONFIGS / "graspall.yaml")
    for name in ("graspall_crops",):
        assert model_fields(CONFIGS / f"models/{name}.yaml") == shipped, name
    patch = model_fields(CONFIGS / "models/graspall_patch.yaml")  # the frames unscaled: the input size alone differs
    assert {k: v for k, v in patch.items() if shipped[k] != v} == {"input_size": 256}
    wider = model_fields(CONFIGS / "models/graspall_width24.yaml")  # the width alone, at the ablations' budget
    assert {k: v for k, v in wider.items() if shipped[k] != v} == {"width": 24}
    assert_trains_as_the_shipped_model_at_the_ablation_budget(CONFIGS / "models/graspall_width24.yaml")


@pytest.mark.parametrize("name", BASELINES)
def test_every_baseline_trains_by_the_shipped_recipe_at_its_budget(name):
    """The equal-budget comparison: the same steps, batch, rate, seed and augmentation as GraspALL."""
    assert train_fields(CONFIGS / f"models/{name}.yaml") == train_fields(CONFIGS / "graspall.yaml")


def test_every_shipped_model_config_builds():
    paths = [CONFIGS / "graspall.yaml", *sorted((CONFIGS / "models").glob("*.yaml"))]
    assert len(paths) == 14
    for path in paths:
        build_model(load_config(ExperimentConfig, path).validate().model)
