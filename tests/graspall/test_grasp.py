"""Grasp strategies on hand-made masks and depth maps: the pixels each one must choose."""
from __future__ import annotations

import numpy as np
import pytest

from graspall.config import ConfigError
from graspall.grasp import (NoGraspError, choose, clear_of_ends, covered_classes, deproject, depth_optimal, enclosing_classes,
                            geometric_centre, instance_class, look_window, plan_grasp)
from graspall.protocol import TrialProtocol, validate_protocol


def _scene():
    """A 40x60 mask: class 2 (large, with a raised fold) and class 5 (small)."""
    mask = np.zeros((40, 60), np.uint8)
    depth = np.full((40, 60), 1.5, np.float32)
    mask[5:35, 5:45] = 2
    depth[5:35, 5:45] = 1.40
    mask[10:20, 50:58] = 5
    depth[10:20, 50:58] = 1.30  # nearer the camera, but the smaller class
    depth[8:12, 30:34] = 1.35  # a fold of class 2, off-centre (the centre is u=24.5, v=19.5)
    depth[25:27, 6:8] = 1.34  # a higher fold, far from the centre
    return mask, depth


def test_depth_optimal_picks_the_near_pixel_closest_to_the_centre():
    mask, depth = _scene()
    g = depth_optimal(mask, depth, k=20)
    assert g.class_id == 2 and g.region_px == 30 * 40
    assert g.centre == pytest.approx((24.5, 19.5))
    # The 20 nearest pixels are the 4 of the high fold and 16 of the 1.35 m fold;
    # of those, the fold pixel nearest the centre wins.
    assert (g.u, g.v) == (30, 11)


def test_small_k_keeps_only_the_highest_point():
    mask, depth = _scene()
    g = depth_optimal(mask, depth, k=4)
    assert 6 <= g.u <= 7 and 25 <= g.v <= 26


def test_on_top_first_passes_over_a_garment_another_lies_on_and_not_one_lying_beside_it():
    mask = np.zeros((60, 60), np.uint8)
    depth = np.full((60, 60), 1.10, np.float32)  # the seat
    mask[10:50, 10:50], depth[10:50, 10:50] = 4, 1.09  # a skirt on the seat
    mask[25:35, 25:35], depth[25:35, 25:35] = 7, 1.08  # a sock lying on the skirt, 1 cm nearer the camera
    assert covered_classes(mask, depth, 0.005) == {4} and covered_classes(mask, depth, 0.015) == set()
    assert depth_optimal(mask, depth, k=20).class_id == 4, "the paper's search takes the largest class"
    assert depth_optimal(mask, depth, k=20, on_top_margin_m=0.005).class_id == 7
    assert geometric_centre(mask, depth, on_top_margin_m=0.005).class_id == 7
    beside = np.zeros((60, 60), np.uint8)
    beside[10:50, 5:30], beside[10:50, 30:55] = 4, 7  # side by side on the seat, as high
    flat = np.full((60, 60), 1.09, np.float32)
    assert covered_classes(beside, flat, 0.005) == set()
    mask[40:50, 10:18], depth[40:50, 10:18] = 2, 1.08  # a smaller glove on the skirt too: only the skirt is passed over
    assert depth_optimal(mask, depth, k=20, on_top_margin_m=0.005).class_id == 7
    mask[mask == 4] = 0  # nothing lain on left in view: the largest as before
    assert depth_optimal(mask, depth, k=20, on_top_margin_m=0.005).class_id == 7
    with pytest.raises(ConfigError, match="protocol.on_top_margin_m"):
        validate_protocol(TrialProtocol(on_top_margin_m=0.1))


