"""``graspall.hal.Robot`` over the PyBullet trial world: the simulated RM65-B, camera and baskets.

The grasp loop drives this exactly as it drives the real arm through the bridge. The
light for each scene is chosen by ``set_light``; ``oracle_mask`` gives the ground-truth
segmentation of the scene's last frame, or of the frame taken while holding cloth (the
oracle segmenter, the judge).
"""
from __future__ import annotations

import functools
import time
from typing import Callable

import numpy as np

from graspall.grasp import Window
from graspall.hal import Observation, PickResult, carriage_for, PlaceResult, Robot, RobotError, StoppedError, UnknownBasketError
from graspall.imaging import GREY_WEIGHTS, depth_to_mm, mm_to_depth
from sim.depth_sensor import apply_depth_noise
from sim.lighting import IlluminationSetting, record, render_group
from sim.config import ArmConfig, TrialConfig
from sim.rm65b import (GRASP_TILTS_DEG, UnreachableError, forward_kinematics, grasp_direction, solve_grasp,
                       solve_pointing)
from sim.robot import HOME_Q
from sim.trials import TrialWorld


class SimRobot(Robot):
    def __init__(self, trial_world: TrialWorld, rng: np.random.Generator):
        self.tw = trial_world
        self.rng = rng
        self.light: IlluminationSetting | None = None
        # Frames taken while the gripper holds cloth (the loop's look after the lift) draw their sensor noise
        # from a stream of their own, so the scene's frames draw the same noise with the look on or off, and
        # the judge keeps reading the scene's frame.
        self._held_rng = rng.spawn(1)[0]
        self._scene_view: tuple[Observation, np.ndarray] | None = None  # the last frame with nothing held, its truth
        self._last_view: tuple[Observation, np.ndarray] | None = None  # the last frame of all, its truth
        self._stopped = False
        self.timing = {"physics_s": 0.0, "render_s": 0.0, "planning_s": 0.0}
        self.last_lifted: int | None = None  # cloth body the last pick lifted (for the judge)
        self._last_pick: tuple[np.ndarray, np.ndarray] | None = None  # its joints above and at the point (set_down)
        self.realtime = False  # pace motion to the wall clock, as the real arm moves (the sim twin's option)
        self.before_lowering: Callable[[], None] | None = None  # called over the tub (pictures, tests)

    # --- the interface -----------------------------------------------------------------------------
    @property
    def baskets(self) -> list[str]:
        return [b.name for b in self.tw.baskets]

    @property
    def workspace(self) -> tuple[np.ndarray, np.ndarray]:
        """The served region (cell frame): where the arm can pick from its rail, checked by ``preflight``."""
        from sim.trials import served_region
        return served_region(self.tw.cfg, self.tw.state.layout.scene_type)

    def observe(self) -> Observation:
        if self.light is None:
            raise RobotError("no light set for this scene: call set_light() first")
        t0 = time.perf_counter()
        self.tw.wake_all()
        cam = self.tw.state.camera
        holding = not self.tw.arm.pinch.empty
        rng = self._held_rng if holding else self.rng
        radiance, base = render_group(self.tw.client, cam, [self.light])
        rgb = record(radiance[0], self.tw.cfg.world, rng).rgb
        oracle = np.zeros(base.segmentation.shape, np.uint8)
        for g in self.tw.remaining():
            oracle[base.segmentation == g.body] = g.category_id
        self.timing["render_s"] += time.perf_counter() - t0
        T_base_cam = self.tw.arm.T_cell_world @ cam.T_world_cam  # the loop's frame is the cell frame
        # Millimetre depth, as an RGB-D sensor delivers it, the dataset stores it and the bridge carries it,
        # with the sensor's noise and holes where the world's config turns them on (as the dataset has them).
        world = self.tw.cfg.world
        depth = apply_depth_noise(base.depth, base.rgb @ GREY_WEIGHTS, cam.intrinsics, world.depth_noise, rng)
        depth = mm_to_depth(depth_to_mm(depth))
        obs = Observation(rgb, depth, cam.intrinsics.copy(), T_base_cam, time.time())
        self._last_view = (obs, oracle)
        if not holding:
            self._scene_view = self._last_view
        return obs

    def pick(self, point_base: np.ndarray, approach_height_m: float) -> PickResult:
        """Drive the carriage in front of ``point_base`` (cell frame), then approach, pinch the top layer, lift."""
        self._check_running()
        arm = self.tw.arm
        self.last_lifted = None
        self.tw.wake_all()
        t0 = time.perf_counter()
        s, local = carriage_for(np.asarray(point_base, dtype=np.float64), arm.rail_travel)
        plan = plan_pick(local, approach_height_m, self.tw.cfg.arm, arm.q)
        self.timing["planning_s"] += time.perf_counter() - t0
        if isinstance(plan, str):
            return PickResult(False, f"unreachable: {plan}")
        above, down, lift = plan
        self._last_pick = (above, down)
        self._rail(s)
        path = self._move(above) + self._move(down)
        pinch = arm.close_gripper({g.body: (lambda g=g: g.vertices(self.tw.client), g.sample.mesh.faces)
                                   for g in self.tw.remaining()}, self._step)
        path += self._move(lift)
        if pinch.empty:
            arm.open_gripper(self._step)
            return PickResult(False, "nothing between the fingers", path)
        self.last_lifted = pinch.main_body()
        return PickResult(True, "", path)

    def place(self, basket: str) -> PlaceResult:
        """Raise the garment into the carry pose, ride to its tub, lower it until it rests on the floor, open."""
        self._check_running()
        if basket not in self.baskets:
            raise UnknownBasketError(f"no basket named '{basket}'; this robot has {self.baskets}")
        arm, cfg = self.tw.arm, self.tw.cfg
        if arm.pinch.empty:
            return PlaceResult(False, basket, "nothing held")
        t0 = time.perf_counter()
        s, local = carriage_for(arm.to_cell(self.tw.basket(basket).centre), arm.rail_travel)
        plan = plan_place(local, forward_kinematics(arm.q, tcp=True)[:2, 3], cfg, arm.q)
        self.timing["planning_s"] += time.perf_counter() - t0
        try:  # however it ends, the garments parked while this one moved are back where they lay
            if isinstance(plan, str):
                arm.open_gripper(self._step)  # it cannot be carried forever: it drops where it is
                return PlaceResult(False, basket, f"basket unreachable: {plan}")
            carry_here, carry_there, lowering = plan
            self._move(carry_here)
            self._rail(s)
            self._move(carry_there)
            self._timed_settle(cfg.arm.swing_settle_s)
            if self.before_lowering is not None:
                self.tw.wake_all()
                self.before_lowering()
            for q in lowering:  # slowly, so the cloth piles onto the tub floor instead of swinging
                self._move(q, cfg.arm.lower_speed_scale)
            released = arm.pinch.main_body()
            arm.open_gripper(self._step)
            self._timed_settle(cfg.settle_after_place_s, moving=released)  # it is still falling into the tub
        finally:
            self.tw.wake_all()
        return PlaceResult(True, basket)

    def set_down(self) -> None:
        """Lower the held cloth back to where the last pick took it, slowly, open, let it fall, rise above it."""
        self._check_running()
        arm, cfg = self.tw.arm, self.tw.cfg
        if arm.pinch.empty or self._last_pick is None:
            arm.open_gripper(self._step)
            return
        above, down = self._last_pick
        try:
            self._move(down, cfg.arm.lower_speed_scale)
            released = arm.pinch.main_body()
            arm.open_gripper(self._step)
            self._timed_settle(cfg.settle_after_place_s, moving=released)
        finally:
            self.tw.wake_all()
        self._move(above)

    def home(self) -> None:
        self._stopped = False
        self._move(HOME_Q)

    def stop(self) -> None:
        self._stopped = True

    @property
    def stopped(self) -> bool:
        return self._stopped

    # --- sim-only helpers --------------------------------------------------------------------------
    def set_light(self, setting: IlluminationSetting) -> None:
        self.light = setting

    def oracle_mask(self, observation: Observation | None = None) -> np.ndarray:
        """Ground-truth semantic mask (garments not yet in a basket) of ``observation``, one of the last frame
        and the last frame taken with nothing held; by default the latter, the scene as the attempt saw it."""
        if self._scene_view is None:
            raise RobotError("observe() first: the oracle mask belongs to an observation")
        if observation is None or observation is self._scene_view[0]:
            return self._scene_view[1]
        if observation is self._last_view[0]:
            return self._last_view[1]
        raise RobotError("the oracle mask is kept for the last frame and the last frame with nothing held only")

    def garment_in_workspace(self) -> bool:
        """Does the scene's last frame (nothing held) show, in truth, a garment pixel with depth inside the workspace?"""
        from graspall.loop import base_points, workspace_mask
        truth = self.oracle_mask()  # raises before any observation
        obs = self._scene_view[0]
        return bool(((truth > 0) & workspace_mask(obs.depth, base_points(obs), self.workspace)).any())

    def _rail(self, s: float) -> None:
        physics = self._step if not self.tw.arm.pinch.empty else self._check_running
        self.tw.arm.move_rail(s, self._paced(physics), self.tw.cfg.world.scene.physics_dt)

    def _check_running(self) -> None:
        if self._stopped:
            raise StoppedError("the robot was stopped; call home() to resume")

    def _step(self) -> None:
        self._check_running()  # a stop takes effect at the next control step, mid-motion
        t0 = time.perf_counter()
        self.tw.arm.hold()
        self.tw.step(self.tw.arm.pinch.main_body())  # the held cloth is the one moving
        self.timing["physics_s"] += time.perf_counter() - t0

    def _timed_settle(self, seconds: float, moving: int | None = None) -> None:
        """Let the world run for ``seconds``; ``moving`` is the cloth in motion (default: the held one)."""
        t0 = time.perf_counter()
        self.tw.settle(seconds, self.tw.arm.pinch.main_body() if moving is None else moving)
        self.timing["physics_s"] += time.perf_counter() - t0

    def _move(self, q: np.ndarray, speed_scale: float | None = None) -> list[list[float]]:
        """Follow the joint path; the cloth is stepped along only while the gripper holds some.

        The arm does not collide with cloth (docs/pybullet_cloth.md), so while nothing is held
        the resting garments cannot be affected by the motion and stepping them would only burn
        time; the path is still timed and recorded as the controller would run it, and a
        ``stop`` still halts it at the next control step.
        """
        self._check_running()
        arm = self.tw.arm
        physics = self._step if not arm.pinch.empty else self._check_running
        scale, arm.speed_scale = arm.speed_scale, speed_scale or arm.speed_scale
        try:
            return arm.move_joints(q, self._paced(physics), self.tw.cfg.world.scene.physics_dt)
        finally:
            arm.speed_scale = scale

    def _paced(self, physics):
        """``physics`` as one control step, paced to the wall clock when ``realtime`` is on."""
        if not self.realtime:
            return physics
        dt = self.tw.cfg.world.scene.physics_dt
        due = time.perf_counter()

        def paced() -> None:
            nonlocal due
            physics()
            due += dt
            time.sleep(max(0.0, due - time.perf_counter()))
        return paced


