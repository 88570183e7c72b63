"""Grasp point selection from a semantic mask and depth (paper, "Category-Specific Grasp Point Generation").

``depth_optimal`` is the paper's search: the class with the largest area; the k pixels of
it nearest the camera; of those, the one nearest the centre of the class region's
minimum-area rectangle. ``geometric_centre`` is the baseline it improves on: the centre
of that rectangle itself, wherever it falls (except where a pick of the scene has already
failed). ``clear_of_other_garments`` and ``clear_of_ends`` are ours, options of the depth-optimal
search: candidates kept off neighbours, and off a long garment's ends. ``instance_class`` decides the basket from
the garment under the chosen pixel (ours; the paper uses the largest class), ``plan_grasp``
puts the two together the way the grasp loop does, with an optional closer look (the
segmenter run again on a window around the chosen pixel). ``lifted_votes`` and
``renamed_by_lift`` are the look after the lift: what the pinch really took, from what changed in
the frame. ``deproject`` turns the chosen pixel into a 3-D point in the arm's base frame.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import cv2
import numpy as np

STRATEGIES = ("depth-optimal", "centre")


class NoGraspError(ValueError):
    """The mask holds no garment pixel with valid depth: there is nothing to grasp."""


@dataclass(frozen=True)
class GraspPixel:
    u: int  # column
    v: int  # row
    class_id: int  # the chosen class c*, the region the point was searched in (plan_grasp: the basket's class)
    region_px: int  # |Omega_c*|
    centre: tuple[float, float]  # (u, v) of the minimum-area rectangle's centre
    region_class_id: int | None = None  # plan_grasp: c*, the paper's basket, kept where class_id is the held one


def _largest_class(mask: np.ndarray, depth: np.ndarray, on_top_margin_m: float = 0.0,
                   passed_over: frozenset[int] = frozenset()) -> tuple[int, np.ndarray]:
    """The class with the most pixels of valid depth; with ``on_top_margin_m`` > 0, passing over the classes
    another garment lies on (``covered_classes``), and over ``passed_over``, while any other is there."""
    valid = depth > 0
    avoid = set(passed_over) | (covered_classes(mask, depth, on_top_margin_m) if on_top_margin_m > 0 else set())
    counts = np.bincount(mask[valid & (mask > 0) & (mask != 255)].ravel(), minlength=1)
    counts[0] = 0
    if counts.max() == 0:
        raise NoGraspError("no garment pixel with valid depth in the mask")
    free = counts.copy()
    free[[c for c in avoid if c < len(free)]] = 0
    c = int(np.argmax(free if free.max() > 0 else counts))  # ties go to the lower class id, deterministically
    return c, (mask == c) & valid


ON_TOP_BORDER_PX = 2  # how far either side of a shared border the depths are compared


def covered_classes(mask: np.ndarray, depth: np.ndarray, margin_m: float) -> set[int]:
    """The garment classes another garment lies on, seen from above: along their shared border the other
    class is nearer the camera by more than ``margin_m`` (medians of the border pixels on either side).

    Lifting a garment that something lies on lifts that too (docs/cell.md, "What comes up with the
    held garment"); one that nothing lies on comes up alone.
    """
    valid = depth > 0
    classes = [int(c) for c in np.unique(mask[valid]) if 0 < c < 255]
    kernel = np.ones((2 * ON_TOP_BORDER_PX + 1,) * 2, np.uint8)
    region = {c: (mask == c) & valid for c in classes}
    near = {c: cv2.dilate(region[c].astype(np.uint8), kernel).astype(bool) for c in classes}
    covered = set()
    for a in classes:
        for b in classes:
            a_side, b_side = region[a] & near[b], region[b] & near[a]
            if a != b and a_side.any() and b_side.any() and np.median(depth[a_side]) - np.median(depth[b_side]) > margin_m:
                covered.add(a)
    return covered


ENCLOSED_MIN_PX = 20  # a class seen on fewer pixels is not taken as a garment lying on another


def enclosing_classes(mask: np.ndarray, share: float) -> set[int]:
    """The garment classes another garment lies on, seen as outlines: the other class's visible region (of at
    least ``ENCLOSED_MIN_PX`` pixels) is ringed by this class for at least ``share`` of the pixels just outside
    it. A sock lying on a skirt shows as an island in the skirt; a garment lying under another's edge borders
    it on one side only, and one beside it borders the furniture on most of its outline.
    """
    kernel = np.ones((3, 3), np.uint8)
    enclosing = set()
    for inner in (int(c) for c in np.unique(mask) if 0 < c < 255):
        region = mask == inner
        if region.sum() < ENCLOSED_MIN_PX:
            continue
        around = np.bincount(mask[cv2.dilate(region.astype(np.uint8), kernel).astype(bool) & ~region], minlength=256)
        if around.sum():
            enclosing |= {int(c) for c in np.nonzero(around >= share * around.sum())[0] if 0 < c < 255 and c != inner}
    return enclosing


def _rect_centre(region: np.ndarray) -> tuple[float, float]:
    v, u = np.nonzero(region)
    (cu, cv), _, _ = cv2.minAreaRect(np.column_stack([u, v]).astype(np.float32))
    return float(cu), float(cv)


def _nearest_to(u: np.ndarray, v: np.ndarray, centre: tuple[float, float]) -> int:
    """Index of the pixel (``u[i]``, ``v[i]``) nearest ``centre`` (the first of equals)."""
    return int(np.argmin(np.hypot(u - centre[0], v - centre[1])))


def clear_of_other_garments(mask: np.ndarray, region: np.ndarray, class_id: int, clearance_px: float) -> np.ndarray:
    """The pixels of ``region`` at least ``clearance_px`` from any pixel of another garment class, or the whole
    region when none is (a jaw closing there would sweep in only the chosen garment)."""
    if clearance_px <= 0:
        return region
    others = (mask > 0) & (mask != 255) & (mask != class_id)
    if not others.any():
        return region
    dist = cv2.distanceTransform((~others).astype(np.uint8), cv2.DIST_L2, 5)
    cleared = region & (dist >= clearance_px)
    return cleared if cleared.any() else region


def clear_of_ends(region: np.ndarray, end_share: float) -> np.ndarray:
    """The pixels of ``region`` outside the ``end_share`` at each end of its minimum-area rectangle's long
    axis, or the whole region when none is (or ``end_share`` is 0). Held near an end, a long garment hangs at
    nearly its full length and drapes over the tub's wall; held in its middle, it hangs folded in two."""
    if end_share <= 0:
        return region
    v, u = np.nonzero(region)
    (cu, cv), (w, h), angle = cv2.minAreaRect(np.column_stack([u, v]).astype(np.float32))
    theta = np.deg2rad(angle if w >= h else angle + 90.0)
    along = (u - cu) * np.cos(theta) + (v - cv) * np.sin(theta)
    keep = np.abs(along) <= max(w, h) * (0.5 - end_share)
    if not keep.any():
        return region
    central = np.zeros_like(region)
    central[v[keep], u[keep]] = True
    return central


