"""Is one checkpoint really better than another? ``python -m bench.paired --checkpoint NEW --against OLD``.

Scores both on the same scenes of one split (default: the cell's validation set, ``data/cell_val``, the
split for choosing; keep the test set for reported figures) with ``graspall.evaluate`` and reports each
model's mIoU and their difference, overall and per luminance bin, with a 95% interval from resampling
the scenes together (``graspall.evaluate.paired_difference``). Saves bench/results/paired.json (--out).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bench.report import report
from graspall.config import ConfigError
from graspall.dataset import DatasetError, check_writable
from graspall.evaluate import evaluate, interval_text, paired_difference
from graspall.model import CheckpointError


def compare(new: str, old: str, data: str, split: str = "all", turns: int = 1, every: int = 1) -> dict:
    """Both checkpoints' mIoU and the paired difference, per bin name and "all"."""
    (new_result, new_raw), (old_result, old_raw) = (
        evaluate(checkpoint, data, split, corruptions=False, fps_runs=1, turns=turns, every=every)
        for checkpoint in (new, old))
    bin_miou = lambda result, name: result["miou"] if name == "all" else result["miou_by_luminance"][name]  # noqa: E731
    rows = {}
    for name, new_scenes in new_raw["scene_confusions"].items():
        diff = paired_difference(new_scenes, old_raw["scene_confusions"][name])
        if diff is not None:
            rows[name] = {"new": bin_miou(new_result, name), "old": bin_miou(old_result, name), **diff}
    return {"benchmark": "paired", "new": new, "old": old, "data": data, "split": split, "turns": turns,
            "every": every, "by_luminance": rows}


def table(result: dict) -> str:
    lines = ["| luminance | new | old | new - old (95%, scenes resampled together) | resamples with new ahead |",
             "|---|---|---|---|---|"]
    for name, row in result["by_luminance"].items():
        lines.append(f"| {name} | {row['new']:.1f} | {row['old']:.1f} | {row['difference']:+.1f} "
                     f"({interval_text(row['difference_ci95'])}) | {row['resamples_new_ahead']:.1%} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.paired", description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True, help="the candidate (a .pt checkpoint or an exported .onnx)")
    ap.add_argument("--against", required=True, help="the model it would replace")
    ap.add_argument("--data", default="data/cell_val", help="dataset folder (default: the cell's validation set)")
    ap.add_argument("--split", default="all", choices=("test", "train", "all"))
    ap.add_argument("--turns", type=int, default=1, help="test-time turns averaged per frame (default 1: the model alone)")
    ap.add_argument("--every", type=int, default=1, help="only every k-th scene of the split, the first kept")
    ap.add_argument("--out", default="bench/results/paired.json")
    args = ap.parse_args(argv)
    try:
        check_writable(Path(args.out).parent, "--out")  # before the scoring: an unwritable --out must not cost it
        result = compare(args.checkpoint, args.against, args.data, args.split, args.turns, args.every)
    except (ConfigError, CheckpointError, DatasetError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(table(result))
    report(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
