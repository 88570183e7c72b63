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

import cv2
import numpy as np
from tqdm import tqdm

from graspall.config import ConfigError, load_config, to_dict
from graspall.dataset import atomic_write_bytes, atomic_write_json
from graspall.grasp import STRATEGIES
from graspall.imaging import depth_to_mm
from graspall.loop import Attempt, GraspLoop
from sim.config import TrialConfig, validate_trials


def bin_of(lum: float, bins: list[list[float]]) -> int | None:
    for i, (lo, hi) in enumerate(bins):
        if lo <= lum < hi:
            return i
    return None


def _record(dirpath: Path, row: dict, attempt: Attempt) -> None:
    """Save what the loop saw and did in one attempt: frame, depth, mask, chosen pixel, outcome."""
    name = f"r{row['round']}_a{row['attempt']:04d}"
    obs = attempt.observation
    img = obs.rgb.copy()
    if attempt.pixel:
        cv2.drawMarker(img, attempt.pixel, (255, 0, 0), cv2.MARKER_CROSS, 12, 2)
    for suffix, image in (("rgb", cv2.cvtColor(obs.rgb, cv2.COLOR_RGB2BGR)), ("grasp", cv2.cvtColor(img, cv2.COLOR_RGB2BGR)),
                          ("depth", depth_to_mm(obs.depth)), ("mask", attempt.mask)):
        atomic_write_bytes(dirpath / f"{name}_{suffix}.png", cv2.imencode(".png", image)[1].tobytes())
    atomic_write_json(dirpath / f"{name}.json", row)


DEFAULT_CHECKPOINT = "checkpoints/graspall.pt"  # the shipped GraspALL model (python -m graspall.train)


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
    perception = perception or OracleSegmenter
    from sim.trials import TrialWorld, light_for_bin
    from sim.world import SceneSetupError
    tw = TrialWorld(cfg, gui=gui)
    categories = list(cfg.world.scene.categories)
    rows: list[dict] = []
    total = cfg.rounds * len(cfg.bins) * cfg.trials
    progress = tqdm(total=total, desc="attempts", unit="attempt", disable=quiet)
    try:
        for rnd in range(cfg.rounds):
            counts = [0] * len(cfg.bins)
            scene_no = 0
            while min(counts) < cfg.trials:
                target = int(np.argmin(counts))
                rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, rnd, scene_no]))
                scene_no += 1
                try:
                    state = tw.new_scene(rng)
                except SceneSetupError:
                    continue
                robot = SimRobot(tw, rng)
                setting, lum = light_for_bin(tw, *cfg.bins[target], rng)
                measured = bin_of(lum, cfg.bins)
                if measured is None or counts[measured] >= cfg.trials:
                    continue  # this scene cannot be lit into a bin that still needs attempts
                robot.set_light(setting)
                budget = min(cfg.attempts_per_scene, cfg.trials - counts[measured])
                loop = GraspLoop(robot, perception(robot), categories, cfg.strategy, cfg.k, budget,
                                 cfg.arm.approach_height_m)

                def on_attempt(a: Attempt) -> None:
                    b = bin_of(a.luminance, cfg.bins)
                    b = measured if b is None else b  # the same light; a removed garment can nudge the mean
                    outcome = tw.judge(robot.last_lifted if a.holding else None, a.basket if a.placed else None)
                    row = {"round": rnd, "attempt": len(rows), "scene": scene_no - 1, "scene_type": state.layout.scene_type,
                           "luminance": round(a.luminance, 2), "bin": f"{cfg.bins[b][0]:g}-{cfg.bins[b][1]:g}",
                           "predicted": a.basket, "lifted": outcome.garment_category, "success": outcome.success,
                           "reason": a.reason if not a.holding else (outcome.reason or a.reason),
                           "inside_fraction": round(outcome.inside_fraction, 3), "pixel": a.pixel,
                           "point_base": None if a.point_base is None else [round(x, 4) for x in a.point_base],
                           "seconds": {k: round(v, 3) for k, v in a.seconds.items()},
                           "robot_seconds": {k: round(v, 3) for k, v in robot.timing.items()}}
                    for k in robot.timing:
                        robot.timing[k] = 0.0
                    counts[b] += 1
                    rows.append(row)
                    progress.update(1)
                    if record is not None:
                        _record(record, row, a)

                loop.run(on_attempt)
    finally:
        progress.close()
        tw.close()
    return rows


