"""Throwaway record: a frame to its logits with the depth encoded at frame size and then resized (the release
before) against the depths picked first and the median measured once (this release), interleaved rounds in one
process, 2 threads; 24 real cell frames (python -m sim.generate --config configs/dataset_cell.yaml --out
/tmp/timing_ds --seed 778899 --scenes 24, a seed used for nothing else), the shipped GraspALL and two-stream in
torch and in ONNX Runtime (runs/ort/*.onnx: those checkpoints exported by python -m graspall.export)."""
import json, statistics, time
import cv2, numpy as np, torch
import graspall.segmenter as seg
from graspall.dataset import MiggDataset
from graspall.export import load_predictor
from graspall.model.inputs import check_frame, prepare
torch.set_num_threads(2)


def prepare_before(rgb, depth, size, scale, enhance=False):
    check_frame(rgb, depth)
    if rgb.shape[:2] != (size, size):
        rgb = cv2.resize(rgb, (size, size), interpolation=cv2.INTER_AREA)
    valid = np.isfinite(depth) & (depth > 0)
    median = float(np.median(depth[valid])) if valid.any() else 0.0
    enc = np.stack([np.where(valid, (median - np.nan_to_num(depth)) / scale, 0.0), valid]).astype(np.float32)
    enc = np.stack([cv2.resize(ch, (size, size), interpolation=cv2.INTER_NEAREST) for ch in enc])
    return rgb, enc


frames = []
for group in MiggDataset("/tmp/timing_ds", "all").groups():
    frames.append((group.rgb[len(group.rgb) // 2], group.depth))
paths = {"graspall torch": "checkpoints/graspall.pt", "graspall onnx": "runs/ort/graspall.onnx",
         "two-stream torch": "checkpoints/baselines/two_stream.pt", "two-stream onnx": "runs/ort/two_stream.onnx"}
models = {k: load_predictor(p, 2)[:2] for k, p in paths.items()}
ways = {"before": prepare_before, "this release": prepare}
for rgb, depth in frames:  # the same inputs both ways
    a, b = prepare_before(rgb, depth, 128, 0.1), prepare(rgb, depth, 128, 0.1)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
times = {(m, w): [] for m in models for w in ways}
prep = {w: [] for w in ways}
for rnd in range(20):
    for m, (model, cfg) in models.items():
        for w, f in ways.items():
            seg.prepare = f
            for i, (rgb, depth) in enumerate(frames[:8] if rnd % 2 else frames[8:16]):
                t = time.perf_counter()
                seg.predict_logits(model, [rgb], [depth], cfg.model.input_size, cfg.model.depth_scale_m)
                if i >= 2:
                    times[(m, w)].append((time.perf_counter() - t) * 1000)
    for w, f in ways.items():
        for rgb, depth in frames:
            t = time.perf_counter(); f(rgb, depth, 128, 0.1); prep[w].append((time.perf_counter() - t) * 1000)
seg.prepare = prepare
out = {"frame_to_logits_ms": {f"{m} / {w}": round(statistics.median(v), 2) for (m, w), v in times.items()},
       "prepare_alone_ms": {w: round(statistics.median(v), 3) for w, v in prep.items()},
       "frames": len(frames), "identical_inputs": True}
print(json.dumps(out, indent=1))
json.dump(out, open("bench/results/depth_encoding/paired_prepare.json", "w"), indent=1)
