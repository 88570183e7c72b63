"""How often each basket rule names the garment under the grasp point, per luminance bin, on a dataset's frames.

``python -m bench.category_decision [--checkpoint CKPT] [--data data/cell_val]`` runs the model on every
frame, takes the depth-optimal grasp pixel the loop would (``graspall.grasp.plan_grasp``: candidates,
clearance and all; the whole frame, as the dataset has no served region), and scores each rule
against the true category under that pixel: the paper's largest class, ``instance_class`` at several
radii (0: the whole connected garment region), the closer look at several window sides, and with
``--namer`` the garment namer alone and its probabilities averaged with the segmentation's vote shares. Frames
whose pixel lies on background in truth are left out (no rule can be right there). Run on the
validation set, it is where ``protocol.decision_radius_m``, ``protocol.closer_look_m`` and
``protocol.segmentation_turns`` (``--turns``) and whether the loop uses the namer are chosen.
``--average CKPT`` (repeatable) also scores the vote, at the same pixel, on the mask of the class
probabilities of the checkpoint and these models averaged (an ensemble). The loop's own rule is
also scored by how much of the grasped garment the camera sees (``shown_share``: folded or
covered garments show part of their outline); saves bench/results/category_decision.json.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np

from bench.report import report
from graspall import DEFAULT_CHECKPOINT
from graspall.config import ConfigError, count_arg
from graspall.dataset import DatasetError, MiggDataset, check_writable
from graspall.grasp import Window, instance_class, instance_votes, plan_grasp
from graspall.imaging import class_map
from graspall.namer import Namer
from graspall.hal import Observation
from graspall.protocol import TrialProtocol, bin_label, bin_of, validate_protocol
from graspall.segmenter import ModelSegmenter
from graspall.trials import wilson_interval

RADII_M = (0.0, 0.03, 0.06, 0.1, 0.15)
SHOWN_BANDS = ((0.0, 0.5), (0.5, 0.7), (0.7, 0.85), (0.85, float("inf")))  # shares of a garment's flat area seen
LOOKS_M = (0.4, 0.55, 0.7)  # closer-look window sides tried (at the default radius)


def shown_share(group, instance_id: int, K: np.ndarray) -> float | None:
    """The share of a garment's flat area the frame shows: its visible pixels over the pixels its cloth would
    cover laid flat and facing the camera at its median depth (folds and garments on top lower it; wrinkles
    and tilt lower it a little too). None for a garment the scene's record does not list."""
    garment = next((g for g in group.meta["garments"] if g["instance_id"] == instance_id), None)
    pixels = group.instance == instance_id
    ranged = pixels & (group.depth > 0)
    if garment is None or not ranged.any():
        return None
    depth = float(np.median(group.depth[ranged]))
    flat_px = garment["area_m2"] * (float(K[0, 0]) / depth) * (float(K[1, 1]) / depth)
    return float(pixels.sum()) / flat_px


def loop_rule(protocol: TrialProtocol) -> str:
    """The name of the rule the grasp loop uses: the grasped garment's vote within the protocol's radius."""
    return f"instance, {protocol.decision_radius_m:g} m"


def _band(share: float) -> str:
    lo, hi = next(b for b in SHOWN_BANDS if b[0] <= share < b[1])
    return f"{lo:g}-{hi:g}" if hi != float("inf") else f">= {lo:g}"


def decisions(pred: np.ndarray, depth: np.ndarray, K: np.ndarray, protocol: TrialProtocol,
              look: Callable[[Window], np.ndarray],
              namer: Callable[[np.ndarray, int, int], np.ndarray | None] | None = None,
              to_loop: np.ndarray | None = None,
              looks_m: tuple[float, ...] = LOOKS_M,
              averaged: list[np.ndarray] | None = None) -> tuple[tuple[int, int], dict] | None:
    """The loop's grasp pixel on one predicted mask and each rule's class there; None when nothing is seen.
    ``namer`` gives the namer's probabilities over its categories at a pixel, ``to_loop`` their loop ids;
    ``averaged`` holds several models' class probability maps (loop ids) for the ensemble's vote."""
    def plan(radius_m: float, look_m: float = 0.0):
        return plan_grasp(pred, pred, depth, float(K[0, 0]), protocol.strategy, protocol.k, protocol.clearance_m,
                          radius_m, look_m, look)
    g = plan(protocol.decision_radius_m)
    if g is None:
        return None
    rules = {"largest class": g.region_class_id}
    rules.update({f"instance, {r:g} m": plan(r).class_id for r in RADII_M})
    rules.setdefault(loop_rule(protocol), g.class_id)
    rules.update({f"closer look {s:g} m, instance {protocol.decision_radius_m:g} m":
                  plan(protocol.decision_radius_m, s).class_id for s in looks_m})
    d = float(depth[g.v, g.u])
    radius_px = protocol.decision_radius_m * float(K[0, 0]) / d if d > 0 else 0.0  # as plan_grasp turns it
    if averaged:
        c = averaged_vote(averaged, g.u, g.v, radius_px)
        rules[f"averaged with {len(averaged) - 1} more"] = g.class_id if c is None else c
    if namer is not None:
        probs = namer(pred, g.u, g.v)
        if probs is not None:
            rules["namer"] = int(to_loop[int(np.argmax(probs))])
            votes = instance_votes(pred, g.u, g.v, radius_px)
            votes = np.pad(votes, (0, max(0, int(to_loop.max()) + 1 - len(votes))))
            shares = votes[to_loop] / max(votes.sum(), 1)  # the vote's share per namer category
            rules["namer and vote, averaged"] = int(to_loop[int(np.argmax(probs + shares))])
        else:
            rules["namer"] = rules["namer and vote, averaged"] = g.class_id
    return (g.u, g.v), rules


