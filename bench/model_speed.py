"""CPU cost of each perception model on one 256 x 256 RGB-D frame: parameters, FLOPs, milliseconds.

``python -m bench.model_speed [--threads 2] [--runs 100]`` builds every architecture from its
shipped config (weights do not change the cost, so no training is needed), times the whole
frame path the grasp loop uses (resize, depth encoding, network, mask upsampling) in torch
and, exported (``graspall.export``), in ONNX Runtime, in the same run and thread count, every model
and runtime timed a few frames at a time in turn (interleaved, so the machine's drift is shared), and
prints and saves bench/results/model_speed.json (``onnxruntime`` and ``torch_over_onnxruntime``
per model, and ``torch_turns`` and ``onnxruntime_turns``: one look of the grasp loop, the frame in
the protocol's test-time turns as one batch; needs the deploy extra). ``--parts`` instead times each
model's network part by part in torch (its top-level modules, one frame at the input size) and saves
bench/results/model_speed_parts.json: where one architecture spends the time another does not.
``--onnx-parts`` does the same in ONNX Runtime from its own profiler (each fused node's kernel time,
by the top-level module its name comes from, and by operator type) and saves
bench/results/model_speed_onnx_parts.json.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

import torch

from bench.report import report
from graspall.config import count_arg, load_config
from graspall.dataset import check_writable
from graspall.evaluate import WARM_UP_FRAMES, flops, frame_timer, frame_times_summary
from graspall.export import OnnxModel, export_model, session_options, with_fixed_batch
from graspall.model import build_model, count_parameters
from graspall.model.config import ExperimentConfig
from graspall.protocol import TrialProtocol

CONFIGS = {"graspall": "configs/graspall.yaml", "graspall-paper": "configs/models/graspall_paper.yaml", "rgb": "configs/models/rgb.yaml",
           "early-fusion": "configs/models/early_fusion.yaml", "two-stream": "configs/models/two_stream.yaml"}


@torch.inference_mode()
def part_times(model: torch.nn.Module, size: int, runs: int) -> dict[str, float]:
    """Median milliseconds per frame of each top-level module of ``model`` (those that run at inference),
    timed by forward hooks on one random RGB-D frame of ``size``; a module list counts as one part."""
    spent: dict[str, float] = defaultdict(float)  # part name -> seconds in this forward
    started: dict[torch.nn.Module, float] = {}
    part_of: dict[torch.nn.Module, str] = {}

    def start(module, _inputs) -> None:
        started[module] = time.perf_counter()

    def stop(module, _inputs, _output) -> None:
        spent[part_of[module]] += time.perf_counter() - started[module]

    handles = []
    for name, child in model.named_children():
        for module in (child if isinstance(child, torch.nn.ModuleList) else [child]):
            part_of[module] = name
            handles += [module.register_forward_pre_hook(start), module.register_forward_hook(stop)]
    rgb, depth = torch.rand(1, 3, size, size), torch.rand(1, 2, size, size)
    samples: dict[str, list[float]] = defaultdict(list)
    try:
        for i in range(runs + 10):  # the first ten warm up
            spent.clear()
            t0 = time.perf_counter()
            model(rgb, depth)
            total = time.perf_counter() - t0
            if i >= 10:
                for name, seconds in spent.items():
                    samples[name].append(seconds)
                samples["(whole network)"].append(total)
    finally:
        for h in handles:
            h.remove()
    return {name: round(1000 * float(np.median(v)), 3) for name, v in samples.items()}


def onnx_part_times(path: str | Path, size: int, runs: int, threads: int) -> dict[str, dict[str, float]]:
    """Median milliseconds per frame that ONNX Runtime's profiler gives each part of an exported model: by
    the top-level module a node's name starts with (``parts``; nodes outside any module are
    "(between parts)") and by operator type (``operators``), plus the kernels' sum (``(all kernels)``);
    one random frame of ``size``, the first ten runs left out as warm-up. The graph is the one ``OnnxModel``
    runs a single frame with: the file's, fixed to one frame (``with_fixed_batch``)."""
    import onnx
    import onnxruntime as ort
    with tempfile.TemporaryDirectory() as tmp:
        opts = session_options(threads)  # as the project runs a model, with the profiler on
        opts.enable_profiling, opts.profile_file_prefix = True, str(Path(tmp) / "profile")
        one_frame = with_fixed_batch(onnx.load(str(path)), 1).SerializeToString()
        session = ort.InferenceSession(one_frame, opts, providers=["CPUExecutionProvider"])
        rng = np.random.default_rng(0)
        feeds = {i.name: rng.random((1, i.shape[1], size, size), dtype=np.float32) for i in session.get_inputs()}
        for _ in range(runs + 10):
            session.run(None, feeds)
        events = json.loads(Path(session.end_profiling()).read_text())
    frames = sorted((e["ts"], e["ts"] + e["dur"]) for e in events if e.get("name") == "model_run")[10:]
    starts = np.array([f[0] for f in frames])
    parts = [defaultdict(float) for _ in frames]  # per timed frame: part -> ms
    operators = [defaultdict(float) for _ in frames]  # per timed frame: operator type -> ms
    for e in events:
        if e.get("cat") != "Node" or not e["name"].endswith("_kernel_time"):
            continue
        i = int(np.searchsorted(starts, e["ts"], side="right")) - 1
        if i < 0 or e["ts"] > frames[i][1]:
            continue  # a warm-up run's node
        name = e["name"].removesuffix("_kernel_time")
        part = name.split("/")[1] if name.startswith("/") and name.count("/") > 1 else "(between parts)"
        parts[i][part] += e["dur"] / 1000.0
        operators[i][e["args"]["op_name"]] += e["dur"] / 1000.0

    def medians(tallies: list[dict[str, float]]) -> dict[str, float]:
        return {k: round(float(np.median([t.get(k, 0.0) for t in tallies])), 3)
                for k in sorted({k for t in tallies for k in t})}
    return {"parts": medians(parts), "operators": medians(operators),
            "(all kernels)": round(float(np.median([sum(t.values()) for t in parts])), 3) if frames else 0.0}