def depth_optimal(mask: np.ndarray, depth: np.ndarray, k: int = 50, clearance_px: float = 0.0,
                  end_share: float = 0.0, on_top_margin_m: float = 0.0,
                  passed_over: frozenset[int] = frozenset()) -> GraspPixel:
    """The paper's depth-optimal grasp pixel; ``k`` is the number of nearest-to-camera candidates.

    ``clearance_px`` (ours; 0 = the paper's search) keeps the candidates that far from other
    garments, where there are such pixels: the jaw's footprint around the point then holds
    only the chosen garment, so the pinch cannot take a neighbour lying higher beside it.
    ``end_share`` (ours; 0 = the paper's search) keeps them off that share of the class region's
    length at each end (``clear_of_ends``). ``on_top_margin_m`` > 0 (ours; 0 = the paper's largest class) passes
    over a class another garment lies on (``covered_classes``) while one that nothing lies on is there;
    ``passed_over`` classes are passed over while another is there (still kept clear of).
    """
    if k < 1:
        raise ValueError(f"k must be a positive count of candidate pixels, got {k}")
    if not 0 <= end_share < 0.5:
        raise ValueError(f"end_share must be in [0, 0.5) of the region's length, got {end_share}")
    if mask.shape != depth.shape:
        raise ValueError(f"mask {mask.shape} and depth {depth.shape} differ in shape")
    c, region = _largest_class(mask, depth, on_top_margin_m, passed_over)
    centre = _rect_centre(region)
    v, u = np.nonzero(clear_of_other_garments(mask, clear_of_ends(region, end_share), c, clearance_px))
    d = depth[v, u]
    top = np.argsort(d, kind="stable")[:k]  # p_1..p_k: smallest depth
    best = top[_nearest_to(u[top], v[top], centre)]
    return GraspPixel(int(u[best]), int(v[best]), c, int(region.sum()), centre)


