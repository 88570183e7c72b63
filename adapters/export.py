"""A dataset split as a folder of plain target images: ``python -m adapters.export``.

    python -m adapters.export --data data/real_like --split all --out data/real_like_target
    python -m adapters.export --data data/real_like_val --split all --out data/real_like_val_frames --labels

Writes ``d<dataset seed>_s<scene>_l<level>_rgb.png`` and ``..._depth.png`` (and with ``--labels`` ``..._label.png``)
for every image of the split, in the format ``adapters.target`` reads and ``run_real.py --record``
writes: the generated real-like domain then stands in for real captures. Files are written
atomically; an interrupted export rerun rewrites only what is missing. The dataset seed is in the
name because a scene is (seed, index): folders generated from other seeds (a target and its
held-out evaluation frames) number their scenes from 0 alike and must not share names.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
from tqdm import tqdm

from graspall.dataset import DatasetError, MiggDataset, atomic_write_bytes, png_bytes
from graspall.imaging import depth_to_mm


def export(data: str | Path, split: str, out: str | Path, labels: bool, progress: bool = True) -> int:
    """Write the split's frames into ``out``; returns how many frames the folder holds."""
    ds = MiggDataset(data, split)
    if not ds.scenes:
        raise DatasetError(f"{data}: split '{split}' has no scenes")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    count = 0
    for group in tqdm(ds.groups(), total=len(ds.scenes), desc=f"export {split}", disable=not progress):
        shared = {"_depth": png_bytes(depth_to_mm(group.depth))}  # one depth and one label per illumination group
        if labels:
            shared["_label"] = png_bytes(group.semantic)
        for level, rgb in enumerate(group.rgb):
            stem = f"d{group.meta['seed']}_s{group.meta['index']:06d}_l{level:02d}"
            for suffix, encoded in {"_rgb": None, **shared}.items():
                path = out / f"{stem}{suffix}.png"
                if not path.exists():
                    atomic_write_bytes(path, encoded if encoded is not None else png_bytes(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)))
            count += 1
    return count


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m adapters.export", description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="dataset folder written by python -m sim.generate")
    ap.add_argument("--split", default="train", choices=("train", "test", "all"))
    ap.add_argument("--out", required=True, help="folder of plain images to write")
    ap.add_argument("--labels", action="store_true", help="also write the class-id labels (evaluation folders only)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    try:
        n = export(args.data, args.split, args.out, args.labels, not args.quiet)
    except (DatasetError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{args.out}: {n} frames")
    return 0


if __name__ == "__main__":
    sys.exit(main())
