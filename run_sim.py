"""Closed-loop garment grasp trials in simulation across lighting: ``python run_sim.py``.

The paper's protocol (Experimental Setup, "Metrics"): every garment category has its own
basket; an attempt succeeds when the garment is grasped and lands in its own basket;
15 attempts per luminance bin (0-40, 40-80, 80-120), 3 rounds, mean and spread. The
world judges success from the cloth itself. Prints the table and saves JSON, CSV and a
plot under ``--out``.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from graspall import DEFAULT_CHECKPOINT
from graspall.config import ConfigError, load_config, project_path, seed_arg, to_dict
from graspall.grasp import STRATEGIES
from graspall.namer import namer_from_spec
from graspall.dataset import check_writable
from graspall.rerun_log import check_rerun_available, write_rrd
from graspall.trials import print_table, summarise, write_outputs
from sim.config import TrialConfig, validate_trials
from sim.run import make_perception, run_parts, run_trials


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python run_sim.py", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/sim_trials.yaml")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="change one key of the config for this run (repeatable), e.g. arm.carry_height_m=0.65; "
                         "checked as the file is")
    ap.add_argument("--perception", default=DEFAULT_CHECKPOINT,
                    help=f"a model checkpoint (default: the shipped GraspALL, {DEFAULT_CHECKPOINT}) "
                         "or 'oracle' (ground-truth masks)")
    ap.add_argument("--namer", default="none", help="a garment namer checkpoint (python -m graspall.namer) that "
                    "names the grasped garment's basket (default 'none': the segmentation's vote; unused by the oracle)")
    ap.add_argument("--strategy", choices=None, help=f"grasp strategy: {', '.join(STRATEGIES)} (default: config)")
    ap.add_argument("--trials", type=int, help="attempts per luminance bin and round (default: config, 15)")
    ap.add_argument("--rounds", type=int, help="rounds (default: config, 3)")
    ap.add_argument("--seed", type=seed_arg, help="trial seed (default: config)")
    ap.add_argument("--gui", action="store_true", help="show the PyBullet GUI (needs a display)")
    ap.add_argument("--record", metavar="DIR", help="save every attempt's frame, depth, mask, grasp pixel and outcome")
    ap.add_argument("--rerun", metavar="FILE.rrd", help="also write the attempts as a Rerun recording (rerun extra; "
                                                        "recorded into --record, default OUT/record; open with rerun FILE.rrd)")
    ap.add_argument("--out", default="runs/sim_trials", help="where summary.json, attempts.csv and the plot go")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="(round, bin) parts run in parallel processes (default: the cores, %(default)s); the "
                         "same attempts for any count")
    args = ap.parse_args(argv)
    try:
        cfg = load_config(TrialConfig, args.config, args.set)
        for key in ("strategy", "trials", "rounds"):
            if getattr(args, key) is not None:
                setattr(cfg.protocol, key, getattr(args, key))
        if args.seed is not None:
            cfg.seed = args.seed
        validate_trials(cfg)
        from sim.trials import preflight
        preflight(cfg)
        if args.workers < 1:
            raise ConfigError(f"--workers: must be a positive count, got {args.workers}")
        make_perception(args.perception, list(cfg.world.scene.categories))  # a bad checkpoint fails here, not in a worker
        args.perception = "oracle" if args.perception == "oracle" else str(project_path(args.perception))
        if args.perception == "oracle" or args.namer == "none":
            args.namer = None
        else:
            args.namer = str(project_path(args.namer))
            namer_from_spec(args.namer, list(cfg.world.scene.categories))  # a bad namer fails here too
        record = Path(args.record) if args.record else (Path(args.out) / "record" if args.rerun else None)
        folders = [("--out", Path(args.out))] + ([("--record", record)] if record else [])
        if args.rerun:
            check_rerun_available()
            folders.append(("--rerun", Path(args.rerun).parent))
        for option, folder in folders:
            check_writable(folder, option)  # before any trial: a run's results must have somewhere to go
    except (ConfigError, OSError, ImportError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    t0 = time.time()
    try:
        if args.gui:  # one window, one process
            categories = list(cfg.world.scene.categories)
            rows = run_trials(cfg, record, True, perception=make_perception(args.perception, categories),
                              namer=namer_from_spec(args.namer, categories))
        else:
            rows = run_parts(cfg, args.perception, args.workers, record, namer=args.namer)
    except RuntimeError as exc:  # e.g. --gui without a display
        print(f"error: {exc}", file=sys.stderr)
        return 2
    pr = cfg.protocol
    summary = summarise(rows, pr.bins, pr.rounds)
    meta = {"perception": args.perception, "namer": args.namer, "wall_s": round(time.time() - t0, 1),
            "workers": args.workers}
    write_outputs(Path(args.out), rows, summary, pr.bins, f"{args.perception}, {pr.strategy}",
                  {**meta, "config": to_dict(cfg)})
    print_table(summary)
    print(f"\nwrote {args.out}/summary.json, attempts.csv, success_vs_luminance.png in {meta['wall_s']} s")
    if args.rerun:
        n = write_rrd(record, args.rerun, list(cfg.world.scene.categories), rows)
        print(f"wrote {args.rerun} ({n} attempts; open it with: rerun {args.rerun})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
