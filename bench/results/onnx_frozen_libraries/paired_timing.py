"""Paired ONNX Runtime timing (run from the repository root with change.diff applied; exports go to /tmp/onnx_pair,
which must exist): GraspALL exported with and without frozen library projections, and two-stream."""
import time, sys
import numpy as np, onnx, onnxruntime as ort
from graspall.export import export, session_options, with_fixed_batch
from graspall.model.graspall_net import GraspALL

out = "/tmp/onnx_pair"
export("checkpoints/graspall.pt", f"{out}/frozen.onnx")
keep = GraspALL.freeze_libraries
GraspALL.freeze_libraries = lambda self: self
export("checkpoints/graspall.pt", f"{out}/plain.onnx")
GraspALL.freeze_libraries = keep
export(sys.argv[1], f"{out}/two_stream.onnx")
sess = {k: ort.InferenceSession(with_fixed_batch(onnx.load(f"{out}/{k}.onnx"), 1).SerializeToString(), session_options(2),
                                providers=["CPUExecutionProvider"]) for k in ("plain", "frozen", "two_stream")}
rng = np.random.default_rng(0)
feeds = {}
for k, s in sess.items():
    feeds[k] = {i.name: rng.random([1] + list(i.shape[1:]), dtype=np.float32) for i in s.get_inputs()}
a = sess["plain"].run(["logits"], feeds["plain"])[0]; b = sess["frozen"].run(["logits"], {n: feeds["plain"][n] for n in feeds["frozen"]})[0]
print("plain vs frozen max |diff|", float(np.abs(a - b).max()), "argmax agree", float((a.argmax(1) == b.argmax(1)).mean()))
times = {k: [] for k in sess}
for k in sess:
    for _ in range(30): sess[k].run(["logits"], feeds[k])
for r in range(20):
    for k in sess:
        t = time.perf_counter()
        for _ in range(25): sess[k].run(["logits"], feeds[k])
        times[k].append((time.perf_counter() - t) / 25 * 1e3)
for k, v in times.items():
    print(f"{k}: median {np.median(v):.3f} ms per frame (network only, 2 threads), quartiles {np.percentile(v, 25):.3f}-{np.percentile(v, 75):.3f}")
