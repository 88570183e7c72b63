"""Does a garment held by a perfect pick land in its tub? The placement alone, per category, with intervals.

``python -m bench.landing [--config configs/sim_trials.yaml] [--categories trousers,tie,scarf]
[--per-category 16] [--seed 70707] [--set SECTION.KEY=VALUE ...] [--pick-along SHARE] [--workers N] [--out FILE]``
makes one-garment
trial scenes (the categories in turn, laid and lit as in ``bench.held_view``), picks each garment
where the oracle's plan says and places it in its own tub, then judges it as the trials do (more
than ``baskets.inside_fraction`` of its cloth inside). The trials' own oracle runs see a long
garment fail to land a few times in 135 attempts; this measures the placement with one garment
at a time, so a change of the cell (``--set``, e.g. ``baskets.lower_end_far_m=-0.1``: where over the tub
the gripper opens) can be compared on the same scenes; a change that leaves the pick alone leaves
everything up to the carry the same. ``--pick-along`` picks each garment at a set share of its length
instead (e.g. 0.05, near an end, against 0.5, its middle): where a long garment is held decides how
far it hangs.

Over the tub, before the lowering, it also records where the held cloth is: the share of its
vertices already inside the tub, and the share hanging outside the tub's walls below its rim
(draped over a wall); and where along the garment the pinch holds it (``held_along``: 0 and 1 are
its two ends), since a long garment held near an end hangs at nearly its full length, below the
rims (docs/cell.md, "Scarves held at an end"); the summary scores those held within ``END_ZONE``
of an end apart. Prints and saves JSON (default ``bench/results/landing.json``).
"""
from __future__ import annotations

import argparse
import os
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from bench.one_garment import along_long_axis, one_garment_scene, oracle_pick, pick_along
from bench.report import report
from graspall.config import ConfigError, load_config, seed_arg
from graspall.dataset import check_writable
from graspall.parallel import run_jobs
from graspall.trials import wilson_interval
from sim.config import TrialConfig, validate_trials
from sim.scenes import to_local_xy
from sim.trials import preflight

DEFAULT_OUT = "bench/results/landing.json"
LONG_GARMENTS = ("trousers", "tie", "scarf", "skirt", "top")  # the ones that hang longer than a tub is high
END_ZONE = 0.15  # a pinch this share of the garment's length from an end holds it "near an end"


def draped_share(vertices: np.ndarray, basket) -> float:
    """Share of the cloth's vertices outside the tub's walls and below its rim: hanging over a wall."""
    local = to_local_xy(vertices, basket.centre[:2], basket.yaw)
    outside = ~np.all(np.abs(local) <= basket.half_extents, axis=1)
    return float((outside & (vertices[:, 2] <= basket.centre[2] + basket.height)).mean())


def held_along(flat_vertices: np.ndarray, held: list[int]) -> float:
    """Where a pinch holds a garment: the held vertices' mean place along the garment's long axis as cut
    (the principal axis of its flat mesh's (V, 3) vertices, before any fold), 0 and 1 at its two ends."""
    along = along_long_axis(flat_vertices)
    return float((along[held].mean() - along.min()) / np.ptp(along))


def held_near_an_end(row: dict) -> bool:
    """Did the pick hold the garment within ``END_ZONE`` of its length of one of its ends?"""
    return min(row["held_along"], 1.0 - row["held_along"]) < END_ZONE


def _scene(job: dict) -> dict:
    """Pick one garment with perfect masks, place it in its tub, judge it."""
    cfg, category = job["cfg"], job["category"]
    row = {"index": job["index"], "category": category}
    with one_garment_scene(cfg, job["seed"], job["index"], category) as (tw, robot, obs):
        share = job.get("pick_along")
        why = oracle_pick(cfg, robot, obs) if share is None else pick_along(cfg, tw, robot, share)
        if why:
            return {**row, "picked": False, "reason": why}
        garment = tw.garment(robot.last_lifted)
        row["held_along"] = round(held_along(garment.sample.mesh.vertices, tw.arm.pinch.vertices[garment.body]), 4)
        over = {}

        def look() -> None:
            v, basket = tw.garment(robot.last_lifted).vertices(tw.client), tw.basket(category)
            over.update(inside=float(basket.inside(v).mean()), draped=draped_share(v, basket))

        robot.before_lowering = look
        placed = robot.place(category)
        o = tw.judge(robot.last_lifted, category)
        seen = {f"{k}_before_lowering": round(v, 4) for k, v in over.items()}  # none if it never got over the tub
        return {**row, "picked": True, "landed": placed.released and o.success,
                "reason": o.reason if placed.released else placed.reason, "inside": round(o.inside_fraction, 4),
                "inside_before_lowering": None, "draped_before_lowering": None, **seen}