def test_by_outline_a_garment_ringed_by_another_is_picked_first_and_one_at_its_edge_or_beside_it_is_not():
    depth = np.full((60, 60), 1.09, np.float32)  # as high everywhere: the outline alone decides
    mask = np.zeros((60, 60), np.uint8)
    mask[10:50, 10:50] = 4  # a skirt
    mask[25:35, 25:35] = 7  # a sock lying on it: an island in the skirt
    assert enclosing_classes(mask, 0.6) == {4}
    assert depth_optimal(mask, depth, k=20).class_id == 4, "off: the paper's largest class"
    for strategy in ("depth-optimal", "centre"):
        assert choose(strategy, mask, depth, 20, passed_over=enclosing_classes(mask, 0.6)).class_id == 7, strategy
        planned = plan_grasp(mask, mask, depth, 200.0, strategy, 20, 0.0, 0.06, on_top_enclosed_share=0.6)
        assert planned.region_class_id == 7, f"{strategy}: the loop's planning passes over the ringing class"
    edge = np.zeros((60, 60), np.uint8)
    edge[10:50, 10:40] = 4
    edge[25:35, 35:50] = 7  # a sock under the skirt's edge (or on it), most of its outline on the seat
    assert enclosing_classes(edge, 0.6) == set()
    assert plan_grasp(edge, edge, depth, 200.0, "depth-optimal", 20, 0.0, 0.06, on_top_enclosed_share=0.6).region_class_id == 4
    beside = np.zeros((60, 60), np.uint8)
    beside[10:50, 5:30], beside[10:50, 30:55] = 4, 7
    assert enclosing_classes(beside, 0.6) == set()
    speck = mask.copy()
    speck[speck == 7] = 4
    speck[30:34, 30:34] = 7  # 16 pixels: a speck of another class in the skirt is not a garment lying on it
    assert enclosing_classes(speck, 0.6) == set()
    mask[mask == 7] = 4  # nothing ringed left in view
    assert plan_grasp(mask, mask, depth, 200.0, "depth-optimal", 20, 0.0, 0.06, on_top_enclosed_share=0.6).region_class_id == 4
    for bad in (0.3, 1.2):
        with pytest.raises(ConfigError, match="protocol.on_top_enclosed_share"):
            validate_protocol(TrialProtocol(on_top_enclosed_share=bad))


def test_a_class_passed_over_is_still_kept_clear_of():
    mask = np.zeros((60, 60), np.uint8)
    depth = np.full((60, 60), 1.10, np.float32)
    mask[10:50, 10:50], depth[10:50, 10:50] = 4, 1.09  # a skirt
    mask[20:40, 30:50], depth[20:40, 30:50] = 7, 1.08  # a brief lying on it, up to the skirt's right edge
    depth[20:40, 30:33] = 1.07  # the brief's highest cloth runs along its border with the skirt
    g = depth_optimal(mask, depth, k=20, clearance_px=6, passed_over=frozenset({4}))
    assert g.class_id == 7 and g.u >= 36, "the pick went for the brief but not where the jaw would sweep in the skirt"
    assert geometric_centre(mask, depth, passed_over=frozenset({4})).class_id == 7
    assert depth_optimal(mask, depth, k=20, passed_over=frozenset({4, 7})).class_id == 4, "all passed over: the largest"


def test_end_share_keeps_the_pick_off_a_long_garments_ends_at_any_angle():
    mask = np.zeros((120, 120), np.uint8)
    rows, cols = np.mgrid[:120, :120]
    along, across = (cols - 60) * 0.8 + (rows - 60) * 0.6, -(cols - 60) * 0.6 + (rows - 60) * 0.8
    mask[(np.abs(along) <= 50) & (np.abs(across) <= 6)] = 4  # a tie 100 px long, lying at 37 degrees
    depth = np.where(mask > 0, 1.0, 1.5).astype(np.float32)
    depth[(along < -40) & (mask > 0)] = 0.9  # a heap at one end: the highest cloth
    paper = depth_optimal(mask, depth, k=20)
    assert along[paper.v, paper.u] < -40, "the paper's search goes for the heap at the end"
    ours = depth_optimal(mask, depth, k=20, end_share=0.25)
    assert abs(along[ours.v, ours.u]) <= 25 + 1 and mask[ours.v, ours.u] == 4
    assert (clear_of_ends(mask == 4, 0.0) == (mask == 4)).all()
    dot = np.zeros((9, 9), bool)
    dot[4, 4] = True
    assert (clear_of_ends(dot, 0.4) == dot).all(), "a region with no middle left is kept whole"
    with pytest.raises(ValueError, match="end_share"):
        depth_optimal(mask, depth, end_share=0.5)
    with pytest.raises(ConfigError, match="protocol.end_share"):
        validate_protocol(TrialProtocol(end_share=0.45))


