"""``graspall.hal.Robot`` over the PyBullet trial world: the simulated RM65-B, camera and baskets.

The grasp loop drives this exactly as it drives the real arm through the bridge. The
light for each scene is chosen by ``set_light``; ``oracle_mask`` gives the ground-truth
segmentation of the last observation (the oracle segmenter).
"""
from __future__ import annotations

import time

import numpy as np

from graspall.hal import Observation, PickResult, PlaceResult, Robot, RobotError, StoppedError, UnknownBasketError
from graspall.imaging import GREY_WEIGHTS, depth_to_mm, mm_to_depth
from sim.depth_sensor import apply_depth_noise
from sim.lighting import IlluminationSetting, record, render_group
from sim.rm65b import GRASP_TILTS_DEG, UnreachableError, grasp_direction, solve_pointing, solve_top_down
from sim.robot import HOME_Q
from sim.trials import TrialWorld


class SimRobot(Robot):
    def __init__(self, trial_world: TrialWorld, rng: np.random.Generator):
        self.tw = trial_world
        self.rng = rng
        self.light: IlluminationSetting | None = None
        self._oracle: np.ndarray | None = None
        self._last_obs: Observation | None = None
        self._stopped = False
        self.timing = {"physics_s": 0.0, "render_s": 0.0, "planning_s": 0.0}
        self.last_lifted: int | None = None  # cloth body the last pick lifted (for the judge)
        self.realtime = False  # pace motion to the wall clock, as the real arm moves (the sim twin's option)

    # --- the interface -----------------------------------------------------------------------------
    @property
    def baskets(self) -> list[str]:
        return [b.name for b in self.tw.baskets]

    @property
    def workspace(self) -> tuple[np.ndarray, np.ndarray]:
        s = self.tw.state.layout.surface
        # The drop patch grown by 0.2 m (garments spread beyond it), but never back over the arm.
        signs = np.array([[-1, -1], [-1, 1], [1, -1], [1, 1]])
        xy = s.to_world(signs * (s.half_size + 0.2))
        corners = np.array([self._to_base(np.array([*p, s.centre[2]])) for p in xy])
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        lo[0] = max(lo[0], 0.12)  # base x points into the furniture: nothing behind the arm's front
        lo[2], hi[2] = lo[2] - 0.1, hi[2] + 0.4  # from just below the surface to well above it
        return lo, hi

    def observe(self) -> Observation:
        if self.light is None:
            raise RobotError("no light set for this scene: call set_light() first")
        t0 = time.perf_counter()
        cam = self.tw.state.camera
        radiance, base = render_group(self.tw.client, cam, [self.light])
        rgb = record(radiance[0], self.tw.cfg.world, self.rng).rgb
        oracle = np.zeros(base.segmentation.shape, np.uint8)
        for g in self.tw.remaining():
            oracle[base.segmentation == g.body] = g.category_id
        self._oracle = oracle
        self.timing["render_s"] += time.perf_counter() - t0
        T_base_cam = self.tw.arm.T_base_world @ cam.T_world_cam
        # Millimetre depth, as an RGB-D sensor delivers it, the dataset stores it and the bridge carries it,
        # with the sensor's noise and holes where the world's config turns them on (as the dataset has them).
        world = self.tw.cfg.world
        depth = apply_depth_noise(base.depth, base.rgb @ GREY_WEIGHTS, cam.intrinsics, world.depth_noise, self.rng)
        depth = mm_to_depth(depth_to_mm(depth))
        self._last_obs = Observation(rgb, depth, cam.intrinsics.copy(), T_base_cam, time.time())
        return self._last_obs

    def pick(self, point_base: np.ndarray, approach_height_m: float = 0.12) -> PickResult:
        self._check_running()
        arm = self.tw.arm
        self.last_lifted = None
        t0 = time.perf_counter()
        plan = self._plan_pick(point_base, approach_height_m)
        if isinstance(plan, str):
            self.timing["planning_s"] += time.perf_counter() - t0
            return PickResult(False, f"unreachable: {plan}")
        above, down, lift = plan
        self.timing["planning_s"] += time.perf_counter() - t0
        path = self._move(above) + self._move(down)
        pinch = arm.close_gripper({g.body: (lambda g=g: g.vertices(self.tw.client)) for g in self.tw.remaining()},
                                  self._step)
        path += self._move(lift)
        if pinch.empty:
            arm.open_gripper(self._step)
            return PickResult(False, "nothing between the fingers", path)
        self.last_lifted = pinch.main_body()
        return PickResult(True, "", path)

    def place(self, basket: str) -> PlaceResult:
        self._check_running()
        if basket not in self.baskets:
            raise UnknownBasketError(f"no basket named '{basket}'; this robot has {self.baskets}")
        arm = self.tw.arm
        if arm.pinch.empty:
            return PlaceResult(False, basket, "nothing held")
        bin_ = self.tw.basket(basket)
        over = self._to_base(bin_.release_point(self.tw.cfg.baskets.carry_above_rim_m))
        into = self._to_base(bin_.release_point(self.tw.cfg.baskets.release_above_rim_m))
        t0 = time.perf_counter()
        try:
            # Over the bin high enough for the hanging cloth to clear the rim, then down into it.
            q_over = solve_top_down(over, arm.q).q
            q_into = solve_top_down(into, q_over).q
        except UnreachableError as exc:
            self.timing["planning_s"] += time.perf_counter() - t0
            arm.open_gripper(self._step)  # it cannot be carried forever: it drops where it is
            return PlaceResult(False, basket, f"basket unreachable: {exc}")
        # Carry high over the arm's own base first, so the hanging cloth clears the bins' rims.
        heading = over[:2] / max(np.linalg.norm(over[:2]), 1e-9)
        try:
            q_via = solve_top_down(np.array([*(0.22 * heading), self.tw.cfg.arm.carry_height_m]), arm.q).q
        except UnreachableError:
            q_via = None
        self.timing["planning_s"] += time.perf_counter() - t0
        if q_via is not None:
            self._move(q_via)
        self._move(q_over)
        self._move(q_into)
        arm.open_gripper(self._step)
        self._timed_settle(self.tw.cfg.settle_after_place_s)
        return PlaceResult(True, basket)

    def home(self) -> None:
        self._stopped = False
        self._move(HOME_Q)

    def stop(self) -> None:
        self._stopped = True

    @property
    def stopped(self) -> bool:
        return self._stopped

    def _plan_pick(self, point: np.ndarray, approach_height_m: float) -> tuple[np.ndarray, ...] | str:
        """Pre-grasp, grasp and lift joints for the most nearly top-down axis that reaches all three."""
        arm, a = self.tw.arm, self.tw.cfg.arm
        reason = ""
        for tilt in GRASP_TILTS_DEG:
            axis = grasp_direction(point, tilt)
            try:
                above = solve_pointing(point - axis * approach_height_m, axis, arm.q).q
                down = solve_pointing(point + axis * a.grasp_depth_m, axis, above).q
                # Lift straight up and a little towards the base, where the arm is strongest.
                radial = np.array([point[0], point[1], 0.0]) / max(np.linalg.norm(point[:2]), 1e-9)
                lift = solve_pointing(point + [0, 0, a.lift_height_m] - 0.1 * radial, axis, down).q
                return above, down, lift
            except UnreachableError as exc:
                reason = str(exc)
                if "beyond the arm's reach" in reason:
                    break
        return f"no grasp within {GRASP_TILTS_DEG[-1]:.0f} degrees of top-down: {reason}"

    # --- sim-only helpers --------------------------------------------------------------------------
    def set_light(self, setting: IlluminationSetting) -> None:
        self.light = setting

    def oracle_mask(self) -> np.ndarray:
        """Ground-truth semantic mask of the last observation (garments not yet in a basket)."""
        if self._oracle is None:
            raise RobotError("observe() first: the oracle mask belongs to an observation")
        return self._oracle

    def garment_in_workspace(self) -> bool:
        """Does the last observation show, in truth, a garment pixel with depth inside the workspace?"""
        from graspall.loop import base_points, workspace_mask
        truth, obs = self.oracle_mask(), self._last_obs
        return bool(((truth > 0) & workspace_mask(obs.depth, base_points(obs), self.workspace)).any())

    def _to_base(self, p_world: np.ndarray) -> np.ndarray:
        return (self.tw.arm.T_base_world @ np.append(p_world, 1.0))[:3]

    def _check_running(self) -> None:
        if self._stopped:
            raise StoppedError("the robot was stopped; call home() to resume")

    def _step(self) -> None:
        self._check_running()  # a stop takes effect at the next control step, mid-motion
        t0 = time.perf_counter()
        self.tw.step()
        self.timing["physics_s"] += time.perf_counter() - t0

    def _timed_settle(self, seconds: float) -> None:
        t0 = time.perf_counter()
        self.tw.settle(seconds)
        self.timing["physics_s"] += time.perf_counter() - t0

    def _move(self, q: np.ndarray) -> list[list[float]]:
        """Follow the joint path; the cloth is stepped along only while the gripper holds some.

        The arm does not collide with cloth (reference facts), so while nothing is held the
        resting garments cannot be affected by the motion and stepping them would only burn
        time; the path is still timed and recorded as the controller would run it, and a
        ``stop`` still halts it at the next control step.
        """
        self._check_running()
        physics = self._step if not self.tw.arm.pinch.empty else self._check_running
        dt = self.tw.cfg.world.scene.physics_dt
        if not self.realtime:
            return self.tw.arm.move_joints(q, physics, dt)
        due = time.perf_counter()

        def paced() -> None:
            nonlocal due
            physics()
            due += dt
            time.sleep(max(0.0, due - time.perf_counter()))
        return self.tw.arm.move_joints(q, paced, dt)


class OracleSegmenter:
    """Ground-truth masks from the simulator: perception taken out of the loop."""

    def __init__(self, robot: SimRobot):
        self.robot = robot

    def segment(self, observation: Observation) -> np.ndarray:
        return self.robot.oracle_mask()
