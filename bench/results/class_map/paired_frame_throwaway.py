"""Throwaway record: a 256 x 256 frame to its class ids with torch's argmax against graspall.imaging.class_map,
interleaved rounds in one process, the shipped GraspALL and two-stream in torch and ONNX Runtime, 2 threads
(runs/ort/*.onnx: those checkpoints exported by python -m graspall.export)."""
import json, statistics, time
import numpy as np, torch
from graspall.export import load_predictor
from graspall.imaging import class_map
from graspall.segmenter import predict_logits
torch.set_num_threads(2)
rng = np.random.default_rng(0)
rgb = rng.integers(0, 256, (256, 256, 3), dtype=np.uint8); depth = np.full((256, 256), 1.8, np.float32)
paths = {"graspall": "checkpoints/graspall.pt", "two-stream": "checkpoints/baselines/two_stream.pt",
         "graspall onnx": "runs/ort/graspall.onnx", "two-stream onnx": "runs/ort/two_stream.onnx"}
models = {k: load_predictor(p, 2)[:2] for k, p in paths.items()}
ways = {"argmax": lambda l: l.argmax(1).numpy().astype(np.uint8), "class_map": lambda l: class_map(l, axis=1)}
times = {(m, w): [] for m in models for w in ways}
for rnd in range(20):
    for m, (model, cfg) in models.items():
        for w, f in ways.items():
            for i in range(8):
                t = time.perf_counter()
                ids = f(predict_logits(model, [rgb], [depth], cfg.model.input_size, cfg.model.depth_scale_m))
                if i >= 3:
                    times[(m, w)].append((time.perf_counter() - t) * 1000)
out = {f"{m} / {w}": round(statistics.median(v), 2) for (m, w), v in times.items()}
print(json.dumps(out, indent=1))
json.dump(out, open("bench/results/class_map/paired_frame.json", "w"), indent=1)