def averaged_vote(probabilities: list[np.ndarray], u: int, v: int, radius_px: float) -> int | None:
    """The garment vote at (u, v) (``instance_class``) on the argmax of class probability maps (C, H, W) averaged
    over models; None off garments."""
    averaged = class_map(np.mean(probabilities, axis=0))
    return instance_class(averaged, u, v, radius_px)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.category_decision", description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default=DEFAULT_CHECKPOINT)
    ap.add_argument("--data", default="data/cell_val", help="dataset folder (default: the cell's validation set)")
    ap.add_argument("--every", type=int, default=1, help="only every k-th scene of --data, the first kept (e.g. "
                                                          "--data data/cell --every 19: 100 of the training scenes)")
    ap.add_argument("--threads", type=count_arg, default=2)
    ap.add_argument("--turns", type=int, help="test-time turns of the segmentation (default: the protocol's, "
                                               f"{TrialProtocol().segmentation_turns})")
    ap.add_argument("--namer", help="also score the garment namer of this checkpoint (python -m graspall.namer)")
    ap.add_argument("--average", action="append", default=[], metavar="CKPT",
                    help="also score the vote on the mask of this model's class probabilities averaged with the "
                         "checkpoint's (repeatable: an ensemble)")
    ap.add_argument("--no-closer-look", action="store_true", help="leave the closer-look rules out (they segment "
                                                                   "three more windows a frame)")
    ap.add_argument("--out", default="bench/results/category_decision.json")
    args = ap.parse_args(argv)
    try:
        check_writable(Path(args.out).parent, "--out")  # before the looks are scored
    except OSError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    segmenter = ModelSegmenter(args.checkpoint, threads=args.threads)
    namer = Namer(args.namer, class_names=segmenter.categories) if args.namer else None
    others = [ModelSegmenter(c, class_names=segmenter.categories, threads=args.threads) for c in args.average]
    protocol = TrialProtocol() if args.turns is None else replace(TrialProtocol(), segmentation_turns=args.turns)
    try:
        validate_protocol(protocol)
    except ConfigError as exc:
        print(f"error: --turns: {exc}", file=sys.stderr)
        return 2
    try:
        scenes = MiggDataset(args.data, "all", every=args.every)
    except DatasetError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    turns = protocol.segmentation_turns
    labels = [bin_label(protocol.bins, i) for i in range(len(protocol.bins))]
    counts: dict[str, dict[str, list[int]]] = {b: {} for b in labels + ["all"]}
    rule = loop_rule(protocol)
    by_share = {_band(lo): [0, 0] for lo, _ in SHOWN_BANDS}  # the loop's rule: [right, looks] per shown share
    names = ["background"] + segmenter.categories
    confusion: dict[str, dict[str, int]] = {}  # the loop's rule: true category -> decided category -> looks
    for group in scenes.groups():
        K = np.array(group.meta["camera"]["intrinsics"])
        shares = {g["instance_id"]: shown_share(group, g["instance_id"], K) for g in group.meta["garments"]}
        for rgb, lum in zip(group.rgb, group.luminance):
            b = bin_of(lum, protocol.bins)
            # The segmenter reads only the frames; the camera pose does not enter the decision.
            obs = Observation(rgb, group.depth.astype(np.float32), K, np.eye(4), 0.0)
            logits = segmenter.logits(obs, turns=turns)
            pred = segmenter.mask(logits)
            averaged = ([segmenter.loop_probabilities(logits)] + [s.probabilities(obs, turns=turns) for s in others]
                        if others and b is not None else None)
            def name(seen, u, v, obs=obs):
                return namer.probabilities(obs, seen, u, v, turns)
            found = (decisions(pred, group.depth, K, protocol, lambda w, obs=obs: segmenter.segment(obs, w, turns),
                               name if namer else None, namer.to_loop if namer else None,
                               () if args.no_closer_look else LOOKS_M, averaged)
                     if b is not None else None)
            if found is None:
                continue
            (u, v), rules = found
            truth = int(group.semantic[v, u])
            if truth == 0:
                continue
            for name, c in rules.items():
                for key in (labels[b], "all"):
                    right, n = counts[key].get(name, [0, 0])
                    counts[key][name] = [right + int(c == truth), n + 1]
            decided = confusion.setdefault(names[truth], {})
            decided[names[rules[rule]]] = decided.get(names[rules[rule]], 0) + 1
            share = shares.get(int(group.instance[v, u]))
            if share is not None:
                tally = by_share[_band(share)]
                tally[0] += int(rules[rule] == truth)
                tally[1] += 1
    table = {b: {name: {"correct": r, "looks": n, "accuracy": round(r / n, 4) if n else None}
                 for name, (r, n) in rules.items()} for b, rules in counts.items()}
    report({"benchmark": "category_decision", "checkpoint": args.checkpoint, "namer": args.namer,
            "averaged_with": args.average, "data": args.data, "every": args.every, "scenes": len(scenes.scenes),
            "clearance_m": protocol.clearance_m, "k": protocol.k, "segmentation_turns": protocol.segmentation_turns,
            "per_bin": table,
            "loop_rule_by_shown_share": {band: {"correct": r, "looks": n, "accuracy": round(r / n, 4) if n else None,
                                                "accuracy_ci95": wilson_interval(r, n)}
                                         for band, (r, n) in by_share.items()},
            "loop_rule_confusion": {t: dict(sorted(d.items(), key=lambda kv: -kv[1])) for t, d in sorted(confusion.items())}},
           args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