INTERLEAVE_BLOCK = 5  # frames timed in a row before the next model's turn


def interleaved_times(timers: dict, runs: int, block: int = INTERLEAVE_BLOCK) -> dict[object, list[float]]:
    """Seconds of ``runs`` frames of every timer (``graspall.evaluate.frame_timer``), taken in turn ``block`` frames
    at a time with the order rotated every round, so a machine that slows down or speeds up during the bench
    slows every model alike instead of the ones timed then; ``WARM_UP_FRAMES`` of each first, left out, warm up."""
    keys = list(timers)
    for key in keys:
        for _ in range(WARM_UP_FRAMES):
            timers[key]()
    times: dict[object, list[float]] = {key: [] for key in keys}
    rounds = -(-runs // block)
    for r in range(rounds):
        for key in keys[r % len(keys):] + keys[:r % len(keys)]:
            for _ in range(min(block, runs - len(times[key]))):
                times[key].append(timers[key]())
    return times


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.model_speed", description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=count_arg, default=2)
    ap.add_argument("--runs", type=count_arg, default=100)
    ap.add_argument("--parts", action="store_true", help="time each model's network part by part instead")
    ap.add_argument("--onnx-parts", action="store_true", help="the same, exported, from ONNX Runtime's profiler")
    ap.add_argument("--out", help="default: bench/results/model_speed.json, with --parts model_speed_parts.json, "
                                  "with --onnx-parts model_speed_onnx_parts.json")
    args = ap.parse_args(argv)
    default = ("bench/results/model_speed_parts.json" if args.parts else
               "bench/results/model_speed_onnx_parts.json" if args.onnx_parts else "bench/results/model_speed.json")
    args.out = args.out or default
    try:
        check_writable(Path(args.out).parent, "--out")  # before the minutes of timing
    except OSError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    if args.parts:
        parts = {}
        for name, path in CONFIGS.items():
            cfg = load_config(ExperimentConfig, path).validate()
            parts[name] = part_times(build_model(cfg.model).eval(), cfg.model.input_size, args.runs)
            print(f"{name}: " + ", ".join(f"{k} {v}" for k, v in parts[name].items()), flush=True)
        report({"benchmark": "model_speed_parts", "threads": args.threads, "runs": args.runs,
                "milliseconds": parts}, args.out)
        return 0
    if args.onnx_parts:
        parts = {}
        with tempfile.TemporaryDirectory() as tmp:
            for name, path in CONFIGS.items():
                cfg = load_config(ExperimentConfig, path).validate()
                onnx_path = export_model(build_model(cfg.model).eval(), cfg, [], Path(tmp) / f"{name}.onnx")
                parts[name] = onnx_part_times(onnx_path, cfg.model.input_size, args.runs, args.threads)
                print(f"{name}: all kernels {parts[name]['(all kernels)']} ms; "
                      + ", ".join(f"{k} {v}" for k, v in parts[name]["parts"].items()), flush=True)
        report({"benchmark": "model_speed_onnx_parts", "threads": args.threads, "runs": args.runs,
                "milliseconds": parts}, args.out)
        return 0
    turns = TrialProtocol().segmentation_turns
    models, timers = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, path in CONFIGS.items():
            cfg = load_config(ExperimentConfig, path).validate()
            model = build_model(cfg.model).eval()
            models[name] = {"config": path, "parameters": count_parameters(model),
                            "gflops": round(flops(model, cfg.model.input_size) / 1e9, 3),
                            "input_size": cfg.model.input_size}
            exported = OnnxModel(export_model(model, cfg, [], Path(tmp) / f"{name}.onnx"), threads=args.threads)
            # The grasp loop's look: the frame in the protocol's test-time turns, one batch.
            for runtime, net in (("torch", model), ("onnxruntime", exported)):
                timers[(name, runtime, 1)] = frame_timer(net, cfg)
                timers[(name, runtime, turns)] = frame_timer(net, cfg, turns=turns)
        times = interleaved_times(timers, args.runs)
    for (name, runtime, n), t in times.items():
        summary = frame_times_summary(t)
        if runtime == "torch" and n == 1:
            models[name].update(summary)
        else:
            models[name][runtime if n == 1 else f"{runtime}_turns"] = summary
    for name, m in models.items():
        m["torch_over_onnxruntime"] = round(m["median_ms"] / m["onnxruntime"]["median_ms"], 2)
        print(f"{name}: torch {m['median_ms']} ms, onnxruntime {m['onnxruntime']['median_ms']} ms; with {turns} "
              f"turns {m['torch_turns']['median_ms']} and {m['onnxruntime_turns']['median_ms']} ms", flush=True)
    report({"benchmark": "model_speed", "frame": 256, "design": f"interleaved: {INTERLEAVE_BLOCK} frames of each "
            "model, runtime and turn count in turn, the order rotated every round, until each has --runs frames; "
            f"{WARM_UP_FRAMES} frames of each first as warm-up", "runs": args.runs, "models": models}, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