PLACE_TILTS_DEG = (0.0, 20.0, 35.0, 50.0, 65.0, 80.0, 90.0)  # lowering: top-down first, else leaning outward


def plan_pick(point: np.ndarray, approach_height_m: float, a: ArmConfig,
              q_seed: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | str:
    """Pre-grasp, grasp and lift joints (arm base frame) for the most nearly top-down axis that reaches all
    three; a string saying why when none does."""
    reason = ""
    for tilt in GRASP_TILTS_DEG:
        axis = grasp_direction(point, tilt)
        try:
            above = solve_pointing(point - axis * approach_height_m, axis, q_seed).q
            down = solve_pointing(point + axis * a.grasp_depth_m, axis, above).q
            lift = solve_pointing(point + np.array([0.0, 0.0, a.lift_height_m]), axis, down).q
            return above, down, lift
        except UnreachableError as exc:
            reason = str(exc)
            if "beyond the arm's reach" in reason:
                break
    return f"no grasp within {GRASP_TILTS_DEG[-1]:.0f} degrees of top-down: {reason}"


def plan_place(tub_floor: np.ndarray, heading: np.ndarray, cfg: TrialConfig,
               q_seed: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]] | str:
    """Joints to carry held cloth to a tub and lower it in (arm base frame), or why not.

    ``tub_floor`` is the middle of the tub's floor relative to the carriage where it will stop,
    ``heading`` the (x, y) direction the arm faces now. The carry pose holds the gripper level
    at ``carry_height_m``, ``carry_radius_m`` from the arm's axis that way, so the cloth hangs as
    high as the arm can hold it; over the tub the arm swings to the far side and goes down, as
    nearly top-down as it reaches and still on the far side of the middle, to
    ``release_above_floor_m`` over the floor, so the garment rests in the tub before the fingers
    open. Returns (carry pose, over the tub, the lowering waypoints).
    """
    a, b = cfg.arm, cfg.baskets
    try:
        carry_here = carry_pose(heading, a, q_seed)
        over, *lowering = _lowering_path(tuple(np.round(tub_floor, 6)), a.carry_height_m, b.release_above_floor_m,
                                         b.lower_start_far_m, b.lower_end_far_m)
    except UnreachableError as exc:
        return str(exc)
    return carry_here, over, lowering


