"""Throwaway: trace where a scarf's cloth is at each stage of the placement (bench.landing's scenes)."""
import sys, json
import numpy as np, cv2
from graspall.config import load_config
from sim.config import TrialConfig, validate_trials
from bench.one_garment import one_garment_scene, oracle_pick
from bench.landing import draped_share
from sim.cell_views import render_view

def main(idx, sets, tag):
    cfg = validate_trials(load_config(TrialConfig, "configs/sim_trials.yaml", sets))
    out = []
    with one_garment_scene(cfg, 70707, idx, "scarf") as (tw, robot, obs):
        why = oracle_pick(cfg, robot, obs)
        g = tw.garment(robot.last_lifted); b = tw.basket("scarf")
        v0 = g.vertices(tw.client)
        held = robot.tw.arm.pinch.vertices[g.body]
        c = v0[:, :2].mean(0); ax = np.linalg.eigh(np.cov((v0[:, :2]-c).T))[1][:, -1]
        al = (v0[:, :2]-c) @ ax; share = float(((v0[held][:, :2]-c) @ ax).mean() - al.min()) / float(np.ptp(al))
        print(f"scene {idx}: held {len(held)} verts at share {share:.2f} along")
        orig = robot._move
        stage = {"n": 0}
        T = tw.arm.T_cell_world if hasattr(tw.arm, "T_cell_world") else None
        def snap(name):
            v = g.vertices(tw.client)
            local = np.abs(__import__("sim.scenes", fromlist=["x"]).to_local_xy(v, b.centre[:2], b.yaw))
            rim = b.centre[2] + b.height
            rec = dict(stage=name, inside=round(float(b.inside(v).mean()), 3), draped=round(draped_share(v, b), 3),
                       above_rim=round(float((v[:, 2] > rim).mean()), 3),
                       low_z=round(float(v[:, 2].min() - b.centre[2]), 3),
                       out_x=round(float((local[:, 0] > b.depth/2).mean()), 3), out_y=round(float((local[:, 1] > b.width/2).mean()), 3))
            out.append(rec); print(rec)
            eye = b.centre + np.array([0, 0, 0.3]); 
            # side view: from along the row direction (tub yaw) 1.6 m away
            yaw = b.yaw; along = np.array([-np.sin(yaw), np.cos(yaw), 0.0]); away = np.array([np.cos(yaw), np.sin(yaw), 0.0])
            img1 = render_view(tw.client, b.centre + 1.8*along + np.array([0,0,0.5]), b.centre + np.array([0,0,0.3]), np.array([0,0,1.0]), 320)
            img2 = render_view(tw.client, b.centre + 1.8*away + np.array([0,0,0.5]), b.centre + np.array([0,0,0.3]), np.array([0,0,1.0]), 320)
            cv2.imwrite(f"runs/s36/trace/{tag}_{idx}_{stage['n']:02d}_{name}.png", cv2.cvtColor(np.hstack([img1, img2]), cv2.COLOR_RGB2BGR))
            stage["n"] += 1
        def traced(q, *a, **k):
            r = orig(q, *a, **k); snap("move"); return r
        snap("lifted")
        robot._move = traced
        robot.before_lowering = lambda: snap("before_lowering")
        placed = robot.place("scarf")
        snap("final")
        o = tw.judge(robot.last_lifted, "scarf")
        print("verdict", o.success, o.inside_fraction, o.reason)
    json.dump(out, open(f"runs/s36/trace/{tag}_{idx}.json", "w"))

if __name__ == "__main__":
    tag = sys.argv[1]; sets = sys.argv[3:]
    for i in map(int, sys.argv[2].split(",")):
        main(i, sets, tag)