def test_centre_strategy_takes_the_rectangle_centre_even_off_the_garment():
    mask = np.zeros((30, 30), np.uint8)
    depth = np.full((30, 30), 1.0, np.float32)
    mask[2:29, 2:8] = 1  # two legs of one class (pixels 2..28), the gap between them bare
    mask[2:29, 23:29] = 1
    g = geometric_centre(mask, depth)
    assert (g.u, g.v) == (15, 15) and mask[g.v, g.u] == 0
    d = depth_optimal(mask, depth, k=10_000)
    assert mask[d.v, d.u] == 1, "depth-optimal stays on the garment"


def test_an_excluded_centre_gives_way_to_the_nearest_garment_pixel():
    mask = np.zeros((30, 30), np.uint8)
    depth = np.full((30, 30), 1.0, np.float32)
    mask[2:29, 2:8] = 1  # the two legs again: the centre (15, 15) is bare
    mask[2:29, 23:29] = 1
    rows, cols = np.ogrid[:30, :30]
    excluded = (cols - 15) ** 2 + (rows - 15) ** 2 <= 9  # a pick at the centre came up empty
    g = geometric_centre(mask, depth, excluded)
    assert mask[g.v, g.u] == 1 and not excluded[g.v, g.u]
    assert np.hypot(g.u - 15, g.v - 15) == pytest.approx(8.0)  # an inner edge of a leg, level with the centre
    assert (geometric_centre(mask, depth, np.zeros_like(excluded)).u, g.centre) == (15, (15.0, 15.0))
    far = np.zeros_like(excluded)
    far[0, 0] = True
    untouched = geometric_centre(mask, depth, far)
    assert (untouched.u, untouched.v) == (15, 15)
    with pytest.raises(NoGraspError, match="earlier pick failed"):
        geometric_centre(mask, depth, excluded | (mask == 1))


def test_invalid_depth_and_ignore_are_never_chosen():
    mask, depth = _scene()
    depth[8:12, 30:34] = 0.0  # the fold's depth is missing
    mask[25:27, 6:8] = 255
    g = depth_optimal(mask, depth, k=20)
    assert depth[g.v, g.u] > 0 and mask[g.v, g.u] == 2


def test_empty_mask_and_unknown_strategy():
    with pytest.raises(NoGraspError):
        depth_optimal(np.zeros((5, 5), np.uint8), np.ones((5, 5), np.float32))
    with pytest.raises(ValueError, match="unknown grasp strategy 'random'.*depth-optimal"):
        choose("random", *_scene())


def test_deproject_inverts_the_pinhole_projection():
    K = np.array([[200.0, 0, 63.5], [0, 200.0, 63.5], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]  # looking down from 2 m
    T[:3, 3] = [0.1, 0.2, 2.0]
    p = deproject(63.5 + 20, 63.5 - 10, 1.5, K, T)
    assert p == pytest.approx([0.1 + 0.15, 0.2 + 0.075, 0.5])
    with pytest.raises(NoGraspError):
        deproject(1, 1, 0.0, K, T)


def _table_robot(cloth: np.ndarray | None = None):
    """A camera 1 m above a flat table (40 x 40 px, 50 px per m there); a pick holds cloth only where the
    ``cloth`` mask is set under its point (None: every pick comes up empty)."""
    from graspall.hal import Observation, PickResult, PlaceResult, Robot

    class TableRobot(Robot):
        def __init__(self):
            self.picks = []
        baskets = property(lambda self: ["cloth"])
        def observe(self):
            K = np.array([[50.0, 0, 19.5], [0, 50.0, 19.5], [0, 0, 1]])
            return Observation(np.zeros((40, 40, 3), np.uint8), np.full((40, 40), 1.0, np.float32), K, np.eye(4), 0.0)
        def pick(self, point_base, approach_height_m=0.12):
            self.picks.append(np.array(point_base))
            u, v = (np.array(point_base[:2]) * 50.0 + 19.5).round().astype(int)
            held = cloth is not None and bool(cloth[v, u])
            return PickResult(held, "" if held else "nothing between the fingers")
        def place(self, basket):
            return PlaceResult(True, basket)
        def set_down(self): pass
        def home(self): pass
        def stop(self): pass
    return TableRobot()


def test_loop_does_not_ask_for_a_failed_point_again():
    from graspall.loop import GraspLoop

    class Seg:
        def __init__(self):
            self.turns = []

        def segment(self, obs, window=None, turns=1):
            self.turns.append(turns)
            m = np.zeros((40, 40), np.uint8)
            m[5:35, 5:35] = 1
            return m

    robot, seg = _table_robot(), Seg()
    attempts = GraspLoop(robot, seg, ["cloth"], max_attempts=3).run()
    assert len(attempts) == 3 and all(not a.holding for a in attempts)
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(robot.picks) for b in robot.picks[:i]]
    assert min(gaps) > 0.05, "a failed grasp point was tried again"
    assert set(seg.turns) == {TrialProtocol().segmentation_turns}  # the protocol's test-time turns reach the segmenter
    GraspLoop(robot, seg, ["cloth"], TrialProtocol(segmentation_turns=1), max_attempts=1).run()
    assert seg.turns[-1] == 1
    with pytest.raises(ConfigError, match="segmentation_turns"):
        validate_protocol(TrialProtocol(segmentation_turns=9))


