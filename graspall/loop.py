"""The grasp loop: observe, segment, choose a grasp point, pick, look again, place into the held class's basket, repeat.

It drives any ``graspall.hal.Robot`` (the simulated arm or the real one over the bridge)
and any segmenter (the simulator's oracle now, the trained GraspALL model later). It does
not judge success: the world (sim) or an operator (real) does, through ``on_attempt``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from graspall.grasp import GraspPixel, Window, deproject, lifted_votes, plan_grasp, renamed_by_lift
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

    def _plan(self, obs: Observation) -> tuple[np.ndarray, np.ndarray, GraspPixel | None]:
        """``plan`` with the whole frame's segmentation first (the look after the lift compares with it)."""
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
                       pr.decision_radius_m, pr.closer_look_m, look, name, excluded, pr.end_share, pr.on_top_margin_m)
        return seen, mask, g

    def _segment(self, obs: Observation) -> np.ndarray:
        """The whole frame's segmentation, at the protocol's test-time turns, checked against the frame."""
        seen = self.segmenter.segment(obs, turns=self.protocol.segmentation_turns)
        if seen.shape != obs.depth.shape:
            raise ValueError(f"segmenter returned a {seen.shape} mask for a {obs.depth.shape} frame")
        return seen

    def look_after_lift(self, obs: Observation, seen: np.ndarray, planned: int) -> int | None:
        """The class the cloth in the fingers shows in a second frame, where it is another than ``planned``
        and the look is sure of it (``protocol.lift_look_share``), else None; the frame is taken with the
        arm where the pick left it, holding the cloth up."""
        pr = self.protocol
        after = self.robot.observe()
        votes = lifted_votes(seen, obs.depth, self._segment(after), after.depth, pr.lift_look_rise_m)
        return renamed_by_lift(votes, planned, pr.lift_look_share, pr.lift_look_min_px)

    def attempt(self, index: int = 0) -> Attempt:
        """One attempt. When the segmentation shows nothing to grasp, the attempt has no basket and
        ``reason`` NOTHING_SEEN; whether that was a miss or an empty workspace is the judge's call."""
        t0 = time.perf_counter()
        obs = self.robot.observe()
        t1 = time.perf_counter()
        seen, mask, g = self._plan(obs)
        t2 = time.perf_counter()
        a = Attempt(index, luminance(obs.rgb), observation=obs, mask=mask)
        if g is None:
            a.reason = NOTHING_SEEN
            a.seconds = {"observe": t1 - t0, "perception": t2 - t1}
            return a
        a.class_id, a.pixel = g.class_id, (g.u, g.v)
        a.basket = self.class_names[g.class_id - 1]
        depth = float(obs.depth[g.v, g.u])
        if depth <= 0:  # the centre strategy may land on a pixel without depth
            a.reason = "no depth at the chosen pixel"
            a.seconds = {"observe": t1 - t0, "perception": t2 - t1}
            return a
        a.point_base = deproject(g.u, g.v, depth, obs.intrinsics, obs.T_base_cam).tolist()
        t3 = time.perf_counter()
        pick = self.robot.pick(np.array(a.point_base), self.protocol.approach_height_m)
        a.holding, a.joint_path = pick.holding, [list(map(float, q)) for q in pick.joint_path]
        if not pick.holding:
            self._failed_points.append(np.array(a.point_base))
        looked = {}
        if pick.holding:
            if self.protocol.lift_look_share > 0:  # a pinch can take a neighbour: send what is held where it belongs
                t4 = time.perf_counter()
                renamed = self.look_after_lift(obs, seen, g.class_id)
                if renamed is not None:
                    a.class_id, a.renamed_from = renamed, a.basket
                    a.basket = self.class_names[renamed - 1]
                looked = {"lift_look": time.perf_counter() - t4}
            place = self.robot.place(a.basket)
            a.placed, a.reason = place.released, place.reason
        else:
            a.reason = pick.reason
        self.robot.home()
        a.seconds = {"observe": t1 - t0, "perception": t2 - t1, "choose": t3 - t2,
                     "act": time.perf_counter() - t3 - looked.get("lift_look", 0.0), **looked}
        return a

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
