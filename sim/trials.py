"""The trial world: a settled scene with the arm beside the furniture, baskets behind it, and the judge.

Garments are dropped on a patch of the seat or mattress next to the furniture's open
edge, where the arm can reach them top-down; the overhead camera looks at that patch.
Success judging sits here, with the trial logic, not in the arm: a trial succeeds when
the garment that was lifted is of the basket's category and most of its vertices rest
inside that basket.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from graspall.trials import bin_label
from sim.baskets import Basket, basket_layout, build_basket
from sim.config import TrialConfig
from sim.robot import SimArm
from sim.scenes import SceneLayout, WorkSurface
from sim.world import Garment, SceneState, World

if TYPE_CHECKING:
    from sim.backend import SimRobot
    from sim.lighting import IlluminationSetting

BASKET_COLOURS = [(0.75, 0.55, 0.3), (0.3, 0.5, 0.75), (0.55, 0.7, 0.35), (0.7, 0.35, 0.35), (0.6, 0.45, 0.7),
                  (0.8, 0.7, 0.3), (0.35, 0.65, 0.65), (0.5, 0.5, 0.5), (0.75, 0.45, 0.6)]


@dataclass
class Outcome:
    success: bool
    reason: str
    garment_category: str | None
    inside_fraction: float


class TrialWorld:
    """A ``World`` whose scenes include the arm and the baskets."""

    def __init__(self, cfg: TrialConfig, gui: bool = False):
        self.cfg = cfg
        self.world = World(cfg.world, gui=gui)
        self.state: SceneState | None = None
        self.arm: SimArm | None = None
        self.baskets: list[Basket] = []
        self.placed: set[int] = set()  # cloth bodies that have been put in a basket

    @property
    def client(self):
        return self.world.client

    def close(self) -> None:
        self.world.close()

    def _reachable_patch(self, layout: SceneLayout) -> SceneLayout:
        ap = layout.approach
        centre_xy = ap.edge_point[:2] + ap.inward * self.cfg.patch_inset_m
        yaw = float(np.arctan2(ap.inward[1], ap.inward[0]))
        surface = WorkSurface(np.array([*centre_xy, layout.surface.centre[2]]),
                              np.array(self.cfg.patch_half_m)[::-1], yaw)  # x of the patch runs inward
        return replace(layout, surface=surface)

    def new_scene(self, rng: np.random.Generator, scene_type: str | None = None,
                  categories: list[str] | None = None) -> SceneState:
        """Settle a new scene on the reachable patch, then stand the arm and the baskets beside it."""
        self.state = self.world.build_scene(rng, scene_type, categories, surface_override=self._reachable_patch)
        self.placed = set()
        ap, a = self.state.layout.approach, self.cfg.arm
        base_xy = ap.edge_point[:2] - ap.inward * a.standoff_m
        base_z = self.state.layout.surface.centre[2] + a.base_above_surface_m
        yaw = float(np.arctan2(ap.inward[1], ap.inward[0]))
        c = self.client
        pedestal = c.createMultiBody(0, c.createCollisionShape(c.GEOM_BOX, halfExtents=[0.08, 0.08, base_z / 2]),
                                     c.createVisualShape(c.GEOM_BOX, halfExtents=[0.08, 0.08, base_z / 2],
                                                         rgbaColor=[0.3, 0.3, 0.32, 1]),
                                     basePosition=[*base_xy, base_z / 2])
        self.arm = SimArm(c, self.world.workdir, np.array([*base_xy, base_z]), yaw, a.speed_scale)
        self.baskets = basket_layout(list(self.cfg.world.scene.categories), self.arm.T_world_base, self.cfg.baskets)
        for i, b in enumerate(self.baskets):
            build_basket(c, b, BASKET_COLOURS[i % len(BASKET_COLOURS)])
        for g in self.state.garments:
            self.arm.ignore_collisions_with(g.body)
            # The pedestal is part of the robot: robot-cloth contact is off for all of it, as for the arm.
            c.setCollisionFilterPair(pedestal, g.body, -1, -1, 0)
        return self.state

    def step(self) -> None:
        self.client.stepSimulation()

    def settle(self, seconds: float) -> None:
        for _ in range(int(round(seconds / self.cfg.world.scene.physics_dt))):
            self.client.stepSimulation()

    def garment(self, body: int) -> Garment:
        return next(g for g in self.state.garments if g.body == body)

    def basket(self, name: str) -> Basket:
        return next(b for b in self.baskets if b.name == name)

    def remaining(self) -> list[Garment]:
        """Garments not yet in a basket."""
        return [g for g in self.state.garments if g.body not in self.placed]

    def judge(self, lifted_body: int | None, basket_name: str | None) -> Outcome:
        """Did the lifted garment land in its own basket? Decided from the cloth's vertices."""
        if lifted_body is None:
            return Outcome(False, "nothing was lifted", None, 0.0)
        g = self.garment(lifted_body)
        if basket_name is None:
            return Outcome(False, "not placed", g.category, 0.0)
        inside = float(self.basket(basket_name).inside(g.vertices(self.client)).mean())
        if basket_name != g.category:
            return Outcome(False, f"a {g.category} was put in the {basket_name} basket", g.category, inside)
        if inside <= self.cfg.baskets.inside_fraction:
            return Outcome(False, f"only {inside:.0%} of the {g.category} landed in its basket", g.category, inside)
        self.placed.add(lifted_body)
        return Outcome(True, "", g.category, inside)


