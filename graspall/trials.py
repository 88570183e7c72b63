"""Trial bookkeeping shared by ``run_sim.py`` and ``run_real.py``: attempt rows, the summary, the outputs.

A trial run is a list of rows, one per grasp attempt, whatever world produced them; the
summary (success per luminance bin with its spread over rounds, per category, failure
reasons) and the files written (summary.json, attempts.csv, success_vs_luminance.png,
and with ``--record`` each attempt's frames) are the same for sim and for the real cell,
so the two can be compared line by line.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from graspall.dataset import atomic_write_bytes, atomic_write_json
from graspall.imaging import depth_to_mm
from graspall.loop import Attempt
from graspall.protocol import bin_label


def attempt_row(rnd: int, index: int, scene: int, scene_type: str, bin_name: str, a: Attempt, outcome: dict) -> dict:
    """One attempt as a row; ``outcome`` holds success, reason, lifted (category or None), inside_fraction,
    and where the world knows it, target (the true category under the chosen pixel) and part (the bin the
    scene was lit for: rows are numbered within their (round, part))."""
    return {"round": rnd, "part": outcome.get("part"), "attempt": index, "scene": scene, "scene_type": scene_type,
            "luminance": round(a.luminance, 2), "bin": bin_name, "predicted": a.basket, "renamed_from": a.renamed_from,
            "lifted_seen": a.lifted_seen, "set_down_from": a.set_down_from, "set_down_seen": a.set_down_seen,
            "lifted": outcome["lifted"], "target": outcome.get("target"), "success": bool(outcome["success"]),
            "reason": a.reason if not a.holding else (outcome["reason"] or a.reason),
            "inside_fraction": round(float(outcome["inside_fraction"]), 3), "pixel": a.pixel,
            "point_base": None if a.point_base is None else [round(x, 4) for x in a.point_base],
            "seconds": {k: round(v, 3) for k, v in a.seconds.items()},
            "carried_along": outcome.get("carried_along")}  # None where the world cannot tell (a real cell)


def carried_label(c: dict) -> str:
    """One garment carried along (``Outcome.carried``), in words: 'skirt into the scarf basket', 'tie onto the floor'."""
    if c["basket"] is None:
        return f"{c['garment']} onto the floor"
    return f"{c['garment']} {'into' if c['landed'] else 'partly into'} the {c['basket']} basket"


def missorted(c: dict) -> bool:
    """Is a garment carried along anywhere but in its own basket?"""
    return not (c["basket"] == c["garment"] and c["landed"])


def carried_along(rows: list[dict]) -> dict | None:
    """The garments attempts moved off the furniture besides the one they pinched (None where no row knows).

    ``sorted_successes``: the attempts that succeed by the paper's protocol and left nothing else
    anywhere but in its own basket, the stricter figure for a sorting cell.
    """
    known = [x for x in rows if x.get("carried_along") is not None]
    if not known:
        return None
    moved = [c for x in known for c in x["carried_along"]]
    sorted_ok = sum(x["success"] and not any(missorted(c) for c in x["carried_along"]) for x in known)
    return {"attempts_known": len(known), "attempts_carrying": sum(bool(x["carried_along"]) for x in known),
            "garments": len(moved), "into_their_own_basket": sum(not missorted(c) for c in moved),
            "into_another_basket": sum(missorted(c) and c["basket"] is not None for c in moved),
            "onto_the_floor": sum(c["basket"] is None for c in moved),
            "sorted_successes": int(sorted_ok), "sorted_success_ci95": wilson_interval(int(sorted_ok), len(known))}


def record_name(row: dict) -> str:
    """The file stem of an attempt's record: round, part (parts of one round number their attempts apart), attempt."""
    part = f"_{row['part']}" if row.get("part") else ""
    return f"r{row['round']}{part}_a{row['attempt']:04d}"