def summarise(rows: list[dict], categories: list[str]) -> dict:
    """Landed / placed per category, overall, and for garments held near an end (within ``END_ZONE`` of their
    length) and elsewhere, with Wilson 95% intervals; picks that held nothing apart."""
    placed = [r for r in rows if r["picked"]]

    def score(sub: list[dict]) -> dict:
        n, k = len(sub), sum(r["landed"] for r in sub)
        return {"placed": n, "landed": k, "rate": round(k / n, 4) if n else None, "rate_ci95": wilson_interval(k, n)}

    seen = [r for r in placed if r["draped_before_lowering"] is not None]  # those that got over their tub
    return {"all": score(placed), "per_category": {c: score([r for r in placed if r["category"] == c]) for c in categories},
            "held_near_an_end": score([r for r in placed if held_near_an_end(r)]),
            "held_elsewhere": score([r for r in placed if not held_near_an_end(r)]),
            "not_picked": dict(Counter(r["reason"] for r in rows if not r["picked"])),
            "draped_before_lowering": {
                "landed_max": max((r["draped_before_lowering"] for r in seen if r["landed"]), default=None),
                "failed": sorted(r["draped_before_lowering"] for r in seen if not r["landed"])}}

def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.landing", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/sim_trials.yaml")
    ap.add_argument("--categories", default=",".join(LONG_GARMENTS), help="comma-separated (default: %(default)s)")
    ap.add_argument("--per-category", type=int, default=16, help="scenes per category (default: %(default)s)")
    ap.add_argument("--seed", type=seed_arg, default=70_707, help="the scenes' seed (no other run uses it)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="change one key of the config for this run (repeatable), e.g. baskets.lower_end_far_m=-0.1")
    ap.add_argument("--pick-along", type=float, default=None, metavar="SHARE",
                    help="pick each garment at its top-layer vertex this share of the way along its long axis "
                         "(0 and 1: its ends) instead of where the oracle's plan says")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    try:
        cfg = validate_trials(load_config(TrialConfig, args.config, args.set))
        preflight(cfg)  # a cell the arm cannot serve is refused here, not reported as 0 landed
        categories = [c.strip() for c in args.categories.split(",") if c.strip()]
        unknown = [c for c in categories if c not in cfg.world.scene.categories]
        if unknown or not categories:
            raise ConfigError(f"--categories: {unknown or 'none given'}; the cell's categories are "
                              f"{list(cfg.world.scene.categories)}")
        if args.pick_along is not None and not 0.0 <= args.pick_along <= 1.0:
            raise ConfigError(f"--pick-along: a share of the garment's length in [0, 1], got {args.pick_along}")
        if args.per_category < 1 or args.workers < 1:
            raise ConfigError(f"--per-category and --workers must be positive, got {args.per_category}, {args.workers}")
        check_writable(Path(args.out).parent, "--out")  # before any scene: the results must have somewhere to go
    except (ConfigError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    jobs = [{"cfg": cfg, "seed": args.seed, "index": i, "category": categories[i % len(categories)],
             "pick_along": args.pick_along} for i in range(args.per_category * len(categories))]
    rows = sorted(run_jobs(_scene, jobs, args.workers, fresh=True), key=lambda r: r["index"])
    result = {"benchmark": "landing", "config": args.config, "set": args.set, "seed": args.seed,
              "pick_along": args.pick_along,
              "strategy": cfg.protocol.strategy, "scenes": len(jobs), **summarise(rows, categories), "rows": rows}
    report(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
