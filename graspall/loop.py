"""The grasp loop: observe, segment, choose a grasp point, pick, look again, place into the held class's basket, repeat.

It drives any ``graspall.hal.Robot`` (the simulated arm or the real one over the bridge)
and any segmenter (the simulator's oracle now, the trained GraspALL model later). It does
not judge success: the world (sim) or an operator (real) does, through ``on_attempt``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Callable, Protocol

import numpy as np

from graspall.grasp import GraspPixel, Window, deproject, lifted_votes, plan_grasp, renamed_by_lift, second_class_share
from graspall.hal import Observation, Robot
from graspall.imaging import luminance
from graspall.protocol import TrialProtocol, validate_protocol


NOTHING_SEEN = "the segmentation shows no garment to grasp"


class Segmenter(Protocol):
    def segment(self, observation: Observation, window: Window | None = None, turns: int = 1) -> np.ndarray:
        """(H, W) uint8 class ids, 0 = background, 1..K the loop's class names; with ``window``
        (row0, col0, side), the segmentation of that square of the frame alone (the closer look);
        ``turns`` (``protocol.segmentation_turns``): how many right-angle turns and mirrors of the
        frame a learned segmenter averages over (one that has no use for them ignores it)."""


class Namer(Protocol):
    def name(self, observation: Observation, seen: np.ndarray, u: int, v: int, turns: int = 1) -> int | None:
        """The loop class id of the garment of ``seen`` under pixel (u, v), or None off garments
        (``graspall.namer.Namer``: a classifier of the garment's crop)."""


@dataclass
class Attempt:
    """One grasp attempt as the loop saw it."""
    index: int
    luminance: float  # of the observed frame
    class_id: int | None = None  # predicted class of the garment under the grasp pixel (its basket)
    basket: str | None = None
    pixel: tuple[int, int] | None = None  # (u, v)
    point_base: list[float] | None = None  # metres, arm base frame
    holding: bool = False
    placed: bool = False
    reason: str = ""  # why the attempt stopped short, if it did
    renamed_from: str | None = None  # the planned basket, where the look after the lift sent the cloth elsewhere
    lifted_seen: dict[str, int] | None = None  # the look after the lift: pixels of lifted cloth per class it names
    set_down_from: str | None = None  # the first pick's planned basket, where it brought up two garments and was set down
    set_down_seen: dict[str, int] | None = None  # that first pick's lifted cloth per class
    seconds: dict[str, float] = field(default_factory=dict)
    joint_path: list[list[float]] = field(default_factory=list, repr=False)  # (rad) the pick's, as the robot reported
    observation: Observation | None = field(default=None, repr=False)
    mask: np.ndarray | None = field(default=None, repr=False)


def base_points(obs: Observation) -> np.ndarray:
    """(H, W, 3) arm-base-frame point of every pixel (meaningless where depth is 0)."""
    h, w = obs.depth.shape
    K = obs.intrinsics
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    z = obs.depth
    pts = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=-1)
    return pts @ obs.T_base_cam[:3, :3].T + obs.T_base_cam[:3, 3]