def record_attempt(dirpath: Path, row: dict, attempt: Attempt, truth: np.ndarray | None = None,
                   tcp_path: list[list[float]] | None = None) -> None:
    """Save what the loop saw and did in one attempt: frame, depth, mask (and the true one, where the world
    knows it), chosen pixel, the camera, the pick's joint (and TCP) path, outcome."""
    name = record_name(row)
    obs = attempt.observation
    img = obs.rgb.copy()
    if attempt.pixel:
        cv2.drawMarker(img, attempt.pixel, (255, 0, 0), cv2.MARKER_CROSS, 12, 2)
    images = [("rgb", cv2.cvtColor(obs.rgb, cv2.COLOR_RGB2BGR)), ("grasp", cv2.cvtColor(img, cv2.COLOR_RGB2BGR)),
              ("depth", depth_to_mm(obs.depth)), ("mask", attempt.mask)]
    if truth is not None:
        images.append(("truth", truth))
    for suffix, image in images:
        atomic_write_bytes(dirpath / f"{name}_{suffix}.png", cv2.imencode(".png", image)[1].tobytes())
    view = {"intrinsics": obs.intrinsics.tolist(), "T_base_cam": obs.T_base_cam.tolist(),
            "joint_path": [[round(x, 5) for x in q] for q in attempt.joint_path],
            "tcp_path": None if tcp_path is None else [[round(x, 4) for x in p] for p in tcp_path]}
    atomic_write_json(dirpath / f"{name}.json", {**row, **view})


def wilson_interval(successes: int, n: int, z: float = 1.96) -> list[float] | None:
    """Wilson's 95% interval of a success proportion (sound at the few dozen attempts a bin has); None at n = 0."""
    if n == 0:
        return None
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [round(float(centre - half), 4), round(float(centre + half), 4)]


def category_decision(rows: list[dict], bins: list[list[float]]) -> dict:
    """Per bin (and "all"): how often the basket the loop planned is the true category under its grasp pixel,
    over the attempts where the world knows that category (the simulator; a real cell's rows lack it)."""
    out = {}
    for b in [bin_label(bins, i) for i in range(len(bins))] + ["all"]:
        looks = [x for x in rows if x.get("target") and x["predicted"] and (b == "all" or x["bin"] == b)]
        planned = [x.get("renamed_from") or x["predicted"] for x in looks]  # before the look after the lift
        out[b] = {"looks": len(looks), "correct": sum(p == x["target"] for p, x in zip(planned, looks))}
    return out


