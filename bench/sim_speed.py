"""Dataset generation speed: scenes and images per minute per core, and where the time goes.

``python -m bench.sim_speed [--config configs/dataset.yaml] [--scenes 20]`` generates
scenes on one core (one worker) into a temporary folder and prints and saves
(bench/results/sim_speed.json) the rates and the split between cloth settling, scene
building, rendering (with the sensor model) and writing.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.report import report
from graspall.config import ConfigError, count_arg, seed_arg
from graspall.dataset import check_writable
from sim.config import load_sim_config
from sim.generate import generate


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.sim_speed", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/dataset.yaml")
    ap.add_argument("--scenes", type=count_arg, default=20)
    ap.add_argument("--seed", type=seed_arg, default=1000, help="seed of the benchmark scenes (default: %(default)s)")
    ap.add_argument("--out", default="bench/results/sim_speed.json")
    args = ap.parse_args(argv)
    try:
        cfg = load_sim_config(args.config)
        check_writable(Path(args.out).parent, "--out")
    except (ConfigError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    cfg.dataset.scenes, cfg.dataset.seed = args.scenes, args.seed
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        summary = generate(cfg, Path(tmp) / "ds", workers=1)
        wall = time.perf_counter() - t0
    t = summary["timings"]
    parts = {k: float(np.sum([r[k] for r in t])) for k in ("settle_s", "build_s", "render_s", "write_s")}
    images = sum(r["images"] for r in t)
    result = {
        "config": args.config, "image_size": cfg.camera.size, "levels": cfg.lighting.levels,
        "garments_per_scene": [cfg.scene.garments_min, cfg.scene.garments_max],
        "scenes": len(t), "images": images, "wall_s": round(wall, 2),
        "scenes_per_min_per_core": round(60 * len(t) / wall, 2),
        "images_per_min_per_core": round(60 * images / wall, 1),
        "seconds_per_scene": {k.removesuffix("_s"): round(v / len(t), 3) for k, v in parts.items()},
        "share_of_time": {k.removesuffix("_s"): round(v / sum(parts.values()), 3) for k, v in parts.items()},
        "settle_seconds_per_scene_median": round(float(np.median([r["settle_s"] for r in t])), 3),
    }
    report(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
