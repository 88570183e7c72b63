"""Does scene setup leave one garment passing through another? Stacked pairs settled each way, with intervals.

``python -m bench.stacked_settle [--config configs/sim_trials.yaml] [--scenes 24] [--seed 50000]
[--workers N] [--out FILE]`` lays two-garment scenes in the cell's pick area (a large garment and a
small one, six pairings in turn, as the trials lay them) and settles each one three ways from the
same random stream: at the full physics step throughout (how scenes settled before), with the first
``scene.stacked_fall_s`` stepped ``scene.stacked_fall_substeps`` times finer (the cell's default), and
finer and laid again while the settled cloths still cross (the default with
``scene.reject_crossing_cloth``). For each it counts the scenes whose settled garments overlap seen
from above, the share of those whose cloths cross (``sim.garments.cloths_crossing``: one cloth's edges
through the other's triangles), and the wall time of the setup. Prints and saves JSON (default
``bench/results/stacked_settle.json``).

Why it matters: a pair that crosses comes up together when either is lifted, and in the trials every
garment carried along with the held one came from such a scene (docs/pybullet_cloth.md).
"""
from __future__ import annotations

import argparse
import copy
import os
import sys
import time
from pathlib import Path

import numpy as np

from bench.report import report
from graspall.config import ConfigError, load_config, seed_arg
from graspall.dataset import check_writable
from graspall.parallel import run_jobs
from graspall.trials import wilson_interval
from sim.config import TrialConfig, validate_trials

DEFAULT_OUT = "bench/results/stacked_settle.json"
PAIRS = (("skirt", "sock"), ("top", "hat"), ("trousers", "tie"), ("scarf", "glove"), ("top", "brief"), ("skirt", "tie"))


def variants(cfg: TrialConfig) -> dict[str, TrialConfig]:
    """The three ways of settling, as configs: the full step, finer steps while falling, and finer and laid again."""
    out = {}
    for name, substeps, reject in (("full step", 1, False), ("finer fall", cfg.world.scene.stacked_fall_substeps, False),
                                   ("finer fall, crossing laid again", cfg.world.scene.stacked_fall_substeps, True)):
        c = copy.deepcopy(cfg)
        c.world.scene.stacked_fall_substeps, c.world.scene.reject_crossing_cloth = substeps, reject
        out[name] = validate_trials(c)
    return out


def _scene(job: dict) -> dict:
    """Settle one two-garment scene; whether its garments overlap from above and how many edges cross."""
    from sim.garments import cloths_crossing
    from sim.trials import TrialWorld
    from sim.world import SceneSetupError, overlap_from_above
    tw = TrialWorld(job["cfg"])
    row = {"variant": job["variant"], "index": job["index"], "garments": list(job["pair"])}
    try:
        t0 = time.perf_counter()
        try:
            state = tw.new_scene(np.random.default_rng([job["seed"], job["index"]]), categories=list(job["pair"]))
        except SceneSetupError as exc:
            return {**row, "laid": False, "reason": str(exc), "setup_s": round(time.perf_counter() - t0, 3)}
        setup_s = time.perf_counter() - t0
        (a, b) = state.garments
        va, vb = a.vertices(tw.client), b.vertices(tw.client)
        return {**row, "laid": True, "overlap": overlap_from_above(va, vb), "setup_s": round(setup_s, 3),
                "crossing_edges": cloths_crossing(va, a.sample.mesh.faces, vb, b.sample.mesh.faces)}
    finally:
        tw.close()


def summarise(rows: list[dict]) -> dict:
    laid = [r for r in rows if r["laid"]]
    stacked = [r for r in laid if r["overlap"]]
    k = sum(r["crossing_edges"] > 0 for r in stacked)
    return {"scenes": len(rows), "not_laid": len(rows) - len(laid), "overlapping": len(stacked),
            "overlapping_crossing": k, "crossing_share": round(k / len(stacked), 4) if stacked else None,
            "crossing_share_ci95": wilson_interval(k, len(stacked)),
            "setup_s_median": round(float(np.median([r["setup_s"] for r in rows])), 3) if rows else None,
            "setup_s_median_overlapping": round(float(np.median([r["setup_s"] for r in stacked])), 3) if stacked else None}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.stacked_settle", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/sim_trials.yaml")
    ap.add_argument("--scenes", type=int, default=24, help="two-garment scenes per way of settling (default: %(default)s)")
    ap.add_argument("--seed", type=seed_arg, default=50_000, help="the scenes' seed (no other run uses it)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    try:
        cfg = validate_trials(load_config(TrialConfig, args.config))
        if args.scenes < 1 or args.workers < 1:
            raise ConfigError(f"--scenes and --workers must be positive, got {args.scenes}, {args.workers}")
        check_writable(Path(args.out).parent, "--out")  # before any scene: the results must have somewhere to go
    except (ConfigError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    ways = variants(cfg)
    jobs = [{"cfg": c, "variant": name, "seed": args.seed, "index": i, "pair": PAIRS[i % len(PAIRS)]}
            for i in range(args.scenes) for name, c in ways.items()]
    rows = list(run_jobs(_scene, jobs, args.workers, fresh=True))
    rows.sort(key=lambda r: (list(ways).index(r["variant"]), r["index"]))
    result = {"command": "python -m bench.stacked_settle " + " ".join(argv if argv is not None else sys.argv[1:]),
              "config": args.config, "seed": args.seed,
              "stacked_fall_s": cfg.world.scene.stacked_fall_s,
              "stacked_fall_substeps": cfg.world.scene.stacked_fall_substeps,
              "variants": {name: summarise([r for r in rows if r["variant"] == name]) for name in ways}, "scenes": rows}
    lines = [f"{'settling':34s} {'overlapping':>11s} {'crossing':>9s} {'95% CI':>14s} {'setup s (median)':>17s}"]
    for name, s in result["variants"].items():
        ci = s["crossing_share_ci95"]
        lines.append(f"{name:34s} {s['overlapping']:>11d} {s['overlapping_crossing']:>9d} "
                     f"{f'{ci[0]:.2f}-{ci[1]:.2f}' if ci else '-':>14s} {s['setup_s_median']:>17.2f}")
    report(result, args.out)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
