"""What one physics step of a garment costs, resting on the furniture and falling in free air, and why.

``python -m bench.cloth_step [--config configs/sim_trials.yaml] [--seed 40000] [--steps 150] [--out FILE]``
lays one garment of each category in the cell's pick area (the trial world's own scene setup, one
garment at a time), then steps it ``--steps`` times where it rests and ``--steps`` times in free air (the
same garment moved far above everything, as parking moves it), and reports for each the wall time of a
step and how many times the deformable solver applied its system matrix in a step (from PyBullet's
profile log: one product per iteration of its Krylov solve, plus a few). Prints and saves JSON (default
``bench/results/cloth_step.json``).

Why it matters: an attempt is about 2,000 steps of the held garment (README, "Attempt speed"), so the
cost of a step in contact is what bounds the attempt's wall time (docs/pybullet_cloth.md, "Cost of a
step").
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pybullet

from bench.report import report
from graspall.config import ConfigError, load_config, seed_arg
from graspall.dataset import check_writable
from sim.config import TrialConfig, validate_trials

DEFAULT_OUT = "bench/results/cloth_step.json"
MATRIX_PRODUCT = "multiply"  # the profile name of the deformable solver's matrix-vector product


def solver_products(client, steps: int, log_dir: Path) -> float:
    """Matrix-vector products of the deformable solve per step, over ``steps`` steps, from the profile log."""
    path = log_dir / "timings.json"
    log = client.startStateLogging(pybullet.STATE_LOGGING_PROFILE_TIMINGS, str(path))
    for _ in range(steps):
        client.stepSimulation()
    client.stopStateLogging(log)
    written = sorted(log_dir.glob("timings.json*"))  # PyBullet appends the thread's number to the name
    if not written:
        raise RuntimeError(f"PyBullet wrote no profile log under {log_dir}")
    events = json.loads(written[-1].read_text())["traceEvents"]
    for f in written:
        f.unlink()
    products = sum(1 for e in events if e.get("ph") == "B" and re.sub(r"\d+$", "", e["name"]) == MATRIX_PRODUCT)
    return products / steps


def step_ms(client, steps: int) -> float:
    t0 = time.perf_counter()
    for _ in range(steps):
        client.stepSimulation()
    return 1000.0 * (time.perf_counter() - t0) / steps


def measure(cfg: TrialConfig, category: str, seed: int, steps: int, log_dir: Path) -> dict:
    """One garment of ``category`` laid by the trial world: its step where it rests and in free air."""
    from sim.trials import TrialWorld
    tw = TrialWorld(cfg)
    try:
        state = tw.new_scene(np.random.default_rng([seed, cfg.world.scene.categories.index(category)]),
                             categories=[category])
        c, garment = tw.client, state.garments[0]
        row = {"category": category, "vertices": int(len(garment.vertices(c))), "scene": state.layout.scene_type}
        row["resting_ms"] = round(step_ms(c, steps), 3)
        row["resting_products"] = round(solver_products(c, steps, log_dir), 1)
        garment.park(c)  # far above everything: it falls, touching nothing
        row["free_ms"] = round(step_ms(c, steps), 3)
        row["free_products"] = round(solver_products(c, steps, log_dir), 1)
        return row
    finally:
        tw.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.cloth_step", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/sim_trials.yaml")
    ap.add_argument("--seed", type=seed_arg, default=40_000)
    ap.add_argument("--steps", type=int, default=150, help="steps timed in each state")
    ap.add_argument("--out", default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    try:
        cfg = validate_trials(load_config(TrialConfig, args.config))
        if args.steps < 1:
            raise ConfigError(f"--steps must be at least 1, got {args.steps}")
        check_writable(Path(args.out).parent, "--out")
    except (ConfigError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        rows = [measure(cfg, cat, args.seed, args.steps, Path(tmp)) for cat in cfg.world.scene.categories]
    for r in rows:
        print(f"{r['category']:>9} {r['vertices']:4d} vertices  resting {r['resting_ms']:6.2f} ms "
              f"({r['resting_products']:5.1f} products)  free {r['free_ms']:5.2f} ms ({r['free_products']:5.1f})",
              file=sys.stderr)
    resting, free = [r["resting_ms"] for r in rows], [r["free_ms"] for r in rows]
    report({"config": args.config, "seed": args.seed, "steps": args.steps, "physics_dt": cfg.world.scene.physics_dt,
            "garments": rows,
            "median_ms": {"resting": round(float(np.median(resting)), 3), "free": round(float(np.median(free)), 3)},
            "median_products": {"resting": float(np.median([r["resting_products"] for r in rows])),
                                "free": float(np.median([r["free_products"] for r in rows]))}}, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
