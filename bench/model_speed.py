"""CPU cost of each perception model on one 256 x 256 RGB-D frame: parameters, FLOPs, milliseconds.

``python -m bench.model_speed [--threads 2] [--runs 100]`` builds every architecture from its
shipped config (weights do not change the cost, so no training is needed), times the whole
frame path the grasp loop uses (resize, depth encoding, network, mask upsampling) in torch
and, exported (``graspall.export``), in ONNX Runtime, in the same run and thread count, and
prints and saves bench/results/model_speed.json (``onnxruntime`` and ``torch_over_onnxruntime``
per model, and ``torch_turns`` and ``onnxruntime_turns``: one look of the grasp loop, the frame in
the protocol's test-time turns as one batch; needs the deploy extra).
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import torch

from bench.report import report
from graspall.config import load_config
from graspall.evaluate import flops, frames_per_second
from graspall.export import OnnxModel, export_model
from graspall.model import build_model, count_parameters
from graspall.model.config import ExperimentConfig
from graspall.protocol import TrialProtocol

CONFIGS = {"graspall": "configs/graspall.yaml", "graspall-paper": "configs/models/graspall_paper.yaml", "rgb": "configs/models/rgb.yaml",
           "early-fusion": "configs/models/early_fusion.yaml", "two-stream": "configs/models/two_stream.yaml"}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.model_speed", description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--out", default="bench/results/model_speed.json")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    turns = TrialProtocol().segmentation_turns
    models = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, path in CONFIGS.items():
            cfg = load_config(ExperimentConfig, path).validate()
            model = build_model(cfg.model).eval()
            models[name] = {"config": path, "parameters": count_parameters(model),
                            "gflops": round(flops(model, cfg.model.input_size) / 1e9, 3),
                            "input_size": cfg.model.input_size,
                            **frames_per_second(model, cfg, runs=args.runs)}
            exported = OnnxModel(export_model(model, cfg, [], Path(tmp) / f"{name}.onnx"), threads=args.threads)
            ort = frames_per_second(exported, cfg, runs=args.runs)
            models[name]["onnxruntime"] = ort
            models[name]["torch_over_onnxruntime"] = round(models[name]["median_ms"] / ort["median_ms"], 2)
            # The grasp loop's look: the frame in the protocol's test-time turns, one batch.
            models[name]["torch_turns"] = frames_per_second(model, cfg, runs=args.runs, turns=turns)
            models[name]["onnxruntime_turns"] = frames_per_second(exported, cfg, runs=args.runs, turns=turns)
            print(f"{name}: torch {models[name]['median_ms']} ms, onnxruntime {ort['median_ms']} ms; with {turns} "
                  f"turns {models[name]['torch_turns']['median_ms']} and "
                  f"{models[name]['onnxruntime_turns']['median_ms']} ms", flush=True)
    report({"benchmark": "model_speed", "frame": 256, "models": models}, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
