"""How often each basket rule names the garment under the grasp point, per luminance bin, on a dataset's frames.

``python -m bench.category_decision [--checkpoint CKPT] [--data data/cell_val]`` runs the model on every
frame, takes the depth-optimal grasp pixel the loop would (candidates, clearance and all; the whole
frame, as the dataset has no served region), and scores each rule against the true category under
that pixel: the paper's largest class, and ``instance_class`` at several radii (0: the whole
connected garment region). Frames whose pixel lies on background in truth are left out (no rule
can be right there). Run on the validation set, it is where ``protocol.decision_radius_m`` is
chosen; saves bench/results/category_decision.json.
"""
from __future__ import annotations

import argparse

import numpy as np
import torch

from bench.report import report
from graspall import DEFAULT_CHECKPOINT
from graspall.dataset import MiggDataset
from graspall.grasp import NoGraspError, depth_optimal, instance_class
from graspall.model import load_model
from graspall.protocol import TrialProtocol, bin_label, bin_of
from graspall.segmenter import predict_logits

RADII_M = (0.0, 0.03, 0.06, 0.1, 0.15)


def decisions(pred: np.ndarray, depth: np.ndarray, K: np.ndarray, protocol: TrialProtocol) -> tuple[tuple[int, int], dict] | None:
    """The depth-optimal pixel of one predicted mask and each rule's class there; None when nothing is seen."""
    garment = (pred > 0) & (depth > 0)
    if not garment.any():
        return None
    clearance_px = protocol.clearance_m * K[0, 0] / float(np.median(depth[garment]))
    try:
        g = depth_optimal(pred, depth, protocol.k, clearance_px)
    except NoGraspError:
        return None
    px_per_m = K[0, 0] / float(depth[g.v, g.u])
    rules = {"largest class": g.class_id}
    rules.update({f"instance, {r:g} m": instance_class(pred, g.u, g.v, r * px_per_m) for r in RADII_M})
    return (g.u, g.v), rules


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.category_decision", description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default=DEFAULT_CHECKPOINT)
    ap.add_argument("--data", default="data/cell_val", help="dataset folder (default: the cell's validation set)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", default="bench/results/category_decision.json")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    model, cfg, _ = load_model(args.checkpoint)
    protocol = TrialProtocol()
    labels = [bin_label(protocol.bins, i) for i in range(len(protocol.bins))]
    counts: dict[str, dict[str, list[int]]] = {b: {} for b in labels + ["all"]}
    for group in MiggDataset(args.data, "all").groups():
        K = np.array(group.meta["camera"]["intrinsics"])
        with torch.no_grad():
            preds = predict_logits(model, group.rgb, [group.depth] * len(group.rgb), cfg.model.input_size,
                                   cfg.model.depth_scale_m, cfg.train.depth_enhance).argmax(1).numpy().astype(np.uint8)
        for lum, pred in zip(group.luminance, preds):
            b = bin_of(lum, protocol.bins)
            found = decisions(pred, group.depth, K, protocol) if b is not None else None
            if found is None:
                continue
            (u, v), rules = found
            truth = int(group.semantic[v, u])
            if truth == 0:
                continue
            for name, c in rules.items():
                for key in (labels[b], "all"):
                    right, n = counts[key].get(name, [0, 0])
                    counts[key][name] = [right + int(c == truth), n + 1]
    table = {b: {name: {"correct": r, "looks": n, "accuracy": round(r / n, 4) if n else None}
                 for name, (r, n) in rules.items()} for b, rules in counts.items()}
    report({"benchmark": "category_decision", "checkpoint": args.checkpoint, "data": args.data,
            "clearance_m": protocol.clearance_m, "k": protocol.k, "per_bin": table}, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