def summarise(rows: list[dict], cfg: TrialConfig) -> dict:
    bins = [f"{lo:g}-{hi:g}" for lo, hi in cfg.bins]
    per_bin = {}
    for b in bins:
        rates = []
        for rnd in range(cfg.rounds):
            r = [x["success"] for x in rows if x["bin"] == b and x["round"] == rnd]
            if r:
                rates.append(float(np.mean(r)))
        n = [x for x in rows if x["bin"] == b]
        per_bin[b] = {"attempts": len(n), "successes": int(sum(x["success"] for x in n)),
                      "success_rate_mean": round(float(np.mean(rates)), 4) if rates else None,
                      "success_rate_std": round(float(np.std(rates)), 4) if rates else None,
                      "per_round": [round(x, 4) for x in rates]}
    cats = sorted({x["predicted"] for x in rows if x["predicted"]})
    per_category = {c: {"attempts": sum(1 for x in rows if x["predicted"] == c),
                        "successes": sum(1 for x in rows if x["predicted"] == c and x["success"])} for c in cats}
    reasons: dict[str, int] = {}
    for x in rows:
        if not x["success"]:
            key = x["reason"].split(":")[0] if x["reason"] else "unknown"
            key = "only part landed in its basket" if key.startswith("only ") else key
            key = "the pinch lifted another garment (wrong basket)" if " was put in the " in key else key
            reasons[key] = reasons.get(key, 0) + 1
    secs = [sum(x["seconds"].values()) for x in rows]
    return {"attempts": len(rows), "success_rate": round(float(np.mean([x["success"] for x in rows])), 4) if rows else None,
            "per_bin": per_bin, "per_category": per_category, "failure_reasons": reasons,
            "seconds_per_attempt_median": round(float(np.median(secs)), 3) if secs else None}


def write_outputs(out: Path, rows: list[dict], summary: dict, cfg: TrialConfig, meta: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "summary.json", {**meta, "config": to_dict(cfg), **summary})
    fields = ["round", "attempt", "scene", "scene_type", "luminance", "bin", "predicted", "lifted", "success",
              "inside_fraction", "reason"]
    lines = [",".join(fields)] + [",".join(_csv(x[f]) for f in fields) for x in rows]
    atomic_write_bytes(out / "attempts.csv", ("\n".join(lines) + "\n").encode())
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5, 3.4))
    centres = [0.5 * (lo + hi) for lo, hi in cfg.bins]
    means = [summary["per_bin"][b]["success_rate_mean"] for b in summary["per_bin"]]
    stds = [summary["per_bin"][b]["success_rate_std"] for b in summary["per_bin"]]
    ax.errorbar(centres, [m if m is not None else np.nan for m in means],
                yerr=[s if s is not None else 0 for s in stds], marker="o", capsize=4,
                label=f"{meta['perception']}, {cfg.strategy}")
    ax.set(xlabel="image luminance (bin centre)", ylabel="grasp success rate", ylim=(0, 1.05),
           title="Closed-loop grasp success against luminance")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "success_vs_luminance.png", dpi=100)
    plt.close(fig)


def _csv(v) -> str:
    s = str(v)
    return '"' + s.replace('"', "'") + '"' if ("," in s or '"' in s) else s


def print_table(summary: dict) -> None:
    print(f"\n{'luminance':>10} | {'attempts':>8} | {'success (mean +- std over rounds)':>34}")
    for b, r in summary["per_bin"].items():
        m, s = r["success_rate_mean"], r["success_rate_std"]
        print(f"{b:>10} | {r['attempts']:>8} | {'-' if m is None else f'{100 * m:5.1f}% +- {100 * s:4.1f}':>34}")
    print("\nper category: " + ", ".join(f"{c} {v['successes']}/{v['attempts']}" for c, v in summary["per_category"].items()))
    print("failures: " + (", ".join(f"{k} {v}" for k, v in summary["failure_reasons"].items()) or "none"))
    print(f"median wall time per attempt: {summary['seconds_per_attempt_median']} s")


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
    summary = summarise(rows, cfg)
    meta = {"perception": args.perception, "wall_s": round(time.time() - t0, 1)}
    write_outputs(Path(args.out), rows, summary, cfg, meta)
    print_table(summary)
    print(f"\nwrote {args.out}/summary.json, attempts.csv, success_vs_luminance.png in {meta['wall_s']} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
