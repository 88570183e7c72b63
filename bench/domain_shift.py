"""What each part of the real-like domain costs the sim-trained model: ``python -m bench.domain_shift``.

    python -m bench.domain_shift --checkpoint checkpoints/graspall.pt --scenes 16

For each part of the real-like world (configs/dataset_real_like.yaml: fabrics, light, sensor, optics,
depth sensor) it generates a small dataset of the training cell (configs/dataset_cell.yaml) with only
that part changed, plus one with none and one with all of them, from one seed (8, the real-like
validation seed, so the scenes match across parts), and scores the model on each, with its own
depth path and with TSD-En on the depth. Datasets go to ``--data`` (resumed if present); prints the
table and saves bench/results/domain_shift.json.
"""
from __future__ import annotations

import argparse
import copy
import os
import sys
from pathlib import Path

from bench.report import report
from graspall.config import ConfigError, count_arg, seed_arg
from graspall.dataset import DatasetError, check_writable
from graspall.evaluate import evaluate
from graspall.model import CheckpointError
from sim.config import SimConfig, load_sim_config, validate
from sim.generate import generate

SCENE_KEYS = ("fabric_patterns", "fabric_saturation", "fabric_value")
PARTS = {"fabrics": ("scene",), "light": ("lighting",), "sensor": ("sensor",), "optics": ("optics",),
         "depth sensor": ("depth_noise",)}


def variant(base: SimConfig, real_like: SimConfig, parts: list[str], scenes: int, seed: int) -> SimConfig:
    """The training cell's world with the real-like domain's ``parts`` swapped in."""
    cfg = copy.deepcopy(base)
    for part in parts:
        for section in PARTS[part]:
            if section == "scene":
                for key in SCENE_KEYS:
                    setattr(cfg.scene, key, copy.deepcopy(getattr(real_like.scene, key)))
            else:
                setattr(cfg, section, copy.deepcopy(getattr(real_like, section)))
    cfg.lighting.levels = base.lighting.levels  # the number of light settings is the dataset's, not the domain's
    cfg.dataset.scenes, cfg.dataset.seed, cfg.dataset.test_fraction = scenes, seed, 0.0
    return validate(cfg)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.domain_shift", description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default="checkpoints/graspall.pt")
    ap.add_argument("--training", default="configs/dataset_cell.yaml", help="the training cell's dataset config")
    ap.add_argument("--real-like", default="configs/dataset_real_like.yaml")
    ap.add_argument("--scenes", type=int, default=16)
    ap.add_argument("--seed", type=seed_arg, default=8)
    ap.add_argument("--workers", type=count_arg, default=os.cpu_count() or 1)
    ap.add_argument("--data", default="runs/domain_shift", help="folder for the generated datasets")
    ap.add_argument("--out", default="bench/results/domain_shift.json")
    args = ap.parse_args(argv)
    try:
        check_writable(Path(args.out).parent, "--out")  # before the datasets are made and scored
        base, real_like = load_sim_config(args.training), load_sim_config(args.real_like)
        if args.scenes < 1:
            raise ConfigError(f"--scenes: must be at least 1, got {args.scenes}")
        if base.dataset.cell and Path(base.dataset.cell).name == Path(real_like.dataset.cell).name:
            raise ConfigError(f"--training {args.training} is already the real-like cell")
        rows = {}
        for name, parts in {"none": [], **{p: [p] for p in PARTS}, "all": list(PARTS)}.items():
            folder = Path(args.data) / name.replace(" ", "_")
            generate(variant(base, real_like, parts, args.scenes, args.seed), folder, workers=args.workers, quiet=True)
            own, _ = evaluate(args.checkpoint, folder, split="all", corruptions=False, fps_runs=2)
            enhanced, _ = evaluate(args.checkpoint, folder, split="all", corruptions=False, fps_runs=2,
                                   depth_enhance=True)
            rows[name] = {"miou": own["miou"], "miou_by_luminance": own["miou_by_luminance"],
                          "miou_tsd_en": enhanced["miou"], "background_iou": own["iou_by_category"]["background"]}
    except (ConfigError, DatasetError, CheckpointError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    none = rows["none"]
    lines = ["| real-like part | mIoU | cost | mIoU with TSD-En depth | cost with TSD-En | background IoU |",
             "|---|---|---|---|---|---|"]
    for name, r in rows.items():
        lines.append(f"| {name} | {r['miou']:.1f} | {none['miou'] - r['miou']:.1f} | {r['miou_tsd_en']:.1f} | "
                     f"{none['miou_tsd_en'] - r['miou_tsd_en']:.1f} | {r['background_iou']:.1f} |")
    print("\n".join(lines))
    report({"benchmark": "domain_shift", "checkpoint": args.checkpoint, "scenes": args.scenes, "seed": args.seed,
            "parts": rows}, Path(args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