def workspace_mask(depth: np.ndarray, points: np.ndarray, workspace: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
    """(H, W) bool: pixels with depth whose base-frame ``points`` lie inside the workspace box."""
    valid = depth > 0
    if workspace is None:
        return valid
    lo, hi = workspace
    return valid & np.all((points >= lo) & (points <= hi), axis=-1)


class GraspLoop:
    """Observe, segment, choose, pick, place, repeat: the one loop the simulator and the real cell run.

    Its settings are the trial protocol's (``graspall.protocol.TrialProtocol``); ``max_attempts``
    is the scene's budget (default: the protocol's attempts per scene); a ``namer`` names the
    grasped garment (its basket) in place of the segmentation's vote.
    """

    def __init__(self, robot: Robot, segmenter: Segmenter, class_names: list[str],
                 protocol: TrialProtocol | None = None, max_attempts: int | None = None,
                 namer: Namer | None = None):
        self.protocol = validate_protocol(protocol or TrialProtocol())
        missing = [c for c in class_names if c not in robot.baskets]
        if missing:
            raise ValueError(f"no basket for classes {missing}; the robot has {robot.baskets}")
        self.robot, self.segmenter, self.namer, self.class_names = robot, segmenter, namer, list(class_names)
        self.max_attempts = self.protocol.attempts_per_scene if max_attempts is None else max_attempts
        # A pick that came up empty or could not be reached leaves the scene as it was; asking
        # for the same point again would fail the same way, so its surroundings are skipped
        # (protocol.retry_exclusion_m).
        self._failed_points: list[np.ndarray] = []

    def plan(self, obs: Observation) -> tuple[np.ndarray, GraspPixel | None]:
        """The segmentation cut to the workspace (minus failed points), and the grasp it gives, if any.

        The grasp's ``class_id`` is the category of the garment under its pixel: the namer's, where
        the loop has one; else ``instance_class`` within ``protocol.decision_radius_m``, over the whole
        segmentation, where the garment may run beyond the workspace, or over the closer look's with
        ``protocol.closer_look_m``; or the searched region's class where the pixel is off every
        garment (the centre strategy's can be).
        """
        _, mask, g = self._plan(obs)
        return mask, g

    def _plan(self, obs: Observation, going_for: int | None = None) -> tuple[np.ndarray, np.ndarray, GraspPixel | None]:
        """``plan`` with the whole frame's segmentation first (the look after the lift compares with it);
        ``going_for``: a class id searched for first, while it is in view (every other is passed over, and
        still kept clear of), and the basket of a grasp on it."""
        pr = self.protocol
        seen = self._segment(obs)
        points = base_points(obs)
        excluded = np.zeros(obs.depth.shape, dtype=bool)
        for p in self._failed_points:
            excluded |= np.linalg.norm(points - p, axis=-1) <= pr.retry_exclusion_m
        mask = np.where(workspace_mask(obs.depth, points, self.robot.workspace) & ~excluded, seen, 0).astype(np.uint8)
        def look(window: Window) -> np.ndarray:
            return self.segmenter.segment(obs, window, pr.segmentation_turns)
        name = None
        if self.namer is not None:
            def name(whole: np.ndarray, u: int, v: int) -> int | None:
                return self.namer.name(obs, whole, u, v, pr.segmentation_turns)
        g = plan_grasp(seen, mask, obs.depth, float(obs.intrinsics[0, 0]), pr.strategy, pr.k, pr.clearance_m,
                       pr.decision_radius_m, pr.closer_look_m, look, name, excluded, pr.end_share, pr.on_top_margin_m,
                       frozenset(range(1, len(self.class_names) + 1)) - {going_for} if going_for else frozenset(),
                       pr.on_top_enclosed_share)
        if g is not None and going_for and g.region_class_id == going_for:
            g = replace(g, class_id=going_for)
        return seen, mask, g

    def _segment(self, obs: Observation) -> np.ndarray:
        """The whole frame's segmentation, at the protocol's test-time turns, checked against the frame."""
        seen = self.segmenter.segment(obs, turns=self.protocol.segmentation_turns)
        if seen.shape != obs.depth.shape:
            raise ValueError(f"segmenter returned a {seen.shape} mask for a {obs.depth.shape} frame")
        return seen

    def look_after_lift(self, obs: Observation, seen: np.ndarray) -> np.ndarray:
        """Pixel counts per class id of the cloth in the fingers (``lifted_votes``), from a second frame taken
        with the arm where the pick left it, holding the cloth up, against the first (``obs``, ``seen``)."""
        after = self.robot.observe()
        return lifted_votes(seen, obs.depth, self._segment(after), after.depth, self.protocol.lift_look_rise_m)

    def attempt(self, index: int = 0) -> Attempt:
        """One attempt. When the segmentation shows nothing to grasp, the attempt has no basket and
        ``reason`` NOTHING_SEEN; whether that was a miss or an empty workspace is the judge's call.

        Where the look after the lift sees two garments come up (``protocol.set_down_share``), the
        robot sets them down where they lay and the attempt picks once more, going for the one that
        came along (the other class of the lifted cloth: cloth lying on the garment pinched); the
        attempt is then its second pick (``set_down_from`` names the first's basket).
        """
        a, votes = self._pick(index)
        if votes is not None and self._two_garments_up(votes):
            a = self._set_down_and_pick_again(index, a, votes)
        if a.holding:
            t2 = time.perf_counter()
            place = self.robot.place(a.basket)
            a.placed, a.reason = place.released, place.reason
            a.seconds["act"] = a.seconds.get("act", 0.0) + time.perf_counter() - t2
        if a.point_base is not None:
            t3 = time.perf_counter()
            self.robot.home()
            a.seconds["act"] = a.seconds.get("act", 0.0) + time.perf_counter() - t3
        return a

    def _two_garments_up(self, votes: np.ndarray) -> bool:
        """Does the lifted cloth show a second class of at least ``protocol.set_down_share`` of it?"""
        pr = self.protocol
        if pr.set_down_share == 0 or int(votes.sum()) < pr.lift_look_min_px:
            return False
        return second_class_share(votes) >= pr.set_down_share

    def _set_down_and_pick_again(self, index: int, first: Attempt, votes: np.ndarray) -> Attempt:
        """Set the pair ``first`` holds down, and pick the one that came along (``votes``: the lifted cloth's);
        the second pick's attempt, or ``first`` failed where nothing was left to pick."""
        t0 = time.perf_counter()
        self.robot.set_down()
        self.robot.home()  # out of the camera's view before the next look
        set_down_s = time.perf_counter() - t0
        retry, _ = self._pick(index, going_for=self._came_along(votes, first))
        seconds = {k: first.seconds.get(k, 0.0) + retry.seconds.get(k, 0.0) for k in {**first.seconds, **retry.seconds}}
        a = retry
        if retry.point_base is None:  # nothing left to pick (the pair fell out of reach): the attempt failed
            a = first
            a.holding, a.reason = False, f"set two garments down, then: {retry.reason}"
        a.luminance, a.set_down_from, a.set_down_seen = first.luminance, first.basket, first.lifted_seen
        a.seconds = {**seconds, "set_down": set_down_s}
        return a

    def _came_along(self, votes: np.ndarray, first: Attempt) -> int:
        """The class of the lifted cloth's votes, other than the one the pick planned, with the most pixels."""
        others = votes.copy()
        others[self.class_names.index(first.renamed_from or first.basket) + 1] = 0
        return int(np.argmax(others))

    def _pick(self, index: int, going_for: int | None = None) -> tuple[Attempt, np.ndarray | None]:
        """Observe, plan (``going_for``: as in ``_plan``), pick and look after the lift; the attempt holding
        the cloth or saying why not, and the lifted cloth's votes where looked."""
        t0 = time.perf_counter()
        obs = self.robot.observe()
        t1 = time.perf_counter()
        seen, mask, g = self._plan(obs, going_for)
        t2 = time.perf_counter()
        a = Attempt(index, luminance(obs.rgb), observation=obs, mask=mask)
        a.seconds = {"observe": t1 - t0, "perception": t2 - t1}
        if g is None:
            a.reason = NOTHING_SEEN
            return a, None
        a.class_id, a.pixel = g.class_id, (g.u, g.v)
        a.basket = self.class_names[g.class_id - 1]
        depth = float(obs.depth[g.v, g.u])
        if depth <= 0:  # the centre strategy may land on a pixel without depth
            a.reason = "no depth at the chosen pixel"
            return a, None
        a.point_base = deproject(g.u, g.v, depth, obs.intrinsics, obs.T_base_cam).tolist()
        t3 = time.perf_counter()
        pick = self.robot.pick(np.array(a.point_base), self.protocol.approach_height_m)
        a.holding, a.joint_path = pick.holding, [list(map(float, q)) for q in pick.joint_path]
        a.seconds.update(choose=t3 - t2, act=time.perf_counter() - t3)
        if not pick.holding:
            self._failed_points.append(np.array(a.point_base))
            a.reason = pick.reason
            return a, None
        if self.protocol.lift_look_share == 0:
            return a, None
        t4 = time.perf_counter()  # a pinch can take a neighbour: send what is held where it belongs
        votes = self.look_after_lift(obs, seen)
        a.lifted_seen = {self.class_names[c - 1]: int(n) for c, n in enumerate(votes) if c and n}
        renamed = renamed_by_lift(votes, g.class_id, self.protocol.lift_look_share, self.protocol.lift_look_min_px)
        if renamed is not None:
            a.class_id, a.renamed_from = renamed, a.basket
            a.basket = self.class_names[renamed - 1]
        a.seconds["lift_look"] = time.perf_counter() - t4
        return a, votes

    def run(self, on_attempt: Callable[[Attempt], None] | None = None, max_attempts: int | None = None) -> list[Attempt]:
        """Attempt until the segmentation shows nothing to grasp (reported, then the run ends) or the budget is spent."""
        self._failed_points = []
        out = []
        for i in range(self.max_attempts if max_attempts is None else max_attempts):
            a = self.attempt(i)
            if on_attempt is not None:
                on_attempt(a)
            out.append(a)
            if a.reason == NOTHING_SEEN:
                break
        return out