def summarise(rows: list[dict], bins: list[list[float]], rounds: int) -> dict:
    per_bin = {}
    for b in [bin_label(bins, i) for i in range(len(bins))]:
        rates = []
        for rnd in range(rounds):
            r = [x["success"] for x in rows if x["bin"] == b and x["round"] == rnd]
            if r:
                rates.append(float(np.mean(r)))
        n = [x for x in rows if x["bin"] == b]
        won = int(sum(x["success"] for x in n))
        per_bin[b] = {"attempts": len(n), "successes": won, "success_ci95": wilson_interval(won, len(n)),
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
            key = "a cloth blew up in the simulation" if key.endswith(" cloth blew up in the simulation") else key
            if " was put in the " in key:  # the right garment under the wrong name, or a neighbour lifted
                key = ("the grasped garment was named wrongly (wrong basket)" if x.get("target") and x["lifted"] == x["target"]
                       else "the pinch lifted another garment (wrong basket)")
            reasons[key] = reasons.get(key, 0) + 1
    # The pinch took another garment than the one under the grasp pixel (the look after the lift may have renamed
    # its basket, and the attempt then succeeds); renamed: the attempts whose basket that look changed.
    other = [x for x in rows if x.get("lifted") and x.get("target") and x["lifted"] != x["target"]]
    renamed = [x for x in rows if x.get("renamed_from")]
    set_down = [x for x in rows if x.get("set_down_from")]  # two garments came up: set down, picked again
    lift_look = {"lifts_of_another_garment": len(other), "of_them_placed_right": sum(x["success"] for x in other),
                 "renamed": len(renamed), "renamed_to_the_lifted_garment": sum(x["predicted"] == x["lifted"] for x in renamed),
                 "set_down": len(set_down), "of_them_successes": sum(x["success"] for x in set_down)}
    secs = [sum(x["seconds"].values()) for x in rows]
    wins = int(sum(x["success"] for x in rows))
    # six digits: a share kept to four and printed to one decimal rounds twice (92/135 would print 68.2, not 68.1)
    return {"attempts": len(rows), "success_rate": round(float(np.mean([x["success"] for x in rows])), 6) if rows else None,
            "success_ci95": wilson_interval(wins, len(rows)),
            "per_bin": per_bin, "per_category": per_category, "failure_reasons": reasons,
            "category_decision": category_decision(rows, bins), "lift_look": lift_look,
            "carried_along": carried_along(rows),
            "seconds_per_attempt_median": round(float(np.median(secs)), 3) if secs else None}


def write_outputs(out: Path, rows: list[dict], summary: dict, bins: list[list[float]], label: str,
                  meta: dict) -> None:
    """summary.json (``meta`` + summary), attempts.csv and the success-against-luminance plot."""
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "summary.json", {**meta, **summary})
    fields = ["round", "part", "attempt", "scene", "scene_type", "luminance", "bin", "predicted", "target", "lifted", "success",
              "inside_fraction", "reason", "renamed_from", "lifted_seen", "set_down_from", "carried_along"]

    def cell(x: dict, f: str) -> str:
        if f == "carried_along" and x.get(f) is not None:
            return _csv("; ".join(carried_label(c) for c in x[f]))
        if f == "lifted_seen" and x.get(f):
            return _csv(" ".join(f"{k}:{n}" for k, n in x[f].items()))
        return _csv(x.get(f))
    lines = [",".join(fields)] + [",".join(cell(x, f) for f in fields) for x in rows]
    atomic_write_bytes(out / "attempts.csv", ("\n".join(lines) + "\n").encode())
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5, 3.4))
    centres = [0.5 * (lo + hi) for lo, hi in bins]
    means = [summary["per_bin"][b]["success_rate_mean"] for b in summary["per_bin"]]
    stds = [summary["per_bin"][b]["success_rate_std"] for b in summary["per_bin"]]
    ax.errorbar(centres, [m if m is not None else np.nan for m in means],
                yerr=[s if s is not None else 0 for s in stds], marker="o", capsize=4, label=label)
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
    print(f"\n{'luminance':>10} | {'successes/attempts':>18} | {'success (mean +- std over rounds)':>34}")
    for b, r in summary["per_bin"].items():
        m, s = r["success_rate_mean"], r["success_rate_std"]
        print(f"{b:>10} | {r['successes']:>8}/{r['attempts']:<9} | "
              f"{'-' if m is None else f'{100 * m:5.1f}% +- {100 * s:4.1f}':>34}")
    n = summary["attempts"]
    wins = sum(r["successes"] for r in summary["per_bin"].values())
    rate = summary["success_rate"]
    print(f"{'all':>10} | {wins:>8}/{n:<9} | {'-' if rate is None else f'{100 * rate:5.1f}%':>34}")
    ci = summary.get("success_ci95")
    if ci:
        print(f"95% interval of the overall success (Wilson): {100 * ci[0]:.1f}-{100 * ci[1]:.1f}%")
    print("\nper category: " + ", ".join(f"{c} {v['successes']}/{v['attempts']}" for c, v in summary["per_category"].items()))
    decision = summary.get("category_decision", {})
    if decision.get("all", {}).get("looks"):
        print("basket = category under the grasp point: " + ", ".join(
            f"{b} {v['correct']}/{v['looks']}" for b, v in decision.items()))
    look = summary.get("lift_look")
    if look:
        print(f"the pinch took another garment than the one under the point: {look['lifts_of_another_garment']} "
              f"({look['of_them_placed_right']} placed right); the look after the lift renamed {look['renamed']} "
              f"({look['renamed_to_the_lifted_garment']} to the garment lifted)")
        if look.get("set_down"):
            print(f"two garments came up, set down and picked again: {look['set_down']} attempts "
                  f"({look['of_them_successes']} succeeded)")
    carried = summary.get("carried_along")
    if carried:
        print(f"other garments carried off the furniture: {carried['garments']} in {carried['attempts_carrying']} attempts "
              f"({carried['into_their_own_basket']} into their own basket, {carried['into_another_basket']} into another, "
              f"{carried['onto_the_floor']} onto the floor); successes that left nothing else astray: "
              f"{carried['sorted_successes']}/{carried['attempts_known']}")
    print("failures: " + (", ".join(f"{k} {v}" for k, v in summary["failure_reasons"].items()) or "none"))
    print(f"median wall time per attempt: {summary['seconds_per_attempt_median']} s")
