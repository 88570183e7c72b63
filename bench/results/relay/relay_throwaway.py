"""Throwaway feasibility: does re-laying a picked garment (set down in place, or dragged away from its middle
then set down) show more of it and let the shipped model name it better? One-garment trial scenes."""
import sys, json, numpy as np
from bench.one_garment import one_garment_scene, oracle_pick
from graspall.config import load_config
from graspall.loop import GraspLoop, base_points
from graspall.segmenter import ModelSegmenter
from sim.config import TrialConfig, validate_trials
from sim.backend import plan_pick
from graspall.hal import carriage_for

def view(tw, robot, obs, model, names):
    _, g = GraspLoop(robot, model, names, tw.cfg.protocol).plan(obs)
    named = names[g.class_id - 1] if g is not None and g.class_id else None
    _, oracle = robot._scene_view
    garm = tw.state.garments[0]
    px = oracle == garm.category_id
    d = obs.depth[px & (obs.depth > 0)]
    if not px.any() or d.size == 0:
        return named, 0.0
    K = obs.intrinsics; z = float(np.median(d))
    flat = garm.sample.mesh.area * (K[0, 0] / z) * (K[1, 1] / z)
    return named, float(px.sum() / flat)

def run(seed, index, category, variant, drag_m=float(__import__('os').environ.get('DRAG_M', '0.15'))):
    import torch; torch.set_num_threads(1)
    cfg = validate_trials(load_config(TrialConfig, "configs/sim_trials.yaml"))
    names = list(cfg.world.scene.categories)
    model = ModelSegmenter("checkpoints/graspall.pt", class_names=names)
    with one_garment_scene(cfg, seed, index, category) as (tw, robot, obs):
        before = view(tw, robot, obs, model, names)
        why = oracle_pick(cfg, robot, obs)
        if why:
            return {"index": index, "category": category, "variant": variant, "before": before, "why": why}
        if variant in ("drag", "lay"):
            arm = tw.arm
            v = tw.state.garments[0].vertices(tw.client)
            centre = arm.to_cell(v.mean(axis=0))
            tcp = arm.to_cell(arm.tcp_world()[:3, 3])
            d = (tcp - centre)[:2]; d = d / max(np.linalg.norm(d), 1e-9)
            target = np.array([*(tcp[:2] + drag_m * d), centre[2]])
            lo, hi = robot.workspace
            target[:2] = np.clip(target[:2], lo[:2] + 0.02, hi[:2] - 0.02)
            s, local = carriage_for(target, arm.rail_travel)
            plan = plan_pick(local, cfg.protocol.approach_height_m, cfg.arm, arm.q)
            if isinstance(plan, str):
                return {"index": index, "category": category, "variant": variant, "before": before, "why": plan}
            above, down, lift = plan
            if variant == "lay":  # lower where it was picked, then drag it low to the target and let go
                robot._move(robot._last_pick[1], cfg.arm.lower_speed_scale)
                robot._rail(s)
                robot._move(down, cfg.arm.lower_speed_scale)
                released = arm.pinch.main_body()
                arm.open_gripper(robot._step)
                robot._timed_settle(cfg.settle_after_place_s, moving=released)
                tw.wake_all()
                robot._move(above)
            else:
                robot._rail(s)
                robot._move(lift)
                robot._last_pick = (above, down)
        if variant != "lay":
            robot.set_down()
        robot.home()
        obs2 = robot.observe()
        after = view(tw, robot, obs2, model, names)
        return {"index": index, "category": category, "variant": variant, "before": before, "after": after}

if __name__ == "__main__":
    from graspall.parallel import run_jobs
    seed, per = int(sys.argv[1]), int(sys.argv[2]); variants = sys.argv[3].split(",")
    cats = ["top","trousers","skirt","scarf","tie","brief","sock","glove","hat"]
    jobs = [(seed, i, cats[i % 9], v) for i in range(per * 9) for v in variants]
    import multiprocessing as mp
    with mp.get_context("spawn").Pool(int(sys.argv[4])) as pool:
        rows = pool.starmap(run, jobs)
    json.dump(rows, open(sys.argv[5], "w"), indent=1)
    for v in variants:
        r = [x for x in rows if x["variant"] == v and "after" in x]
        b = sum(x["before"][0] == x["category"] for x in r); a = sum(x["after"][0] == x["category"] for x in r)
        sb = np.mean([x["before"][1] for x in r]); sa = np.mean([x["after"][1] for x in r])
        print(v, len(r), "named before", b, "after", a, "share before %.2f after %.2f" % (sb, sa))
