"""The trial protocol: one typed, validated definition that run_sim, run_real, the sim twin and the benchmark share.

The paper's protocol (Experimental Setup, "Metrics"): every garment category has its own
basket; an attempt succeeds when the garment of the target category is placed in its
category's basket; 15 attempts per luminance bin (0-40, 40-80, 80-120), 3 rounds. The
loop's own settings (grasp strategy, candidate count, approach height, the exclusion
around a failed point, the clearance from other garments and from a garment's ends, the radius
the basket is voted over, the closer look, the segmenter's test-time turns, the look after the
lift and what it does with two garments) are part of it, so a trial run over the bridge is the same trial as one in the simulator: the sim twin sends this
object whole and the client rebuilds it with ``protocol_from_dict``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from graspall.config import from_dict, require

from graspall.grasp import STRATEGIES  # the paper's search and its geometric-centre baseline


@dataclass
class TrialProtocol:
    bins: list[list[float]] = field(default_factory=lambda: [[0.0, 40.0], [40.0, 80.0], [80.0, 120.0]])  # luminance
    trials: int = 15  # grasp attempts per luminance bin and round (the paper's 15)
    rounds: int = 3
    attempts_per_scene: int = 2  # a scene is re-observed and grasped until empty or this many attempts
    strategy: str = "depth-optimal"
    k: int = 50  # candidate pixels of the depth-optimal search
    approach_height_m: float = 0.12  # pre-grasp hover above the grasp point
    retry_exclusion_m: float = 0.05  # a failed pick's surroundings are not chosen again in that scene
    clearance_m: float = 0.04  # depth-optimal candidates this far from other garments (ours; 0 = the paper's)
    # Depth-optimal candidates keep off this share of the class region's length at each end (ours; 0 = the
    # paper's search): a long garment held near an end hangs at nearly full length over its tub's wall.
    end_share: float = 0.0
    # The garment on top first (ours; 0 = the paper's largest class): both strategies pass over a class that
    # another garment lies on (along their shared border the other is nearer the camera by more than this),
    # while one that nothing lies on is in view: lifting the one underneath carries the other along.
    on_top_margin_m: float = 0.0
    # The garment on top first, by outline (ours; 0 = off): both strategies pass over a class that rings
    # another class's visible outline on at least this share of the pixels around it (a sock lying on a skirt
    # shows as an island in it), while one that rings nothing is in view.
    on_top_enclosed_share: float = 0.0
    # The basket: the majority class of the garment under the grasp pixel, over its pixels within this
    # radius of it (ours; the paper takes the largest class in the frame). 0 = the whole connected region.
    decision_radius_m: float = 0.06
    # The closer look (ours): the class is voted on a second segmentation of a square this many metres
    # wide around the grasp point, the garment seen larger. 0 = off (vote on the first look).
    closer_look_m: float = 0.0
    # Test-time augmentation (ours): a learned segmenter averages its class probabilities over this many
    # of the frame's eight right-angle turns and mirrors (1 = the frame as it is; the oracle has none).
    segmentation_turns: int = 8
    # The look after the lift (ours): once the pick holds cloth the loop looks again; the cloth the lift took
    # is where the frame changed (garment pixels now more than ``lift_look_rise_m`` nearer the camera, named
    # by the new look, and garment pixels it uncovered, named by the first). Where at least this share of
    # them (and ``lift_look_min_px`` pixels) names one class other than the planned basket's, the pinch took a
    # neighbour and the garment goes to that class's basket. 0 = off (no second look).
    lift_look_share: float = 0.85
    lift_look_rise_m: float = 0.03
    lift_look_min_px: int = 20
    # Two garments up (ours): where the look after the lift sees a second class of at least this share of the
    # lifted cloth (cloth lying on the pinched garment comes up with it), the robot sets what it holds down where
    # it lay and the attempt picks once more, going for the garment that came along (the others passed over).
    # 0 = off (the pair is placed together, by the held garment's class).
    set_down_share: float = 0.0


def validate_protocol(p: TrialProtocol, where: str = "protocol") -> TrialProtocol:
    """Raise ``ConfigError`` naming the first impossible value; return ``p`` unchanged otherwise."""
    require(p.trials > 0, f"{where}.trials", f"must be a positive count, got {p.trials}")
    require(p.rounds > 0, f"{where}.rounds", f"must be a positive count, got {p.rounds}")
    require(p.attempts_per_scene > 0, f"{where}.attempts_per_scene", f"must be a positive count, got {p.attempts_per_scene}")
    require(p.k > 0, f"{where}.k", f"must be a positive count of candidate pixels, got {p.k}")
    require(p.strategy in STRATEGIES, f"{where}.strategy", f"unknown strategy '{p.strategy}'; allowed: {list(STRATEGIES)}")
    require(len(p.bins) > 0 and all(len(x) == 2 and 0 <= x[0] < x[1] <= 256 for x in p.bins), f"{where}.bins",
            f"must be [low, high] luminance pairs within 0-256, got {p.bins}")
    require(all(a[1] <= b[0] for a, b in zip(p.bins, p.bins[1:])), f"{where}.bins",
            f"must be in rising order without overlap, got {p.bins}")
    require(0.02 <= p.approach_height_m <= 0.3, f"{where}.approach_height_m",
            f"must be in [0.02, 0.3] m, got {p.approach_height_m}")
    require(0 <= p.retry_exclusion_m <= 0.3, f"{where}.retry_exclusion_m", f"must be in [0, 0.3] m, got {p.retry_exclusion_m}")
    require(0 <= p.clearance_m <= 0.15, f"{where}.clearance_m", f"must be in [0, 0.15] m, got {p.clearance_m}")
    require(0 <= p.end_share <= 0.4, f"{where}.end_share",
            f"must be in [0, 0.4] of the region's length at each end (0 = the paper's search), got {p.end_share}")
    require(0 <= p.on_top_margin_m <= 0.05, f"{where}.on_top_margin_m",
            f"must be in [0, 0.05] m (0 = the paper's largest class), got {p.on_top_margin_m}")
    require(p.on_top_enclosed_share == 0 or 0.5 <= p.on_top_enclosed_share <= 1.0, f"{where}.on_top_enclosed_share",
            f"must be 0 (off) or in [0.5, 1] (most of the outline around the garment on top), got {p.on_top_enclosed_share}")
    require(0 <= p.decision_radius_m <= 1.0, f"{where}.decision_radius_m",
            f"must be in [0, 1] m (0 = the whole garment region), got {p.decision_radius_m}")
    require(p.closer_look_m == 0 or 0.1 <= p.closer_look_m <= 3.0, f"{where}.closer_look_m",
            f"must be 0 (off) or in [0.1, 3] m, got {p.closer_look_m}")
    require(1 <= p.segmentation_turns <= 8, f"{where}.segmentation_turns",
            f"must be from 1 (the frame as it is) to 8 (every right-angle turn and mirror), got {p.segmentation_turns}")
    require(p.lift_look_share == 0 or 0.5 < p.lift_look_share <= 1.0, f"{where}.lift_look_share",
            f"must be 0 (off) or in (0.5, 1] (a majority of the lifted cloth's pixels), got {p.lift_look_share}")
    require(0.005 <= p.lift_look_rise_m <= 0.3, f"{where}.lift_look_rise_m",
            f"must be in [0.005, 0.3] m, got {p.lift_look_rise_m}")
    require(p.set_down_share == 0 or (0 < p.set_down_share <= 0.5 and p.lift_look_share > 0), f"{where}.set_down_share",
            f"must be 0 (off) or in (0, 0.5] (a minority of the lifted cloth's pixels) with the look after the lift "
            f"on (lift_look_share > 0), got {p.set_down_share}")
    require(p.lift_look_min_px >= 1, f"{where}.lift_look_min_px", f"must be a positive pixel count, got {p.lift_look_min_px}")
    return p


def protocol_from_dict(data: dict, where: str = "protocol") -> TrialProtocol:
    """A validated protocol from its plain form (a config section, or the sim twin's message)."""
    return validate_protocol(from_dict(TrialProtocol, data, where), where)


def bin_of(lum: float, bins: list[list[float]]) -> int | None:
    """Index of the luminance bin holding ``lum``, or None outside every bin."""
    for i, (lo, hi) in enumerate(bins):
        if lo <= lum < hi:
            return i
    return None


def bin_label(bins: list[list[float]], index: int) -> str:
    return f"{bins[index][0]:g}-{bins[index][1]:g}"
