"""Throwaway record: how many training steps the committed learning curves say GraspALL would need for issue 13's
75 mIoU, by two curves fitted to the final validation mIoU of each schedule (bench/results/learning_curves.json:
width 16, 1500 / 2400 / 6000 / 12000 steps, each a full run to its own end)."""
import json
import numpy as np
from scipy.optimize import curve_fit

runs = json.load(open("bench/results/learning_curves.json"))["runs"]
points = sorted((r["last_step"], r["val_miou"][-1], r["seconds_per_step"]) for name, r in runs.items()
                if name.startswith("width 16"))
steps = np.array([p[0] for p in points], float)
miou = np.array([p[1] for p in points])


def saturating(s, a, b, c):  # a - b (s / 1000)^-c: a ceiling the schedule approaches
    return a - b * (s / 1000.0) ** (-c)


def logarithmic(s, a, b):  # a + b ln s: no ceiling
    return a + b * np.log(s)


(a, b, c), _ = curve_fit(saturating, steps, miou, p0=[60, 40, 0.5], maxfev=20000)
(la, lb), _ = curve_fit(logarithmic, steps, miou)
seconds_per_step = points[-1][2]
out = {
    "points": [{"steps": int(s), "val_miou": m} for s, m in zip(steps, miou)],
    "saturating": {"ceiling_val_miou": round(a, 1), "b": round(b, 2), "c": round(c, 3),
                   "residuals": [round(float(r), 2) for r in miou - saturating(steps, a, b, c)],
                   "at_24000": round(float(saturating(24000, a, b, c)), 1),
                   "at_96000": round(float(saturating(96000, a, b, c)), 1)},
    "logarithmic": {"a": round(la, 2), "b_per_ln_step": round(lb, 2),
                    "residuals": [round(float(r), 2) for r in miou - logarithmic(steps, la, lb)],
                    "at_24000": round(float(logarithmic(24000, la, lb)), 1),
                    "steps_for_75": int(np.exp((75 - la) / lb))},
    "seconds_per_step_12000_run": seconds_per_step,
}
out["logarithmic"]["hours_here_for_75"] = round(out["logarithmic"]["steps_for_75"] * seconds_per_step / 3600, 1)
print(json.dumps(out, indent=1))
json.dump(out, open("bench/results/schedule_extrapolation/fit.json", "w"), indent=1)