def test_centre_retry_after_an_empty_pick_on_bare_cloth_goes_onto_the_garment():
    from graspall.loop import GraspLoop

    LEGS = np.zeros((40, 40), np.uint8)  # a two-legged garment: its rectangle's centre is bare table
    LEGS[5:35, 5:12] = 1
    LEGS[5:35, 28:35] = 1

    class Seg:
        def segment(self, obs, window=None, turns=1):
            return LEGS.copy()

    robot = _table_robot(LEGS)
    attempts = GraspLoop(robot, Seg(), ["cloth"], TrialProtocol(strategy="centre"), max_attempts=2).run()
    assert not attempts[0].holding and attempts[0].pixel == (20, 20)  # the paper's bare centre, first
    assert attempts[1].holding, "the retry asked for the failed centre again"


def test_the_basket_is_voted_over_the_garment_under_the_point_not_the_largest_class():
    mask = np.zeros((60, 80), np.uint8)
    mask[5:25, 5:25] = 4  # a garment the model calls class 4 in most of its pixels ...
    mask[5:10, 5:25] = 6  # ... and class 6 in a strip of them
    mask[30:58, 30:78] = 2  # a larger garment elsewhere: the frame's largest class
    assert instance_class(mask, 20, 20) == 4  # on the class-4 pixels
    assert instance_class(mask, 10, 7) == 4  # on the mislabelled strip: the garment's majority still wins
    assert instance_class(mask, 40, 40) == 2
    assert instance_class(mask, 2, 2) is None  # off every garment


def test_a_touching_neighbour_outvotes_the_garment_only_near_their_border():
    mask = np.zeros((60, 100), np.uint8)
    mask[10:50, 5:45] = 5  # a small garment (1600 px) ...
    mask[10:50, 45:95] = 1  # ... touching a larger one (2000 px): one connected region
    assert instance_class(mask, 20, 30) == 1  # the whole region's vote: the neighbour wins
    assert instance_class(mask, 20, 30, radius_px=10) == 5  # the jaw's surroundings: the garment under it
    assert instance_class(mask, 80, 30, radius_px=10) == 1


def test_the_closer_look_decides_the_basket_on_its_own_segmentation_of_the_window():
    mask = np.zeros((100, 100), np.uint8)
    depth = np.full((100, 100), 1.0, np.float32)
    mask[40:60, 40:60] = 3  # the first look calls the garment class 3
    windows = []

    def look(window):
        windows.append(window)
        r0, c0, side = window
        closer = np.zeros((side, side), np.uint8)
        closer[40 - r0:60 - r0, 40 - c0:60 - c0] = 7  # seen larger, it is class 7
        return closer

    first = plan_grasp(mask, mask, depth, 100.0, "depth-optimal", 50, 0.0, 0.06)
    assert first.class_id == 3 and first.region_class_id == 3
    closer = plan_grasp(mask, mask, depth, 100.0, "depth-optimal", 50, 0.0, 0.06, closer_look_m=0.4, look=look)
    assert closer.class_id == 7 and closer.region_class_id == 3 and (closer.u, closer.v) == (first.u, first.v)
    (r0, c0, side), = windows
    assert side == 40 and r0 <= closer.v < r0 + side and c0 <= closer.u < c0 + side  # 0.4 m at 100 px/m
    with pytest.raises(ValueError, match="closer look"):
        plan_grasp(mask, mask, depth, 100.0, "depth-optimal", 50, 0.0, 0.06, 0.4, lambda w: np.zeros((5, 5), np.uint8))
    assert plan_grasp(np.zeros_like(mask), np.zeros_like(mask), depth, 100.0, "depth-optimal", 50, 0.0, 0.06) is None