def light_for_bin(tw: TrialWorld, low: float, high: float, rng: np.random.Generator,
                  tries: int = 4) -> tuple["IlluminationSetting", float]:
    """A light setting whose frame of the current scene falls in the luminance bin [low, high).

    Ladders are sampled and rendered (as the dataset is) until one image lands in the bin;
    the setting nearest the bin's middle wins. If none does, the nearest is returned and
    its real luminance decides which bin the attempt counts in.
    """
    from sim.lighting import record, render_group, sample_ladder
    best, best_gap = None, np.inf
    mid = 0.5 * (low + high)
    for _ in range(tries):
        ladder = sample_ladder(tw.cfg.world.lighting, rng)
        radiance, _ = render_group(tw.client, tw.state.camera, ladder)
        for setting, r in zip(ladder, radiance):
            lum = record(r, tw.cfg.world, rng).luminance
            gap = abs(lum - mid) if low <= lum < high else abs(lum - mid) + 1000.0
            if gap < best_gap:
                best, best_gap, best_lum = setting, gap, lum
        if best_gap < 1000.0:
            break
    return best, best_lum


def preflight(cfg: TrialConfig) -> None:
    """Refuse, before any scene is built, a layout whose baskets or drop patch the arm cannot reach.

    Checked in the arm's base frame, where the layout is defined: every basket's carry and
    release points, and the corners of the drop patch at the surface height.
    """
    from graspall.config import ConfigError
    from sim.baskets import basket_layout
    from sim.robot import HOME_Q
    from sim.rm65b import UnreachableError, solve_grasp, solve_top_down
    a, b = cfg.arm, cfg.baskets
    base = np.eye(4)
    base[2, 3] = 1.0  # any height: only the rim's offset below the base matters
    for bin_ in basket_layout(list(cfg.world.scene.categories), base, b):
        for name, above in (("carry", b.carry_above_rim_m), ("release", b.release_above_rim_m)):
            p = bin_.release_point(above) - base[:3, 3]
            try:
                solve_top_down(p, HOME_Q)
            except UnreachableError as exc:
                raise ConfigError(f"baskets: the {bin_.name} basket's {name} point {np.round(p, 3).tolist()} m "
                                  f"(base frame) is out of the arm's reach; bring baskets.inner_radius_m / "
                                  f"outer_radius_m or rim_below_base_m closer ({exc})") from None
    near = a.standoff_m + cfg.patch_inset_m - cfg.patch_half_m[1]
    far = a.standoff_m + cfg.patch_inset_m + cfg.patch_half_m[1]
    for x in (near, far):
        for y in (-cfg.patch_half_m[0], cfg.patch_half_m[0]):
            p = np.array([x, y, -a.base_above_surface_m])
            try:
                solve_grasp(p, HOME_Q)
            except UnreachableError:
                raise ConfigError(f"patch_half_m / patch_inset_m: the drop patch corner {np.round(p, 3).tolist()} m "
                                  "(base frame) is out of the arm's reach; garments there could never be grasped") from None


@dataclass
class Episode:
    """One scene of a trial run: the robot over it, the bin its light was chosen for, its attempt budget."""
    round: int
    scene: int  # scene number within the round (its seed is (cfg.seed, round, scene))
    scene_type: str
    robot: "SimRobot"
    bin: int
    budget: int