def geometric_centre(mask: np.ndarray, depth: np.ndarray, excluded: np.ndarray | None = None,
                     on_top_margin_m: float = 0.0, passed_over: frozenset[int] = frozenset()) -> GraspPixel:
    """The baseline: the centre of the largest class's minimum-area rectangle, on the garment or not.

    ``excluded`` (H, W bool) are pixels the grasp may not be put on (where an earlier pick of the
    scene failed). A centre off the garment stays where it is, as the paper's baseline has it, but
    once a pick there has failed the same centre would come back unchanged (its bare pixels are
    nobody's to remove), so an excluded centre gives way to the region's pixel nearest to it.
    ``on_top_margin_m`` and ``passed_over`` as in ``depth_optimal``.
    """
    c, region = _largest_class(mask, depth, on_top_margin_m, passed_over)
    centre = _rect_centre(region)
    h, w = mask.shape
    u, v = int(np.clip(round(centre[0]), 0, w - 1)), int(np.clip(round(centre[1]), 0, h - 1))
    if excluded is not None and excluded[v, u]:
        rows, cols = np.nonzero(region & ~excluded)
        if not len(rows):
            raise NoGraspError("every pixel of the largest class lies where an earlier pick failed")
        i = _nearest_to(cols, rows, centre)
        u, v = int(cols[i]), int(rows[i])
    return GraspPixel(u, v, c, int(region.sum()), centre)


def choose(strategy: str, mask: np.ndarray, depth: np.ndarray, k: int = 50, clearance_px: float = 0.0,
           excluded: np.ndarray | None = None, end_share: float = 0.0, on_top_margin_m: float = 0.0,
           passed_over: frozenset[int] = frozenset()) -> GraspPixel:
    """The strategy's grasp pixel in ``mask``; ``excluded`` pixels (failed picks' surroundings) are never
    chosen (depth-optimal searches only garment pixels, and the caller has cleared those from ``mask``)."""
    if strategy == "depth-optimal":
        return depth_optimal(mask, depth, k, clearance_px, end_share, on_top_margin_m, passed_over)
    if strategy == "centre":
        return geometric_centre(mask, depth, excluded, on_top_margin_m, passed_over)
    raise ValueError(f"unknown grasp strategy '{strategy}'; allowed: {list(STRATEGIES)}")


def garment_region(mask: np.ndarray, u: int, v: int) -> np.ndarray | None:
    """(H, W) bool: the connected region of garment pixels (any class) holding pixel (u, v); None off garments."""
    garment = (mask > 0) & (mask != 255)
    if not garment[v, u]:
        return None
    _, labels = cv2.connectedComponents(garment.astype(np.uint8), connectivity=8)
    return labels == labels[v, u]


