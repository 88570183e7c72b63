"""Throwaway: where along each scarf the oracle's depth-optimal pick holds it, with a top view of the pick."""
import sys, json
import numpy as np, cv2
from graspall.config import load_config
from graspall.loop import GraspLoop
from sim.backend import OracleSegmenter
from sim.config import TrialConfig, validate_trials
from bench.one_garment import one_garment_scene, oracle_pick

cfg = validate_trials(load_config(TrialConfig, "configs/sim_trials.yaml", sys.argv[2:]))
res = {}
for idx in map(int, sys.argv[1].split(",")):
    with one_garment_scene(cfg, 70707, idx, "scarf") as (tw, robot, obs):
        names = list(cfg.world.scene.categories)
        _, g = GraspLoop(robot, OracleSegmenter(robot), names, cfg.protocol).plan(obs)
        why = oracle_pick(cfg, robot, obs)
        if why: print(idx, why); continue
        gar = tw.garment(robot.last_lifted)
        v0 = np.asarray(gar.sample.mesh.vertices) if hasattr(gar.sample.mesh, "vertices") else None
        held = robot.tw.arm.pinch.vertices[gar.body]
        # flat (rest) positions: share along the garment's own long axis before folding
        rest = v0[:, :2]; c = rest.mean(0); ax = np.linalg.eigh(np.cov((rest - c).T))[1][:, -1]
        al = (rest - c) @ ax; share = float(((rest[held] - c) @ ax).mean() - al.min()) / float(np.ptp(al))
        img = obs.rgb.copy(); cv2.circle(img, (g.u, g.v), 4, (255, 255, 0), 1)
        cv2.imwrite(f"runs/s36/trace/top_{idx}.png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        res[idx] = round(share, 3); print(idx, "share along the flat scarf", round(share, 3), flush=True)
json.dump(res, open("runs/s36/trace/pick_share.json", "w"))