class TrialSchedule:
    """Which scene comes next, lit for which bin, so that every round gets ``cfg.trials`` attempts per bin.

    ``run_sim.py`` and the sim twin behind the bridge both walk this schedule, so the same
    seeds give the same scenes, lights and budgets over either path. A round's scenes
    depend only on (seed, round, scene number), so ``rounds`` may pick a subset: the
    benchmark runs each round in its own process and gets the rounds a whole run would.
    """

    def __init__(self, tw: TrialWorld, robot_factory: Callable[[TrialWorld, np.random.Generator], "SimRobot"],
                 rounds: Sequence[int] | None = None):
        self.tw, self.cfg, self.robot_factory = tw, tw.cfg, robot_factory
        self.rounds = list(range(self.cfg.rounds)) if rounds is None else list(rounds)
        bad = [r for r in self.rounds if not 0 <= r < self.cfg.rounds]
        if bad:
            raise ValueError(f"rounds {bad} are outside the config's {self.cfg.rounds} rounds")
        self._next_round, self.scene_no = 0, 0
        self.counts = [0] * len(self.cfg.bins)

    @property
    def done(self) -> bool:
        return self._next_round >= len(self.rounds)

    @property
    def round(self) -> int:
        return self.rounds[self._next_round]

    def next_episode(self) -> Episode | None:
        """Build and light the next scene; ``None`` when every round is complete."""
        from graspall.trials import bin_of
        from sim.world import SceneSetupError
        cfg = self.cfg
        while not self.done:
            if min(self.counts) >= cfg.trials:
                self._next_round, self.scene_no, self.counts = self._next_round + 1, 0, [0] * len(cfg.bins)
                continue
            target = int(np.argmin(self.counts))
            rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, self.round, self.scene_no]))
            self.scene_no += 1
            try:
                state = self.tw.new_scene(rng)
            except SceneSetupError:
                continue
            robot = self.robot_factory(self.tw, rng)
            setting, lum = light_for_bin(self.tw, *cfg.bins[target], rng)
            measured = bin_of(lum, cfg.bins)
            if measured is None or self.counts[measured] >= cfg.trials:
                continue  # this scene cannot be lit into a bin that still needs attempts
            robot.set_light(setting)
            budget = min(cfg.attempts_per_scene, cfg.trials - self.counts[measured])
            return Episode(self.round, self.scene_no - 1, state.layout.scene_type, robot, measured, budget)
        return None

    def count(self, episode: Episode, luminance: float) -> int:
        """Count one attempt of ``episode``; returns the bin it falls in (its frame's own luminance decides)."""
        from graspall.trials import bin_of
        b = bin_of(luminance, self.cfg.bins)
        b = episode.bin if b is None else b  # the same light; a removed garment can nudge the mean
        self.counts[b] += 1
        return b

    def judge(self, episode: Episode, luminance: float, holding: bool, placed: bool, basket: str | None,
              pixel: Sequence[int] | None = None) -> dict | None:
        """Count and judge one attempt the loop reported; ``None`` when it is not an attempt at all.

        ``basket`` is None when the segmentation showed nothing to grasp. That is an attempt
        (a failed one) while a garment is still in view of the workspace, and the end of the
        scene, not counted, once every garment is in a basket or out of reach: failures stay
        in the denominator, a cleared scene adds nothing to it. ``target`` is the true
        category under the chosen pixel (None for background), for per-category success.
        """
        robot = episode.robot
        truth = robot.oracle_mask()
        if pixel is not None and not (0 <= pixel[0] < truth.shape[1] and 0 <= pixel[1] < truth.shape[0]):
            raise ValueError(f"pixel {list(pixel)} is outside the {truth.shape[1]} x {truth.shape[0]} frame")
        if basket is None and not robot.garment_in_workspace():
            return None
        b = self.count(episode, luminance)
        o = self.tw.judge(robot.last_lifted if holding else None, basket if placed else None)
        reason = o.reason if basket is not None else "the segmentation showed no garment, though one was left"
        target_id = int(truth[pixel[1], pixel[0]]) if pixel is not None else 0
        categories = self.cfg.world.scene.categories
        return {"success": o.success, "reason": reason, "lifted": o.garment_category,
                "inside_fraction": o.inside_fraction, "bin": bin_label(self.cfg.bins, b),
                "round": episode.round, "scene": episode.scene, "scene_type": episode.scene_type,
                "target": categories[target_id - 1] if target_id > 0 else None}
