"""Would a look at the garment hanging from the gripper name it better than the overhead frame of it lying folded?

``python -m bench.held_view [--config configs/sim_trials.yaml] [--per-category 20] [--seed 30000]
[--workers N]`` makes one-garment trial scenes (every category in turn, laid and folded as the trials
lay them, under a random light of the scene's ladder) and per scene:

- **overhead**: the shipped model's basket decision on the cell's overhead frame, as the grasp loop
  makes it (``GraspLoop.plan``: 8 test-time turns, the garment's vote under the grasp pixel);
- **held**: the oracle's depth-optimal pick, and over its tub in the carry pose, before lowering
  (``SimRobot.before_lowering``), a side camera 1.3 m from the gripper, level with the hanging
  cloth, renders the scene's segmentation; the held garment's silhouette is the feature: its metric
  height, width and area (from the camera's distance) and its outline in its bounding square at
  24 x 24. Leave-one-out nearest neighbour over all scenes names it (no choice fitted to these
  scenes: the feature, its scaling and k = 1 were fixed before the run).

Both are scored against the garment's true category, with Wilson 95% intervals; a picture of one
hanging garment per category is saved beside the JSON. This is a feasibility measure for a second
view (a camera at the carry pose), not part of the loop: the held view is rendered in the free
camera's fixed light, not the scene's, and the classifier is the simplest there is.
"""
from __future__ import annotations

import argparse
import os
import sys
from collections import Counter
from pathlib import Path

import cv2
import numpy as np

from bench.one_garment import one_garment_scene, oracle_pick
from bench.report import figure_path, report
from graspall import DEFAULT_CHECKPOINT
from graspall.config import ConfigError, count_arg, load_config, seed_arg
from graspall.dataset import check_writable
from graspall.parallel import run_jobs
from graspall.trials import wilson_interval
from sim.cell_views import free_camera_image
from sim.config import TrialConfig, validate_trials
from sim.trials import preflight

DEFAULT_OUT = "bench/results/held_view.json"
DEFAULT_PICTURE = "docs/img/held_view.png"
VIEW_SIZE = 256  # px, the side camera's square image
VIEW_FOV_DEG = 60.0
VIEW_DISTANCE_M = 1.3  # from the gripper, horizontally
VIEW_DROP_M = 0.4  # the camera looks this far below the gripper, where the cloth hangs
SILHOUETTE_PX = 24
M_PER_PX = 2 * VIEW_DISTANCE_M * np.tan(np.deg2rad(VIEW_FOV_DEG) / 2) / VIEW_SIZE  # at the gripper's distance


