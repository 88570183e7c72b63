"""What adaptation wins back of the shift to real-like images: ``python -m bench.adaptation``.

    python -m bench.adaptation --sim-trained checkpoints/graspall.pt --adapted checkpoints/graspall_real_like.pt

Scores the sim-trained model on the sim test set (``--sim-test``, default the cell's, seed 2) and on
the real-like test set (``--target-test``, seed 9), and the adapted model on the real-like test set;
per luminance bin and overall it reports the drop (sim minus real-like, sim-trained), the gain
(adapted minus sim-trained on the same real-like scenes) and the share of the drop the gain wins
back, each with a 95% interval from resampling scenes (the real-like scenes paired between the two
models, the sim scenes drawn on their own); and the same for the sim-trained weights reading depth
through TSD-En, what the adaptation's depth step alone wins back. Prints the Markdown table and saves
bench/results/adaptation_real_like.json.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from bench.report import report
from graspall.config import ConfigError
from graspall.dataset import DatasetError
from graspall.evaluate import evaluate, interval_text, miou, scenes_with_pixels
from graspall.model import CheckpointError

RESAMPLES = 1000


def _scene_confusions(checkpoint: str | Path, data: str | Path,
                      depth_enhance: bool | None = None) -> tuple[dict, dict[str, np.ndarray]]:
    result, raw = evaluate(checkpoint, data, split="all", corruptions=False, fps_runs=5, depth_enhance=depth_enhance)
    return result, raw["scene_confusions"]


def compare(sim: np.ndarray, before: np.ndarray, after: np.ndarray, seed: int = 0) -> dict:
    """Drop, gain and the share won back (percent), with 95% intervals from resampling scenes.

    ``sim``: (S, K, K) per-scene confusions of the sim-trained model on the sim test set; ``before``
    and ``after``: (T, K, K) of the sim-trained and the adapted model on the same real-like scenes."""
    sim, (before, after) = sim[scenes_with_pixels(sim)], (x[scenes_with_pixels(before)] for x in (before, after))
    score = lambda c: 100 * miou(c.sum(axis=0))  # noqa: E731 (pooled confusion, as evaluate scores)
    s, b, a = score(sim), score(before), score(after)
    rng = np.random.default_rng(seed)
    drops, gains, shares = [], [], []
    for _ in range(RESAMPLES):
        ps, pt = rng.integers(0, len(sim), len(sim)), rng.integers(0, len(before), len(before))
        rs, rb, ra = score(sim[ps]), score(before[pt]), score(after[pt])
        drops.append(rs - rb)
        gains.append(ra - rb)
        shares.append(100 * (ra - rb) / (rs - rb) if rs - rb > 0 else np.nan)
    ci = lambda v: [round(float(x), 1) for x in np.nanpercentile(v, [2.5, 97.5])]  # noqa: E731
    return {"sim": round(s, 2), "source_only": round(b, 2), "adapted": round(a, 2),
            "drop": round(s - b, 2), "drop_ci95": ci(drops), "gain": round(a - b, 2), "gain_ci95": ci(gains),
            "recovered_percent": round(100 * (a - b) / (s - b), 1) if s > b else None,
            "recovered_ci95": ci(shares), "target_scenes": int(len(before)), "sim_scenes": int(len(sim))}


def _share(row: dict) -> str:
    if row["recovered_percent"] is None:
        return "-"
    lo, hi = row["recovered_ci95"]
    return f"{row['recovered_percent']:.0f}% ({lo:.0f}-{hi:.0f})"


def table(rows: dict[str, dict], depth_only: dict[str, dict]) -> str:
    """The comparison per bin; ``depth_only``: the same with the sim-trained weights reading TSD-En depth
    as the "adapted" model, i.e. what the depth step alone wins back."""
    names = list(rows)
    lines = ["| | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    fields = [("sim-trained on the sim test set", lambda r: f"{r['sim']:.1f}"),
              ("sim-trained on the real-like test set", lambda r: f"{r['source_only']:.1f}"),
              ("adapted on the real-like test set", lambda r: f"{r['adapted']:.1f}"),
              ("drop (sim - real-like)", lambda r: f"{r['drop']:.1f} ({interval_text(r['drop_ci95'])})"),
              ("gain (adapted - sim-trained)", lambda r: f"{r['gain']:+.1f} ({interval_text(r['gain_ci95'])})"),
              ("share of the drop won back", lambda r: _share(r))]
    for label, cell in fields:
        lines.append(f"| {label} | " + " | ".join(cell(rows[n]) for n in names) + " |")
    lines.append("| sim-trained weights reading TSD-En depth, real-like | "
                 + " | ".join(f"{depth_only[n]['adapted']:.1f}" for n in names) + " |")
    lines.append("| share won back by TSD-En alone | " + " | ".join(_share(depth_only[n]) for n in names) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.adaptation", description=__doc__.splitlines()[0])
    ap.add_argument("--sim-trained", default="checkpoints/graspall.pt",
                    help="the model --adapted was adapted from (the shipped graspall_real_like.pt: the shipped GraspALL)")
    ap.add_argument("--adapted", default="checkpoints/graspall_real_like.pt")
    ap.add_argument("--sim-test", default="data/cell_test", help="the sim test set (every scene)")
    ap.add_argument("--target-test", default="data/real_like_test", help="the real-like test set (every scene)")
    ap.add_argument("--out", default="bench/results/adaptation_real_like.json")
    args = ap.parse_args(argv)
    out = Path(args.out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        if not os.access(out.parent, os.W_OK):
            raise PermissionError("not writable")
    except OSError as exc:  # before any scoring: an unwritable --out must not cost the run
        print(f"error: --out {out}: cannot write there ({exc.strerror or exc})", file=sys.stderr)
        return 2
    try:
        sim_result, sim = _scene_confusions(args.sim_trained, args.sim_test)
        before_result, before = _scene_confusions(args.sim_trained, args.target_test)
        after_result, after = _scene_confusions(args.adapted, args.target_test)
        _, depth_only = _scene_confusions(args.sim_trained, args.target_test, depth_enhance=True)
    except (DatasetError, CheckpointError, ConfigError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    names = [*sim_result["miou_by_luminance"], "all"]
    rows = {name: compare(sim[name], before[name], after[name]) for name in names}
    depth_rows = {name: compare(sim[name], before[name], depth_only[name]) for name in names}
    print(table(rows, depth_rows))
    report({"benchmark": "adaptation", "sim_trained": args.sim_trained, "adapted": args.adapted,
            "sim_test": args.sim_test, "target_test": args.target_test, "resamples": RESAMPLES,
            "by_luminance": rows, "tsd_en_alone_by_luminance": depth_rows,
            "images_by_luminance": before_result["images_by_luminance"],
            "iou_by_category": {"sim": sim_result["iou_by_category"],
                                "source_only": before_result["iou_by_category"],
                                "adapted": after_result["iou_by_category"]}},
           out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