CARRY_TILTS_DEG = (90.0, 80.0, 65.0, 50.0)  # from top-down: level first, then as near it as the arm reaches


def carry_pose(heading: np.ndarray, arm: ArmConfig, q_seed: np.ndarray, height_m: float | None = None) -> np.ndarray:
    """Joints that hold the gripper ``arm.carry_height_m`` (or ``height_m``) above the base, ``carry_radius_m`` from
    its axis along ``heading`` (x, y), as near level as the arm reaches there: where a held garment hangs highest;
    UnreachableError if no pose does."""
    d = np.asarray(heading, dtype=np.float64)[:2]
    d = d / max(np.linalg.norm(d), 1e-9)
    z = arm.carry_height_m if height_m is None else height_m
    return solve_grasp(np.array([*(arm.carry_radius_m * d), z]), q_seed, CARRY_TILTS_DEG)[0].q


@functools.lru_cache(maxsize=64)
def _lowering_path(tub_floor: tuple[float, float, float], carry_height_m: float, release_above_floor_m: float,
                   start_far_m: float, end_far_m: float) -> list[np.ndarray]:
    """Joints over the tub's far side (``start_far_m`` from its middle, away from the arm's axis) at the carry
    height, gripper level, then down to the release height ``end_far_m`` from the middle, as nearly top-down
    as the arm reaches (it reaches lowest nearer its axis).

    It depends on the tub's place relative to the carriage only, which is the same for every tub
    the rail stops in front of, so it is solved once (from a fixed seed, so the answer never
    depends on what ran before).
    """
    from sim.robot import HOME_Q
    floor = np.array(tub_floor)
    inward = -floor[:2] / max(np.linalg.norm(floor[:2]), 1e-9)
    heights = np.linspace(carry_height_m, floor[2] + release_above_floor_m, 3)
    towards_far = np.linspace(start_far_m, end_far_m, len(heights))
    path, seed = [], HOME_Q
    for i, (z, far) in enumerate(zip(heights, towards_far)):
        xy = floor[:2] - inward * far
        seed = solve_grasp(np.array([*xy, z]), seed, PLACE_TILTS_DEG if i else tuple(reversed(PLACE_TILTS_DEG)))[0].q
        path.append(seed)
    return path


class OracleSegmenter:
    """Ground-truth masks from the simulator: perception taken out of the loop."""

    def __init__(self, robot: SimRobot):
        self.robot = robot

    def segment(self, observation: Observation, window: Window | None = None, turns: int = 1) -> np.ndarray:
        mask = self.robot.oracle_mask(observation)  # the truth: ``turns`` has nothing to average
        if window is None:
            return mask
        r0, c0, side = window
        return mask[r0:r0 + side, c0:c0 + side]