def _side_view(client, tcp: np.ndarray, base: np.ndarray, cell_middle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """RGB and body-id segmentation from a camera beside the gripper, at right angles to the arm's reach, on the
    side towards the middle of the cell (at the ends of the tub row the other side is in the room's wall)."""
    reach = (tcp - base)[:2]
    reach = reach / max(np.linalg.norm(reach), 1e-9)
    side = np.array([-reach[1], reach[0], 0.0])
    target = tcp - np.array([0.0, 0.0, VIEW_DROP_M])
    eye = min((target + VIEW_DISTANCE_M * side, target - VIEW_DISTANCE_M * side),
              key=lambda e: float(np.linalg.norm((e - cell_middle)[:2])))
    return free_camera_image(client, eye, target, np.array([0.0, 0.0, 1.0]), VIEW_SIZE, VIEW_FOV_DEG)


def silhouette_feature(mask: np.ndarray) -> np.ndarray | None:
    """Height, width, area (log metres, at the view's distance) and the outline in its bounding square."""
    if mask.sum() < 4:
        return None
    rows, cols = np.nonzero(mask)
    r0, r1, c0, c1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    h, w = r1 - r0, c1 - c0
    side = max(h, w)
    square = np.zeros((side, side), np.float32)
    square[(side - h) // 2:(side - h) // 2 + h, (side - w) // 2:(side - w) // 2 + w] = mask[r0:r1, c0:c1]
    outline = cv2.resize(square, (SILHOUETTE_PX, SILHOUETTE_PX), interpolation=cv2.INTER_AREA).ravel()
    sizes = np.log([h * M_PER_PX, w * M_PER_PX, mask.sum() * M_PER_PX ** 2])
    # Each part weighs about equally: three log sizes (spread ~1 each) against 576 outline values in [0, 1].
    return np.concatenate([sizes * 4.0, outline])


def _scene(job: dict) -> dict | None:
    """One scene: the overhead decision, then the held garment's side view; None if the pick held nothing."""
    import torch
    from graspall.loop import GraspLoop
    from graspall.segmenter import ModelSegmenter
    torch.set_num_threads(1)
    cfg, category = job["cfg"], job["category"]
    names = list(cfg.world.scene.categories)
    with one_garment_scene(cfg, job["seed"], job["index"], category) as (tw, robot, obs):
        model = ModelSegmenter(job["checkpoint"], class_names=names)
        _, seen = GraspLoop(robot, model, names, cfg.protocol).plan(obs)
        overhead = names[seen.class_id - 1] if seen is not None and seen.class_id else None
        if oracle_pick(cfg, robot, obs):
            return None
        held = {}

        def look() -> None:
            tcp, base = tw.arm.tcp_world()[:3, 3], tw.arm.T_world_base[:3, 3]
            held["rgb"], seg = _side_view(tw.client, tcp, base, tw.arm.T_world_cell[:3, 3])
            held["mask"] = seg == robot.last_lifted

        robot.before_lowering = look
        robot.place(category)
        feature = silhouette_feature(held["mask"]) if "mask" in held else None
        return {"index": job["index"], "category": category, "overhead": overhead, "feature": None if feature is None else feature.tolist(),
                "rgb": held.get("rgb"), "mask": held.get("mask")}


def nearest_neighbour_names(features: np.ndarray, labels: list[str]) -> list[str]:
    """Leave-one-out 1-nearest-neighbour: each row named by the closest other row."""
    d = np.linalg.norm(features[:, None, :] - features[None, :, :], axis=-1)
    np.fill_diagonal(d, np.inf)
    return [labels[int(j)] for j in d.argmin(1)]


def _score(right: int, n: int) -> dict:
    return {"correct": right, "looks": n, "accuracy": round(right / n, 4) if n else None,
            "accuracy_ci95": wilson_interval(right, n)}


def _picture(rows: list[dict], out: Path) -> None:
    tiles = []
    for category in dict.fromkeys(r["category"] for r in rows):
        r = next(r for r in rows if r["category"] == category and r["mask"] is not None)
        tile = r["rgb"].copy()
        tile[~r["mask"]] = (tile[~r["mask"]] * 0.35).astype(np.uint8)
        cv2.putText(tile, category, (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(tile)
    if not cv2.imwrite(str(out), cv2.cvtColor(np.hstack(tiles), cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write the held garments' picture {out}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.held_view", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/sim_trials.yaml")
    ap.add_argument("--checkpoint", default=DEFAULT_CHECKPOINT, help="the overhead decision's model")
    ap.add_argument("--per-category", type=int, default=20, help="scenes per garment category")
    ap.add_argument("--seed", type=seed_arg, default=30_000, help="the scenes' seed (no other run uses it)")
    ap.add_argument("--workers", type=count_arg, default=os.cpu_count() or 1)
    ap.add_argument("--out", default=DEFAULT_OUT)
    ap.add_argument("--picture", help=f"the held garments' picture (default: {DEFAULT_PICTURE} with the default "
                                      "--out, else beside --out)")
    args = ap.parse_args(argv)
    picture = figure_path(args.picture, args.out, DEFAULT_OUT, DEFAULT_PICTURE)
    try:
        check_writable(Path(args.out).parent, "--out")  # before the scenes: the results must have somewhere to go
        check_writable(picture.parent, "--picture")
        cfg = validate_trials(load_config(TrialConfig, args.config))
        preflight(cfg)
    except (ConfigError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.per_category < 2:
        print(f"error: --per-category {args.per_category}: a nearest neighbour needs at least 2", file=sys.stderr)
        return 2
    categories = list(cfg.world.scene.categories)
    jobs = [{"cfg": cfg, "checkpoint": args.checkpoint, "seed": args.seed, "index": i,
             "category": categories[i % len(categories)]} for i in range(args.per_category * len(categories))]
    rows = sorted((r for r in run_jobs(_scene, jobs, args.workers, fresh=True) if r is not None),
                  key=lambda r: r["index"])
    held = [r for r in rows if r["feature"] is not None]
    named = nearest_neighbour_names(np.array([r["feature"] for r in held]), [r["category"] for r in held])
    pairs = Counter((r["category"], n) for r, n in zip(held, named))  # (true, held-view name) -> looks
    looks = Counter(r["category"] for r in held)
    overhead_right = Counter(r["category"] for r in held if r["overhead"] == r["category"])
    result = {
        "benchmark": "held_view", "config": args.config, "checkpoint": args.checkpoint, "seed": args.seed,
        "scenes": len(jobs), "held": len(held),
        "overhead": _score(sum(overhead_right.values()), len(held)),
        "held_view_nearest_neighbour": _score(sum(pairs[c, c] for c in categories), len(held)),
        "per_category": {c: {"looks": looks[c], "overhead": overhead_right[c], "held_view": pairs[c, c]}
                         for c in categories},
        "held_view_confusion": {c: {m: pairs[c, m] for m in categories if pairs[c, m]} for c in categories},
    }
    report(result, args.out)
    if held:
        _picture(held, picture)
        print(f"wrote {picture}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