def test_a_look_window_stays_inside_the_frame():
    assert look_window(2, 3, 40, (100, 120)) == (0, 0, 40)
    assert look_window(119, 99, 40, (100, 120)) == (60, 80, 40)
    assert look_window(60, 50, 500, (100, 120)) == (0, 10, 100)  # never larger than the frame
    assert look_window(60, 50, 3, (100, 120))[2] == 16


def _two_garments():
    """A 40x60 table 1.5 m from the camera: class 2 lying on the left, class 5 on the right (2 cm of cloth)."""
    mask = np.zeros((40, 60), np.uint8)
    depth = np.full((40, 60), 1.5, np.float32)
    mask[5:35, 5:28], mask[5:35, 32:55] = 2, 5
    depth[mask > 0] = 1.48
    return mask, depth


def test_the_look_after_the_lift_names_the_cloth_that_left_not_the_one_planned():
    from graspall.grasp import lifted_votes, renamed_by_lift
    before, depth_before = _two_garments()
    after, depth_after = before.copy(), depth_before.copy()
    after[5:35, 32:55], depth_after[5:35, 32:55] = 0, 1.5  # class 5 left its place: the table shows there ...
    after[15:25, 38:48], depth_after[15:25, 38:48] = 5, 1.3  # ... and it hangs 20 cm up from the fingers
    votes = lifted_votes(before, depth_before, after, depth_after, rise_m=0.03)
    assert votes[5] == 23 * 30 and votes[2] == 0 and votes[0] == 0  # uncovered 690 px (hanging ones overlap them)
    assert renamed_by_lift(votes, planned=2, share=0.9, min_px=20) == 5  # planned the left one: the pinch took 5
    assert renamed_by_lift(votes, planned=5, share=0.9, min_px=20) is None  # took what it planned: nothing to do
    assert renamed_by_lift(votes, planned=2, share=0.9, min_px=10_000) is None  # too little seen to overrule


def test_an_unsure_or_empty_look_after_the_lift_leaves_the_plan_alone():
    from graspall.grasp import lifted_votes, renamed_by_lift
    before, depth = _two_garments()
    assert lifted_votes(before, depth, before, depth, 0.03).sum() == 0  # nothing moved (the arm hid the lift)
    votes = np.zeros(6, np.int64)
    votes[2], votes[5] = 40, 60  # the lifted cloth's pixels split between two classes: a 60% look
    assert renamed_by_lift(votes, planned=2, share=0.9, min_px=20) is None
    assert renamed_by_lift(votes, planned=2, share=0.55, min_px=20) == 5
    with pytest.raises(ValueError, match="differ in shape"):
        lifted_votes(before, depth, before[:, :10], depth, 0.03)
    with pytest.raises(ConfigError, match="lift_look_share"):
        validate_protocol(TrialProtocol(lift_look_share=0.4))


def test_the_loop_places_a_neighbour_the_pinch_took_in_the_neighbours_basket():
    from graspall.hal import Observation, PickResult, PlaceResult, Robot
    from graspall.loop import GraspLoop
    before, depth_before = _two_garments()
    depth_before[5:35, 5:28] = 1.46  # the left garment is the higher: depth-optimal picks it
    after, depth_after = before.copy(), depth_before.copy()
    after[5:35, 32:55], depth_after[5:35, 32:55] = 0, 1.5  # but the right one is what came up

    class Cell(Robot):
        """A camera above the two garments; the pick holds cloth, the frame after it shows which."""
        def __init__(self):
            self.holding, self.frames, self.placed = False, 0, []
        baskets = property(lambda self: ["a", "b", "c", "d", "e"])
        def observe(self):
            self.frames += 1
            K = np.array([[100.0, 0, 29.5], [0, 100.0, 19.5], [0, 0, 1]])
            return Observation(np.zeros((40, 60, 3), np.uint8), depth_after if self.holding else depth_before, K,
                               np.eye(4), 0.0)
        def pick(self, point_base, approach_height_m=0.12):
            self.holding = True
            return PickResult(True, "")
        def place(self, basket):
            self.placed.append(basket)
            self.holding = False
            return PlaceResult(True, basket)
        def set_down(self): pass
        def home(self): pass
        def stop(self): pass

    class Seg:
        def segment(self, obs, window=None, turns=1):
            return after if obs.depth is depth_after else before

    cell = Cell()
    [a] = GraspLoop(cell, Seg(), cell.baskets, TrialProtocol(clearance_m=0.0), 1).run()
    assert a.renamed_from == "b" and a.basket == "e" and cell.placed == ["e"] and cell.frames == 2
    assert "lift_look" in a.seconds
    cell = Cell()
    [a] = GraspLoop(cell, Seg(), cell.baskets, TrialProtocol(clearance_m=0.0, lift_look_share=0.0), 1).run()
    assert a.renamed_from is None and cell.placed == ["b"] and cell.frames == 1  # off: no second look