def instance_votes(mask: np.ndarray, u: int, v: int, radius_px: float = 0.0) -> np.ndarray | None:
    """Pixel counts per class id (background 0) of the garment under (u, v) within ``radius_px`` (0: all of
    it), the votes ``instance_class`` decides by; None off garments."""
    voters = garment_region(mask, u, v)
    if voters is None:
        return None
    if radius_px > 0:
        rows, cols = np.ogrid[:mask.shape[0], :mask.shape[1]]
        voters &= (cols - u) ** 2 + (rows - v) ** 2 <= radius_px ** 2
    counts = np.bincount(mask[voters].ravel())
    counts[0] = 0
    return counts


def instance_class(mask: np.ndarray, u: int, v: int, radius_px: float = 0.0) -> int | None:
    """The class of the garment under pixel (u, v): the majority class over its pixels, or None off garments.

    The garment is the connected region of garment pixels (any class) that holds the pixel: the
    cloth the jaw closes on. Its class is voted over its pixels within ``radius_px`` of (u, v)
    (0: all of them), so a garment the model labels partly wrong still goes to the basket most
    of it says, a garment elsewhere in the frame (the paper's largest class) has no say, and a
    neighbour touching this one outvotes it only near their border.
    """
    counts = instance_votes(mask, u, v, radius_px)
    return None if counts is None else int(np.argmax(counts))  # ties go to the lower class id, deterministically


Window = tuple[int, int, int]  # (row0, col0, side) of a square inside the frame


