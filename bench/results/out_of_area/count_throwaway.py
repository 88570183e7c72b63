"""Throwaway: how often a trial scene lays a garment wholly outside the served region (no pixel of it there)."""
import sys, json
import numpy as np
from graspall.config import load_config
from graspall.loop import base_points, workspace_mask
from sim.config import TrialConfig
from sim.trials import TrialWorld
from sim.backend import SimRobot
cfg = load_config(TrialConfig, "configs/sim_trials.yaml", [])
tw = TrialWorld(cfg)
rows = []
for rnd in range(int(sys.argv[1])):
    for target in range(3):
        for scene in range(int(sys.argv[2])):
            rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, rnd, target, scene]))
            try:
                st = tw.new_scene(rng)
            except Exception as e:
                print("setup", e); continue
            robot = SimRobot(tw, rng)
            from sim.lighting import sample_ladder
            robot.set_light(sample_ladder(cfg.world.lighting, rng)[0])
            obs = robot.observe()
            truth = robot.oracle_mask()
            ws = workspace_mask(obs.depth, base_points(obs), robot.workspace)
            for g in st.garments:
                px = truth == g.category_id
                rows.append({"scene": [rnd, target, scene], "category": g.category, "pixels": int(px.sum()), "in_area": int((px & ws).sum())})
                if rows[-1]["in_area"] == 0: print("OUT", rows[-1], flush=True)
tw.close()
out = [r for r in rows if r["in_area"] == 0]
print(len(rows), "garments,", len(out), "with no pixel in the served region")
json.dump(rows, open("runs/s36/out_of_area.json", "w"))