def test_a_pick_that_brings_up_two_garments_sets_them_down_and_picks_the_other():
    from graspall.hal import Observation, PickResult, PlaceResult, Robot
    from graspall.loop import GraspLoop
    before, depth_before = _two_garments()
    depth_before[5:35, 5:28] = 1.46  # the left garment (class 2) is the higher: depth-optimal picks it first
    both, depth_both = before.copy(), depth_before.copy()
    both[:], depth_both[:] = 0, 1.5  # the first pick lifts both garments off the table ...
    both[10:20, 10:30], depth_both[10:20, 10:30] = 2, 1.3  # ... the one pinched ...
    both[20:28, 10:30], depth_both[20:28, 10:30] = 5, 1.3  # ... and the one that lay against it
    alone, depth_alone = before.copy(), depth_before.copy()
    alone[5:35, 32:55], depth_alone[5:35, 32:55] = 0, 1.5
    alone[15:25, 38:48], depth_alone[15:25, 38:48] = 5, 1.3  # the second pick lifts class 5 alone

    class Cell(Robot):
        """A camera above two garments; the first pick brings up both, the pick after a set-down one."""
        def __init__(self):
            self.holding, self.picks, self.set_downs, self.placed = False, [], 0, []
        baskets = property(lambda self: ["a", "b", "c", "d", "e"])
        def observe(self):
            K = np.array([[100.0, 0, 29.5], [0, 100.0, 19.5], [0, 0, 1]])
            depth = depth_before if not self.holding else depth_both if len(self.picks) == 1 else depth_alone
            return Observation(np.zeros((40, 60, 3), np.uint8), depth, K, np.eye(4), 0.0)
        def pick(self, point_base, approach_height_m=0.12):
            self.holding = True
            self.picks.append(np.array(point_base))
            return PickResult(True, "")
        def place(self, basket):
            self.placed.append(basket)
            self.holding = False
            return PlaceResult(True, basket)
        def set_down(self):
            self.set_downs += 1
            self.holding = False
        def home(self): pass
        def stop(self): pass

    class Seg:
        def segment(self, obs, window=None, turns=1):
            return {id(depth_before): before, id(depth_both): both, id(depth_alone): alone}[id(obs.depth)]

    cell = Cell()
    [a] = GraspLoop(cell, Seg(), cell.baskets, TrialProtocol(clearance_m=0.0, set_down_share=0.2), 1).run()
    assert cell.set_downs == 1 and len(cell.picks) == 2 and cell.placed == ["e"]
    assert a.set_down_from == "b" and a.set_down_seen["e"] > 0.2 * sum(a.set_down_seen.values())
    assert a.basket == "e" and a.pixel[0] >= 32 and a.placed and "set_down" in a.seconds
    cell = Cell()
    [a] = GraspLoop(cell, Seg(), cell.baskets, TrialProtocol(clearance_m=0.0), 1).run()  # off: the pair goes together
    assert cell.set_downs == 0 and len(cell.picks) == 1 and cell.placed == ["b"] and a.set_down_from is None


def test_set_down_needs_the_look_after_the_lift():
    with pytest.raises(ConfigError, match="set_down_share"):
        validate_protocol(TrialProtocol(set_down_share=0.2, lift_look_share=0.0))
    with pytest.raises(ConfigError, match="set_down_share"):
        validate_protocol(TrialProtocol(set_down_share=0.6))
