"""Pictures of the sorting cell: a top view, and side views of the arm carrying a top to its tub and after it.

``python -m sim.cell_views --out docs/img/cell.png`` builds one trial scene with a top on
the sofa, picks it with the oracle's depth-optimal point, rides it to its tub in the
carry pose (side view), lowers it in and lets go (side view), and renders the cell from
above. The views come from a free camera (TinyRenderer), not the cell's overhead RGB-D
camera. ``--attempts DIR`` instead tiles attempts that ``run_sim.py --record DIR`` saved:
the overhead frame with its luminance, the mask and the grasp point, and the outcome.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from graspall.config import ConfigError, load_config, seed_arg
from graspall.grasp import deproject
from graspall.loop import GraspLoop
from sim.config import TrialConfig, validate_trials
from sim.trials import preflight


def free_camera_image(client, eye: np.ndarray, target: np.ndarray, up: np.ndarray, size: int = 480,
                      fov_deg: float = 55.0) -> tuple[np.ndarray, np.ndarray]:
    """(size, size, 3) uint8 image and (size, size) body-id segmentation of the world from a free camera
    in a fixed light."""
    view = client.computeViewMatrix(eye.tolist(), target.tolist(), up.tolist())
    proj = client.computeProjectionMatrixFOV(fov_deg, 1.0, 0.05, 8.0)
    _, _, rgba, _, seg = client.getCameraImage(size, size, view, proj, renderer=client.ER_TINY_RENDERER,
                                               lightDirection=[0.4, -0.3, 1.0], lightColor=[1, 1, 1],
                                               lightAmbientCoeff=0.6, lightDiffuseCoeff=0.45, lightSpecularCoeff=0.02,
                                               shadow=0)
    return np.asarray(rgba, np.uint8).reshape(size, size, 4)[:, :, :3], np.asarray(seg).reshape(size, size)


def render_view(client, eye: np.ndarray, target: np.ndarray, up: np.ndarray, size: int = 480,
                fov_deg: float = 55.0) -> np.ndarray:
    """(size, size, 3) uint8 image of the world from a free camera."""
    return free_camera_image(client, eye, target, up, size, fov_deg)[0]


def _world(T: np.ndarray, p) -> np.ndarray:
    return (T @ np.array([*p, 1.0]))[:3]


def cell_pictures(cfg: TrialConfig, seed: int = 3) -> dict:
    """The views of one scene: 'top', 'carry' (the top held over its tub), 'placed' (after release), and
    'inside', the share of the top's vertices that landed in its tub."""
    from sim.backend import OracleSegmenter, SimRobot
    from sim.lighting import sample_ladder
    from sim.trials import TrialWorld
    tw = TrialWorld(cfg)
    try:
        rng = np.random.default_rng(seed)
        tw.new_scene(rng, scene_type="sofa", categories=["top"])
        robot = SimRobot(tw, rng)
        robot.set_light(sample_ladder(cfg.world.lighting, rng)[0])
        T = tw.arm.T_world_cell
        views: dict = {"top": render_view(tw.client, _world(T, [-0.15, 0.0, 3.4]), _world(T, [-0.15, 0.0, -0.5]),
                                          T[:3, 0])}
        obs = robot.observe()
        _, g = GraspLoop(robot, OracleSegmenter(robot), list(cfg.world.scene.categories), cfg.protocol).plan(obs)
        point = deproject(g.u, g.v, obs.depth[g.v, g.u], obs.intrinsics, obs.T_base_cam)
        if not robot.pick(point, cfg.protocol.approach_height_m).holding:
            raise RuntimeError("the pick for the picture held nothing; try another --seed")
        side = {}

        def snapshot() -> None:  # the arm holds the top over its tub, before lowering
            s = tw.arm.rail_s
            side["eye"], side["target"] = _world(T, [-1.7, s - 1.4, 0.45]), _world(T, [-0.3, s, -0.3])
            views["carry"] = render_view(tw.client, side["eye"], side["target"], T[:3, 2])

        robot.before_lowering = snapshot
        robot.place("top")
        views["placed"] = render_view(tw.client, side["eye"], side["target"], T[:3, 2])
        views["inside"] = tw.judge(robot.last_lifted, "top").inside_fraction
        return views
    finally:
        tw.close()


def tile_attempts(folder: Path, out: Path, limit: int) -> int:
    """A figure of recorded attempts: frame (luminance), mask over the frame with the grasp cross, outcome."""
    import json

    import cv2
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = sorted(folder.glob("*.json"), key=lambda p: json.loads(p.read_text())["luminance"])
    if not rows:
        print(f"error: {folder} holds no recorded attempts (run_sim.py --record {folder})", file=sys.stderr)
        return 2
    pick = [rows[int(i)] for i in np.linspace(0, len(rows) - 1, min(limit, len(rows)))]
    fig, axes = plt.subplots(2, len(pick), figsize=(2.3 * len(pick), 4.8), squeeze=False)
    palette = (plt.get_cmap("tab10")(np.arange(10))[:, :3] * 255).astype(np.uint8)
    for j, path in enumerate(pick):
        row = json.loads(path.read_text())
        stem = str(path)[:-len(".json")]
        rgb = cv2.cvtColor(cv2.imread(stem + "_rgb.png"), cv2.COLOR_BGR2RGB)
        mask = cv2.imread(stem + "_mask.png", cv2.IMREAD_UNCHANGED)
        over = np.where(mask[..., None] > 0, (0.5 * palette[mask % 10] + 0.5 * rgb).astype(np.uint8), rgb)
        axes[0, j].imshow(rgb)
        axes[0, j].set_title(f"luminance {row['luminance']:.0f}", fontsize=8)
        axes[1, j].imshow(over)
        if row.get("pixel"):
            axes[1, j].plot([row["pixel"][0]], [row["pixel"][1]], marker="x", color="white", markersize=9, mew=2.5)
        verdict = "success" if row["success"] else row["reason"][:28]
        axes[1, j].set_title(f"{row['predicted'] or '-'}: {verdict}", fontsize=8)
        for ax in axes[:, j]:
            ax.axis("off")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    print(f"wrote {out} ({len(pick)} attempts)")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.cell_views", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/sim_trials.yaml")
    ap.add_argument("--seed", type=seed_arg, default=3)
    ap.add_argument("--out", default="docs/img/cell.png")
    ap.add_argument("--attempts", metavar="DIR", help="tile the attempts run_sim.py --record DIR saved, instead")
    ap.add_argument("--max", type=int, default=6, help="attempts to tile (with --attempts)")
    args = ap.parse_args(argv)
    if args.attempts:
        return tile_attempts(Path(args.attempts), Path(args.out), args.max)
    try:
        cfg = validate_trials(load_config(TrialConfig, args.config))
        preflight(cfg)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    views = cell_pictures(cfg, args.seed)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 4.7))
    titles = {"top": "top view: rail, pedestal, one tub per category, the sofa",
              "carry": "side view: a top held in the carry pose over its tub",
              "placed": f"lowered and released: {views['inside']:.0%} of its vertices in the tub"}
    for ax, key in zip(axes, ("top", "carry", "placed")):
        ax.imshow(views[key])
        ax.set_title(titles[key], fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out} (the top landed {views['inside']:.0%} inside its tub)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