def look_window(u: int, v: int, side_px: float, shape: tuple[int, int]) -> Window:
    """The square of ``side_px`` (at least 16 px, at most the frame) centred on (u, v), moved inside the frame."""
    h, w = shape
    side = int(np.clip(round(side_px), 16, min(h, w)))
    return (int(np.clip(v - side // 2, 0, h - side)), int(np.clip(u - side // 2, 0, w - side)), side)


def plan_grasp(seen: np.ndarray, searched: np.ndarray, depth: np.ndarray, fx: float, strategy: str, k: int,
               clearance_m: float, decision_radius_m: float, closer_look_m: float = 0.0,
               look: Callable[[Window], np.ndarray] | None = None,
               name: Callable[[np.ndarray, int, int], int | None] | None = None,
               excluded: np.ndarray | None = None, end_share: float = 0.0,
               on_top_margin_m: float = 0.0, passed_over: frozenset[int] = frozenset(),
               on_top_enclosed_share: float = 0.0) -> GraspPixel | None:
    """The grasp pixel searched in ``searched`` and the basket class of the garment under it; None if none.

    ``seen`` is the whole frame's segmentation (the grasped garment may run past the searched
    region), ``fx`` the focal length in pixels that turns metres at the garments' depth into
    pixels. The class is, in this order: ``name(seen, u, v)`` where given (the garment namer,
    ``graspall.namer``); with ``closer_look_m`` > 0 and a ``look`` (window -> that window's
    segmentation), the vote on a second segmentation of a square that many metres wide around
    the pixel (the network sees the grasped garment at up to twice the size); else the vote of
    ``seen`` (``instance_class``). Off every garment (the centre strategy's pixel can be), the
    class stays the searched region's. ``excluded`` (H, W bool) are pixels no grasp may go to (where a
    pick of this scene failed), cleared from ``searched`` by the caller; ``end_share`` keeps depth-optimal
    candidates off the ends of the region's length (``clear_of_ends``), ``on_top_margin_m`` passes over a
    class another garment lies on (``covered_classes``), ``on_top_enclosed_share`` one that rings another
    (``enclosing_classes``, added to ``passed_over``), ``passed_over`` over the classes given.
    """
    garment = (searched > 0) & (searched != 255) & (depth > 0)
    clearance_px = clearance_m * fx / float(np.median(depth[garment])) if garment.any() and clearance_m > 0 else 0.0
    if on_top_enclosed_share > 0:
        passed_over = passed_over | enclosing_classes(searched, on_top_enclosed_share)
    try:
        g = choose(strategy, searched, depth, k, clearance_px, excluded, end_share, on_top_margin_m, passed_over)
    except NoGraspError:
        return None
    if name is not None:
        held = name(seen, g.u, g.v)
        return replace(g, class_id=g.class_id if held is None else held, region_class_id=g.class_id)
    d = float(depth[g.v, g.u])
    px_per_m = fx / d if d > 0 else 0.0
    mask, u, v = seen, g.u, g.v
    if closer_look_m > 0 and look is not None and px_per_m > 0:
        r0, c0, side = look_window(g.u, g.v, closer_look_m * px_per_m, seen.shape)
        mask, u, v = look((r0, c0, side)), g.u - c0, g.v - r0
        if mask.shape != (side, side):
            raise ValueError(f"the closer look returned a {mask.shape} mask for a {side} x {side} window")
    held = instance_class(mask, u, v, decision_radius_m * px_per_m)
    return replace(g, class_id=g.class_id if held is None else held, region_class_id=g.class_id)


def lifted_votes(before: np.ndarray, depth_before: np.ndarray, after: np.ndarray, depth_after: np.ndarray,
                 rise_m: float) -> np.ndarray:
    """Pixel counts per class id (background 0) of the cloth a lift took, from segmentations and depth frames
    taken before the pick and after it (the look after the lift).

    The lifted cloth is where the frame changed: garment pixels of ``after`` more than ``rise_m`` nearer
    the camera than the scene lay (the cloth hanging from the fingers), counted by their class in
    ``after``, and garment pixels of ``before`` that now show something else no nearer (the cloth's old
    place, uncovered), counted by their class in ``before``. Pixels without depth in either frame have
    no say; nor has the arm (background to the segmenter), nor cloth that stayed where it lay.
    """
    if not (before.shape == after.shape == depth_before.shape == depth_after.shape):
        raise ValueError(f"frames before {before.shape}/{depth_before.shape} and after {after.shape}/"
                         f"{depth_after.shape} the lift differ in shape")
    ranged = (depth_before > 0) & (depth_after > 0)
    raised = ranged & (depth_after < depth_before - rise_m)
    garment_after = (after > 0) & (after != 255)
    garment_before = (before > 0) & (before != 255)
    uncovered = ranged & ~raised & garment_before & (after != before)
    n = int(max(before.max(initial=0), after.max(initial=0))) + 1
    votes = (np.bincount(after[raised & garment_after].ravel(), minlength=n)
             + np.bincount(before[uncovered].ravel(), minlength=n))
    votes[0] = 0
    return votes


def renamed_by_lift(votes: np.ndarray, planned: int, share: float, min_px: int) -> int | None:
    """The class the look after the lift names instead of ``planned``, or None: only where at least ``min_px``
    pixels of lifted cloth are seen and at least ``share`` of them name one other class (a pinch that took a
    neighbour); a look that is not that sure leaves the plan alone."""
    total = int(votes.sum())
    if total < min_px:
        return None
    c = int(np.argmax(votes))
    return c if c != planned and votes[c] >= share * total else None


def second_class_share(counts) -> float:
    """The second-largest count's share of all (0 where fewer than two classes count): how much of the
    lifted cloth (``lifted_votes``, or its per-class dict's values) is a second garment."""
    c = np.sort(np.asarray(list(counts), dtype=np.float64))
    total = c.sum()
    return float(c[-2] / total) if len(c) > 1 and total > 0 else 0.0


def deproject(u: float, v: float, depth_m: float, intrinsics: np.ndarray, T_base_cam: np.ndarray) -> np.ndarray:
    """(3,) base-frame point of pixel (u, v) at metric depth ``depth_m`` (z along the optical axis)."""
    if not depth_m > 0:
        raise NoGraspError(f"pixel ({u}, {v}) has no valid depth")
    fx, fy, cx, cy = intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2], intrinsics[1, 2]
    p_cam = np.array([(u - cx) / fx * depth_m, (v - cy) / fy * depth_m, depth_m, 1.0])
    return (T_base_cam @ p_cam)[:3]
