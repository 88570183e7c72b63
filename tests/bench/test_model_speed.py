"""bench.model_speed: models timed in turn, so the machine's drift is shared; --parts and --onnx-parts: every part that
runs at inference is timed, in torch (the model left unhooked) and in ONNX Runtime."""
from __future__ import annotations

from bench.model_speed import CONFIGS, interleaved_times, onnx_part_times, part_times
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


def test_onnx_runtime_times_the_exported_graphs_parts_and_leaves_the_training_only_ones_out(tmp_path):
    from dataclasses import replace
    from graspall.export import export_model
    cfg = load_config(ExperimentConfig, CONFIGS["graspall"]).validate()
    cfg = replace(cfg, model=replace(cfg.model, input_size=32, width=4, heads=2, library_size=2))
    path = export_model(build_model(cfg.model).eval(), cfg, [], tmp_path / "graspall.onnx")
    times = onnx_part_times(path, 32, runs=3, threads=1)
    assert {"decom", "lum_encoder", "str_encoder", "depth_encoder", "seg_decoder"} <= set(times["parts"])
    assert not {"align_encoder", "align_decoder", "edge_decoder"} & set(times["parts"])  # not in the graph
    assert "Conv" in times["operators"] and all(v >= 0 for v in times["parts"].values())
    assert times["(all kernels)"] > 0


def test_every_model_gets_its_frames_in_turn_and_a_slow_spell_of_the_machine_is_shared():
    calls = []
    clock = {"t": 0}

    def timer(name):
        def one_frame() -> float:
            calls.append(name)
            clock["t"] += 1
            return 1.0 if 40 <= clock["t"] < 60 else 0.01  # the machine slows down for a while
        return one_frame
    times = interleaved_times({"a": timer("a"), "b": timer("b"), "c": timer("c")}, runs=12, block=5)
    assert {k: len(v) for k, v in times.items()} == {"a": 12, "b": 12, "c": 12}
    assert len(calls) == 3 * 5 + 3 * 12  # five warm-up frames of each, left out
    timed = calls[15:]
    assert timed[:5] == ["a"] * 5 and timed[5:10] == ["b"] * 5 and timed[15:20] == ["b"] * 5  # rotated
    slow = {k: sum(t == 1.0 for t in v) for k, v in times.items()}
    assert max(slow.values()) - min(slow.values()) <= 5  # no model takes the whole slow spell alone
