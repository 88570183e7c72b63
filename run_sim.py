"""Closed-loop garment grasp trials in simulation across lighting: ``python run_sim.py``.

The paper's protocol (Experimental Setup, "Metrics"): every garment category has its own
basket; an attempt succeeds when the garment is grasped and lands in its own basket;
15 attempts per luminance bin (0-40, 40-80, 80-120), 3 rounds, mean and spread. The
world judges success from the cloth itself. Prints the table and saves JSON, CSV and a
plot under ``--out``.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from graspall import DEFAULT_CHECKPOINT
from graspall.config import ConfigError, load_config, to_dict
from graspall.grasp import STRATEGIES
from graspall.trials import print_table, summarise, write_outputs
from sim.config import TrialConfig, validate_trials
from sim.run import make_perception, run_trials


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python run_sim.py", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/sim_trials.yaml")
    ap.add_argument("--perception", default=DEFAULT_CHECKPOINT,
                    help=f"a model checkpoint (default: the shipped GraspALL, {DEFAULT_CHECKPOINT}) "
                         "or 'oracle' (ground-truth masks)")
    ap.add_argument("--strategy", choices=None, help=f"grasp strategy: {', '.join(STRATEGIES)} (default: config)")
    ap.add_argument("--trials", type=int, help="attempts per luminance bin and round (default: config, 15)")
    ap.add_argument("--rounds", type=int, help="rounds (default: config, 3)")
    ap.add_argument("--seed", type=int, help="trial seed (default: config)")
    ap.add_argument("--gui", action="store_true", help="show the PyBullet GUI (needs a display)")
    ap.add_argument("--record", metavar="DIR", help="save every attempt's frame, depth, mask, grasp pixel and outcome")
    ap.add_argument("--out", default="runs/sim_trials", help="where summary.json, attempts.csv and the plot go")
    args = ap.parse_args(argv)
    try:
        cfg = load_config(TrialConfig, args.config)
        for key in ("strategy", "trials", "rounds", "seed"):
            if getattr(args, key) is not None:
                setattr(cfg, key, getattr(args, key))
        validate_trials(cfg)
        from sim.trials import preflight
        preflight(cfg)
        perception = make_perception(args.perception, list(cfg.world.scene.categories))
        record = Path(args.record) if args.record else None
        if record is not None:
            record.mkdir(parents=True, exist_ok=True)
    except (ConfigError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    t0 = time.time()
    try:
        rows = run_trials(cfg, record, args.gui, perception=perception)
    except RuntimeError as exc:  # e.g. --gui without a display
        print(f"error: {exc}", file=sys.stderr)
        return 2
    summary = summarise(rows, cfg.bins, cfg.rounds)
    meta = {"perception": args.perception, "wall_s": round(time.time() - t0, 1)}
    write_outputs(Path(args.out), rows, summary, cfg.bins, f"{args.perception}, {cfg.strategy}",
                  {**meta, "config": to_dict(cfg)})
    print_table(summary)
    print(f"\nwrote {args.out}/summary.json, attempts.csv, success_vs_luminance.png in {meta['wall_s']} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
