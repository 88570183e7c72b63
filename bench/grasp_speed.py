"""Wall time per closed-loop grasp attempt and where it goes: physics, rendering, perception, planning.

``python -m bench.grasp_speed [--config configs/sim_trials.yaml] [--trials 4] [--set SECTION.KEY=VALUE ...]``
runs one round of oracle trials on one core and prints and saves (bench/results/grasp_speed.json)
the median attempt time and the split. Scene setup (settling, choosing the light) is
reported separately: it is per scene, not per attempt.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from graspall.config import ConfigError, count_arg, load_config, seed_arg
from graspall.dataset import check_writable
from bench.report import report
from graspall.trials import summarise
from sim.run import run_trials
from sim.config import TrialConfig, validate_trials
from sim.trials import preflight


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.grasp_speed", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/sim_trials.yaml")
    ap.add_argument("--trials", type=count_arg, default=4, help="attempts per luminance bin (one round)")
    ap.add_argument("--seed", type=seed_arg, default=20_000)
    ap.add_argument("--out", default="bench/results/grasp_speed.json")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="override a key of --config for this run (as run_sim.py --set), e.g. to time another cloth")
    args = ap.parse_args(argv)
    try:
        check_writable(Path(args.out).parent, "--out")  # before the trials: their timings must have somewhere to go
        cfg = load_config(TrialConfig, args.config, args.set)
        cfg.protocol.trials, cfg.protocol.rounds, cfg.seed = args.trials, 1, args.seed
        preflight(validate_trials(cfg))
    except (ConfigError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    rows = run_trials(cfg)
    wall = time.perf_counter() - t0
    per_attempt = [sum(r["seconds"].values()) for r in rows]
    split = {k: float(np.median([r["robot_seconds"][k] for r in rows])) for k in ("physics_s", "render_s", "planning_s")}
    split["perception_s"] = float(np.median([r["seconds"]["perception"] for r in rows]))
    result = {
        "config": args.config, "overrides": args.set, "image_size": cfg.world.camera.size, "attempts": len(rows),
        "attempt_seconds_median": round(float(np.median(per_attempt)), 3),
        "attempt_seconds_p90": round(float(np.percentile(per_attempt, 90)), 3),
        "median_split_seconds": {k.removesuffix("_s"): round(v, 3) for k, v in split.items()},
        "wall_s_including_scene_setup": round(wall, 1),
        "scene_setup_seconds_per_attempt": round((wall - sum(per_attempt)) / max(len(rows), 1), 3),
        "success_rate": round(float(np.mean([r["success"] for r in rows])), 3),
        "failure_reasons": summarise(rows, cfg.protocol.bins, 1)["failure_reasons"],
    }
    report(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
