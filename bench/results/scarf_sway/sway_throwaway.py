"""Throwaway: the held scarf's sway along the row (cloth mean minus TCP, tub-local y) every 10 steps of the placement."""
import sys, json, os
import numpy as np
from graspall.config import load_config
from sim.config import TrialConfig, validate_trials
from bench.one_garment import one_garment_scene, pick_along
from sim.scenes import to_local_xy

def main(idx, tag, sets):
    cfg = validate_trials(load_config(TrialConfig, "configs/sim_trials.yaml", sets))
    out = []
    with one_garment_scene(cfg, 70707, idx, "scarf") as (tw, robot, obs):
        print(pick_along(cfg, tw, robot, 0.03))
        g = tw.garment(robot.last_lifted); b = tw.basket("scarf")
        orig = tw.step; n = {"i": 0, "stage": "lift"}
        def step(moving=None):
            orig(moving); n["i"] += 1
            if n["i"] % 10 == 0:
                v = g.vertices(tw.client); tcp = tw.arm.tcp_world()[:3, 3]
                lv = to_local_xy(v, b.centre[:2], b.yaw); lt = to_local_xy(tcp[None], b.centre[:2], b.yaw)[0]
                out.append([n["i"], n["stage"], round(float(lt[1]), 3), round(float(lv[:, 1].mean() - lt[1]), 3),
                            round(float(lv[:, 0].mean() - lt[0]), 3), round(float(v[:, 2].min() - b.centre[2]), 3)])
        tw.step = step
        orm, orr = robot._move, robot._rail
        def mv(q, *a, **k):
            r = orm(q, *a, **k); n["stage"] = "after_move"; return r
        def rl(s):
            n["stage"] = "rail"; r = orr(s); n["stage"] = "swing"; return r
        robot._move, robot._rail = mv, rl
        robot.before_lowering = lambda: n.__setitem__("stage", "lowering")
        robot.place("scarf")
        o = tw.judge(robot.last_lifted, "scarf")
        print("verdict", o.success, o.inside_fraction)
    json.dump(out, open(f"runs/s38/trace/sway_{tag}_{idx}.json", "w"))
    for r in out[::2]: print(r)

if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2], sys.argv[3:])
