"""bench.model_speed --parts: every part that runs at inference is timed, and the model is left unhooked."""
from __future__ import annotations

from bench.model_speed import CONFIGS, part_times
from graspall.config import load_config
from graspall.model import build_model
from graspall.model.config import ExperimentConfig


def test_the_parts_of_graspall_that_run_on_a_frame_are_timed_and_the_training_only_ones_are_not():
    cfg = load_config(ExperimentConfig, CONFIGS["graspall"]).validate()
    model = build_model(cfg.model).eval()
    times = part_times(model, 32, runs=2)
    assert {"decom", "lum_encoder", "str_encoder", "depth_encoder", "seg_decoder", "depth_skips",
            "(whole network)"} <= set(times)
    assert not {"align_encoder", "align_decoder", "edge_decoder"} & set(times)  # training only
    assert all(v >= 0 for v in times.values())
    assert not any(m._forward_hooks or m._forward_pre_hooks for m in model.modules())
