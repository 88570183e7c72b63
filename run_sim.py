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

from tqdm import tqdm

from graspall import DEFAULT_CHECKPOINT
from graspall.config import ConfigError, load_config, to_dict
from graspall.grasp import STRATEGIES
from graspall.loop import Attempt, GraspLoop
from graspall.trials import attempt_row, bin_label, print_table, record_attempt, summarise, write_outputs
from sim.config import TrialConfig, validate_trials


def make_perception(spec: str, categories: list[str]):
    """``(robot) -> segmenter`` for 'oracle' or a checkpoint path; checks the checkpoint before any trial."""
    if spec == "oracle":
        from sim.backend import OracleSegmenter
        return OracleSegmenter
    if not Path(spec).is_file():
        raise ConfigError(f"--perception: checkpoint {spec} does not exist "
                          "(use 'oracle' or a checkpoint written by python -m graspall.train)")
    from graspall.model import CheckpointError
    from graspall.segmenter import ModelSegmenter
    try:
        segmenter = ModelSegmenter(spec, class_names=categories)
    except CheckpointError as exc:
        raise ConfigError(f"--perception: {exc}") from exc
    return lambda robot: segmenter


def run_trials(cfg: TrialConfig, record: Path | None = None, gui: bool = False, quiet: bool = False,
               perception=None) -> list[dict]:
    """All rounds of trials; one row per attempt. ``perception`` is a ``(robot) -> segmenter`` (default: oracle)."""
    from sim.backend import OracleSegmenter, SimRobot
    from sim.trials import TrialSchedule, TrialWorld
    perception = perception or OracleSegmenter
    tw = TrialWorld(cfg, gui=gui)
    schedule = TrialSchedule(tw, SimRobot)
    categories = list(cfg.world.scene.categories)
    rows: list[dict] = []
    progress = tqdm(total=cfg.rounds * len(cfg.bins) * cfg.trials, desc="attempts", unit="attempt", disable=quiet)
    try:
        while (ep := schedule.next_episode()) is not None:
            robot = ep.robot
            loop = GraspLoop(robot, perception(robot), categories, cfg.strategy, cfg.k, ep.budget,
                             cfg.arm.approach_height_m)

            def on_attempt(a: Attempt, ep=ep, robot=robot) -> None:
                b = schedule.count(ep, a.luminance)
                outcome = tw.judge(robot.last_lifted if a.holding else None, a.basket if a.placed else None)
                row = attempt_row(ep.round, len(rows), ep.scene, ep.scene_type, bin_label(cfg.bins, b), a,
                                  vars(outcome) | {"lifted": outcome.garment_category})
                row["robot_seconds"] = {k: round(v, 3) for k, v in robot.timing.items()}
                for k in robot.timing:
                    robot.timing[k] = 0.0
                rows.append(row)
                progress.update(1)
                if record is not None:
                    record_attempt(record, row, a)

            loop.run(on_attempt)
    finally:
        progress.close()
        tw.close()
    return rows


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
