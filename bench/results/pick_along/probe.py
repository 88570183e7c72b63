"""A probe kept beside its results (not part of the package): does a long garment land when picked near its end
rather than its middle?

    python bench/results/pick_along/probe.py CATEGORY SCENES SEED

One-garment trial scenes (``bench.one_garment``, stream (SEED, i)); each scene is made twice, the garment picked
at its top-layer vertex 5% and 50% of the way along its long axis (the principal axis of its vertices seen from
above), carried to its own tub by the cell and judged as the trials judge. Writes CATEGORY_SEED.json here.
"""
import sys, json
import numpy as np
sys.path.insert(0, ".")
from pathlib import Path
from graspall.config import load_config
from sim.config import TrialConfig
from bench.one_garment import one_garment_scene

cat, n, seed = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
cfg = load_config(TrialConfig, "configs/sim_trials.yaml")
out = []
for i in range(n):
    for frac in (0.05, 0.5):
        try:
            with one_garment_scene(cfg, seed, i, cat) as (tw, robot, obs):
                g = tw.state.garments[0]
                v = g.vertices(tw.client)
                c = v[:, :2].mean(0); w, V = np.linalg.eigh(np.cov((v[:, :2] - c).T)); ax = V[:, -1]
                s = (v[:, :2] - c) @ ax
                target = s.min() + frac * (s.max() - s.min())
                near = np.argsort(np.abs(s - target))[:8]
                k = near[np.argmax(v[near, 2])]  # the top layer there
                point = np.asarray(tw.arm.to_cell(v[k][None]))[0]
                pick = robot.pick(point, cfg.protocol.approach_height_m)
                if not pick.holding:
                    out.append({"i": i, "frac": frac, "result": pick.reason or "nothing held"}); continue
                robot.place(cat)
                o = tw.judge(robot.last_lifted, cat)
                out.append({"i": i, "frac": frac, "inside": round(o.inside_fraction, 3), "success": o.success,
                            "length_m": round(float(s.max() - s.min()), 3), "reason": o.reason})
        except Exception as e:
            out.append({"i": i, "frac": frac, "result": f"error {type(e).__name__}: {e}"})
        print(out[-1], flush=True)
json.dump(out, open(Path(__file__).parent / f"{cat}_{seed}.json", "w"), indent=0)
