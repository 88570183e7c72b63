"""The trial world: a settled scene with the arm beside the furniture, baskets behind it, and the judge.

The cell (docs/cell.md): the arm's pedestal rides a rail along the furniture's open edge,
one tub per category stands in a row behind the rail, and garments are laid in the
cell's pick area, the band of the seat or mattress the arm serves from the rail; the
overhead camera looks at that area.
Success judging sits here, with the trial logic, not in the arm: a trial succeeds when
the garment that was lifted is of the basket's category and most of its vertices rest
inside that basket; the judge also reports any other garment the attempt carried off the furniture.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from graspall.protocol import bin_label, bin_of
from sim.baskets import Basket, basket_layout, build_basket
from sim.config import TrialConfig
from sim.robot import SimArm
from sim.scenes import SceneLayout, WorkSurface
from sim.world import Garment, SceneState, World, lies_on_furniture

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
    # Other garments this attempt moved off the furniture, and where: {"garment": category, "basket": the tub
    # holding most of it or None, "inside": its share in that tub, "landed": that share is over
    # baskets.inside_fraction}. The paper's protocol judges the pinched garment only; a sorting cell also
    # answers for these.
    carried: tuple[dict, ...] = ()


class TrialWorld:
    """A ``World`` whose scenes include the arm and the baskets."""

    def __init__(self, cfg: TrialConfig, gui: bool = False):
        self.cfg = cfg
        self.world = World(cfg.world, gui=gui)
        self.state: SceneState | None = None
        self.arm: SimArm | None = None
        self.baskets: list[Basket] = []
        self.placed: set[int] = set()  # cloth bodies that have been put in a basket
        self._steps = 0  # physics steps taken (the resting cloth is checked every few)
        self._check_every = max(1, int(round(cfg.rest.check_every_s / cfg.world.scene.physics_dt)))

    @property
    def client(self):
        return self.world.client

    def close(self) -> None:
        self.world.close()

    def _reachable_patch(self, layout: SceneLayout) -> SceneLayout:
        """The layout with its drop region moved to the cell's drop patch (where an operator lays garments)."""
        T = cell_frame(self.cfg, layout)
        p, shift = self.cfg.pick_area, self.cfg.rail.centre_along_edge_m[layout.scene_type]
        centre = T @ np.array([np.mean(p.drop_reach_m), np.mean(p.drop_across_m) - shift, 0.0, 1.0])
        half = np.array([np.ptp(p.drop_reach_m), np.ptp(p.drop_across_m)]) / 2  # x of the patch runs inward
        yaw = float(np.arctan2(T[1, 0], T[0, 0]))
        surface = WorkSurface(np.array([*centre[:2], layout.surface.centre[2]]), half, yaw)
        return replace(layout, surface=surface)

    def new_scene(self, rng: np.random.Generator, scene_type: str | None = None,
                  categories: list[str] | None = None) -> SceneState:
        """Settle a new scene on the reachable patch, then stand the arm and the baskets beside it."""
        self.state = self.world.build_scene(rng, scene_type, categories, surface_override=self._reachable_patch)
        self.placed, self._steps = set(), 0
        self._off_furniture: set[int] = set()  # garments off the sofa or bed at the last verdict
        T = cell_frame(self.cfg, self.state.layout)
        yaw = float(np.arctan2(T[1, 0], T[0, 0]))
        c, r = self.client, self.cfg.rail
        self.arm = SimArm(c, self.world.workdir, T[:3, 3], yaw, self.cfg.arm.speed_scale, tuple(r.travel_m), r.speed_mps)
        if r.travel_m[1] > r.travel_m[0]:  # the track on the floor, a little longer than the carriage's travel
            half = [0.12, (r.travel_m[1] - r.travel_m[0]) / 2 + 0.12, 0.015]
            mid = T @ np.array([0.0, 0.5 * (r.travel_m[0] + r.travel_m[1]), 0.0, 1.0])
            c.createMultiBody(0, c.createCollisionShape(c.GEOM_BOX, halfExtents=half),
                              c.createVisualShape(c.GEOM_BOX, halfExtents=half, rgbaColor=[0.45, 0.45, 0.48, 1]),
                              basePosition=[mid[0], mid[1], half[2]], baseOrientation=c.getQuaternionFromEuler([0, 0, yaw]))
        self.baskets = basket_layout(list(self.cfg.world.scene.categories), T, self.cfg.baskets)
        for i, b in enumerate(self.baskets):
            build_basket(c, b, BASKET_COLOURS[i % len(BASKET_COLOURS)])
        for g in self.state.garments:
            self.arm.ignore_collisions_with(g.body)
        return self.state

    def step(self, moving: int | None = None) -> None:
        """One physics step; ``moving`` is the cloth body in motion (held or just let go), if any.

        Contact with the furniture is most of a step's cost, and resting cloth is not moved by
        what happens out of its reach, so while a garment moves the others are parked out of the
        simulation or woken by their distance from it (``rest`` in the config), checked every
        ``rest.check_every_s``. They are all put back, as they lay, before anything looks at the
        scene (``wake_all``).
        """
        if moving is not None and self.cfg.rest.park and self._steps % self._check_every == 0:
            self._park_clear_of(moving)
        self._steps += 1
        self.client.stepSimulation()

    def settle(self, seconds: float, moving: int | None = None) -> None:
        for _ in range(int(round(seconds / self.cfg.world.scene.physics_dt))):
            self.step(moving)

    def _park_clear_of(self, moving: int) -> None:
        """Park resting garments more than twice ``rest.clearance_m`` from the moving cloth's bounding box,
        wake parked ones it comes within ``rest.clearance_m`` of (the margin keeps a garment from flickering)."""
        c, clear = self.client, self.cfg.rest.clearance_m
        v = self.garment(moving).vertices(c)
        lo, hi = v.min(axis=0), v.max(axis=0)
        for g in self.state.garments:
            if g.body == moving:
                continue
            w = g.vertices(c)
            gap = float(np.max(np.maximum(lo - w.max(axis=0), w.min(axis=0) - hi)))  # < 0: the boxes overlap
            if g.parked is not None and gap < clear:
                g.unpark(c)
            elif g.parked is None and gap > 2 * clear:
                g.park(c)

    def wake_all(self) -> None:
        """Put every parked garment back where it lay (before the scene is seen, picked from or judged).

        One physics step follows when any was parked: the renderer draws cloth from a copy of its
        vertices that only a step updates, so without it the next frame would miss the garment.
        """
        parked = [g for g in self.state.garments if g.parked is not None]
        for g in parked:
            g.unpark(self.client)
        if parked:
            self.client.stepSimulation()

    def garment(self, body: int) -> Garment:
        return next(g for g in self.state.garments if g.body == body)

    def basket(self, name: str) -> Basket:
        return next(b for b in self.baskets if b.name == name)

    def remaining(self) -> list[Garment]:
        """Garments not yet in a basket."""
        return [g for g in self.state.garments if g.body not in self.placed]

    def judge(self, lifted_body: int | None, basket_name: str | None) -> Outcome:
        """Did the lifted garment land in its own basket? Decided from the cloth's vertices; the garments the
        attempt carried along with it are reported in ``carried``."""
        if lifted_body is None:
            return Outcome(False, "nothing was lifted", None, 0.0)
        self.wake_all()
        return replace(self._judge_lifted(lifted_body, basket_name), carried=self._carried_along(lifted_body))

    def _carried_along(self, lifted_body: int) -> tuple[dict, ...]:
        """Where the garments this attempt moved off the furniture, besides the one it lifted, lie now.

        The pinch anchors one garment, but cloth lying on it or tangled with it can come up with it
        and ride to its tub, or drop on the way. A garment already off the furniture at the last
        verdict (an earlier attempt's, lifted or carried) is not this attempt's doing.
        """
        before, out = self._off_furniture, []
        off = {g.body: v for g in self.state.garments
               if not lies_on_furniture(self.state.layout, v := g.vertices(self.client))}
        self._off_furniture = set(off)
        for g in self.state.garments:
            if g.body == lifted_body or g.body in before or g.body not in off:
                continue
            v = off[g.body]
            share, tub = max((float(b.inside(v).mean()), b.name) for b in self.baskets)
            out.append({"garment": g.category, "basket": tub if share > 0 else None, "inside": round(share, 3),
                        "landed": share > self.cfg.baskets.inside_fraction})
        return tuple(out)

    def _judge_lifted(self, lifted_body: int, basket_name: str | None) -> Outcome:
        g = self.garment(lifted_body)
        inside = 0.0 if basket_name is None else float(self.basket(basket_name).inside(g.vertices(self.client)).mean())
        if g.blown_up(self.client):  # a simulator failure, not the cell's: named apart, still a failed attempt
            return Outcome(False, f"the {g.category} cloth blew up in the simulation", g.category, inside)
        if basket_name is None:
            return Outcome(False, "not placed", g.category, 0.0)
        if basket_name != g.category:
            return Outcome(False, f"a {g.category} was put in the {basket_name} basket", g.category, inside)
        if inside <= self.cfg.baskets.inside_fraction:
            return Outcome(False, f"only {inside:.0%} of the {g.category} landed in its basket", g.category, inside)
        self.placed.add(lifted_body)
        return Outcome(True, "", g.category, inside)


def cell_frame(cfg: TrialConfig, layout: SceneLayout) -> np.ndarray:
    """(4, 4) world pose of the cell frame: the rail's middle at the arm base's height, x into the furniture."""
    ap, a = layout.approach, cfg.arm
    along = np.array([-ap.inward[1], ap.inward[0]])
    origin = ap.edge_point[:2] - ap.inward * a.standoff_m + along * cfg.rail.centre_along_edge_m[layout.scene_type]
    T = np.eye(4)
    T[:2, 0], T[:2, 1] = ap.inward, along
    T[:3, 3] = [*origin, layout.surface.centre[2] + a.base_above_surface_m]
    return T


def served_region(cfg: TrialConfig, scene_type: str) -> tuple[np.ndarray, np.ndarray]:
    """Cell-frame (min, max) corners of the box the loop may choose grasp points from."""
    p, shift = cfg.pick_area, cfg.rail.centre_along_edge_m[scene_type]
    surface_z = -cfg.arm.base_above_surface_m
    lo = np.array([p.reach_m[0], p.across_m[0] - shift, surface_z + p.height_m[0]])
    hi = np.array([p.reach_m[1], p.across_m[1] - shift, surface_z + p.height_m[1]])
    return lo, hi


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
    """Refuse, before any scene is built, a cell whose pick area or tubs the arm cannot serve.

    Checked in the cell frame, where the cell is defined: the served region lies within the
    rail's travel for every scene type and the arm picks at every point of a grid over it
    (near and far edge, low and high, from the home pose); every tub stands within the
    rail's travel and the arm can carry a garment to it and lower it in.
    """
    from graspall.config import ConfigError
    from sim.backend import plan_pick, plan_place
    from sim.baskets import row_positions
    from sim.robot import HOME_Q
    lo_t, hi_t = cfg.rail.travel_m
    for scene_type in cfg.world.scene.types:
        lo, hi = served_region(cfg, scene_type)
        if lo[1] < lo_t - 1e-9 or hi[1] > hi_t + 1e-9:
            raise ConfigError(f"pick_area.across_m: for the {scene_type} the served region runs {lo[1]:.2f} to "
                              f"{hi[1]:.2f} m along the rail (cell y), beyond rail.travel_m {cfg.rail.travel_m}; "
                              "lengthen the rail or narrow the pick area")
    lo, hi = served_region(cfg, cfg.world.scene.types[0])
    for x in np.linspace(lo[0], hi[0], 5):
        for z in np.linspace(lo[2], hi[2], 3):
            plan = plan_pick(np.array([x, 0.0, z]), cfg.protocol.approach_height_m, cfg.arm, HOME_Q)
            if isinstance(plan, str):
                raise ConfigError(f"pick_area.reach_m / height_m: the arm cannot pick at {x:.3f} m in front of the rail, "
                                  f"{z - lo[2] + cfg.pick_area.height_m[0]:+.3f} m above the surface ({plan}); "
                                  f"allowed: a served region the arm reaches, e.g. reach_m within [0.2, 0.43]")
    b = cfg.baskets
    ys = row_positions(list(cfg.world.scene.categories), b)
    if ys[0] < lo_t - 1e-9 or ys[-1] > hi_t + 1e-9:
        raise ConfigError(f"baskets.widths_m / width_m / gap_m: the row of {len(ys)} tub centres runs {ys[0]:.2f} to "
                          f"{ys[-1]:.2f} m along the rail, beyond rail.travel_m {cfg.rail.travel_m}; narrow the tubs "
                          "or lengthen the rail")
    floor = np.array([-b.row_offset_m, 0.0, -b.floor_below_base_m])
    plan = plan_place(floor, np.array([1.0, 0.0]), cfg, HOME_Q)
    if isinstance(plan, str):
        raise ConfigError(_placement_refusal(cfg, floor, plan))


def _placement_refusal(cfg: TrialConfig, floor: np.ndarray, plan: str) -> str:
    """Why the arm cannot carry a garment to a tub and lower it in, naming the keys at fault: the carry pose's
    when the arm cannot hold it, else the tubs'; with the highest carry the rest of the cell allows."""
    from dataclasses import replace
    from sim.backend import carry_pose, plan_place
    from sim.rm65b import UnreachableError
    from sim.robot import HOME_Q
    a, b, ahead = cfg.arm, cfg.baskets, np.array([1.0, 0.0])

    def places(height_m: float) -> bool:
        return not isinstance(plan_place(floor, ahead, replace(cfg, arm=replace(a, carry_height_m=height_m)), HOME_Q), str)
    low, high = 0.0, min(a.carry_height_m, 1.0)  # the arm reaches under 0.8 m from its shoulder
    if places(low):
        while high - low > 0.01:  # the highest carry that still places, to a centimetre
            mid = 0.5 * (low + high)
            low, high = (mid, high) if places(mid) else (low, mid)
        highest = f"a carry_height_m up to {low:.2f} m places garments in these tubs"
    else:
        highest = "no carry_height_m places garments in these tubs"
    try:
        carry_pose(ahead, a, HOME_Q)
    except UnreachableError:
        return (f"arm.carry_height_m / carry_radius_m: the arm cannot carry a garment {a.carry_height_m} m above its "
                f"base, {a.carry_radius_m} m from its axis; allowed: {highest}")
    return (f"baskets.row_offset_m / floor_below_base_m / release_above_floor_m, or arm.carry_height_m (the swing "
            f"over the tub starts at it): the arm cannot lower a garment to {b.release_above_floor_m} m over a tub "
            f"floor {b.floor_below_base_m} m below its base and {b.row_offset_m} m behind the rail ({plan}); "
            f"{highest}")


@dataclass
class Episode:
    """One scene of a trial run: the robot over it, the bin its light was chosen for, its attempt budget."""
    round: int
    scene: int  # scene number within its part (its seed is (cfg.seed, round, bin, scene))
    scene_type: str
    robot: "SimRobot"
    bin: int  # the part's bin, the one its light was chosen for
    budget: int


def schedule_parts(protocol) -> list[tuple[int, int]]:
    """Every (round, bin) of a trial run, in the order a whole run walks them."""
    return [(r, b) for r in range(protocol.rounds) for b in range(len(protocol.bins))]


class TrialSchedule:
    """Which scene comes next, lit for which bin, so that every round gets ``protocol.trials`` attempts per bin.

    A run is made of parts, one per (round, bin): a part's scenes are drawn from the stream
    (seed, round, bin, scene number) and lit for its bin, until that bin has ``trials``
    attempts. Parts depend on nothing but their own stream, so they can run in any number
    of processes and a run gives the same attempts whatever ran them; ``run_sim.py`` and the
    sim twin behind the bridge both walk this schedule, so the same seeds give the same
    scenes, lights and budgets over either path. ``parts`` picks a subset (default: all).
    """

    def __init__(self, tw: TrialWorld, robot_factory: Callable[[TrialWorld, np.random.Generator], "SimRobot"],
                 parts: Sequence[tuple[int, int]] | None = None):
        self.tw, self.cfg, self.robot_factory = tw, tw.cfg, robot_factory
        self.protocol = pr = tw.cfg.protocol
        self.parts = schedule_parts(pr) if parts is None else [tuple(p) for p in parts]
        bad = [p for p in self.parts if not (0 <= p[0] < pr.rounds and 0 <= p[1] < len(pr.bins))]
        if bad:
            raise ValueError(f"parts {bad} are outside the protocol's {pr.rounds} rounds x {len(pr.bins)} bins")
        self._next, self.scene_no = 0, 0
        self.counts = [0] * len(pr.bins)
        self.attempt_no = 0  # attempts counted in the current part

    @property
    def done(self) -> bool:
        return self._next >= len(self.parts)

    @property
    def round(self) -> int:
        return self.parts[self._next][0]

    def next_episode(self) -> Episode | None:
        """Build and light the next scene; ``None`` when every part is complete."""
        from sim.world import SceneSetupError
        cfg, pr = self.cfg, self.protocol
        while not self.done:
            rnd, target = self.parts[self._next]
            if self.counts[target] >= pr.trials:
                self._next, self.scene_no, self.counts, self.attempt_no = self._next + 1, 0, [0] * len(pr.bins), 0
                continue
            rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, rnd, target, self.scene_no]))
            self.scene_no += 1
            try:
                state = self.tw.new_scene(rng)
            except SceneSetupError:
                continue
            robot = self.robot_factory(self.tw, rng)
            setting, lum = light_for_bin(self.tw, *pr.bins[target], rng)
            if bin_of(lum, pr.bins) != target:
                continue  # this scene could not be lit into the part's bin
            robot.set_light(setting)
            budget = min(pr.attempts_per_scene, pr.trials - self.counts[target])
            return Episode(rnd, self.scene_no - 1, state.layout.scene_type, robot, target, budget)
        return None

    def count(self, episode: Episode, luminance: float) -> int:
        """Count one attempt of ``episode``; returns the bin it falls in (its frame's own luminance decides)."""
        b = bin_of(luminance, self.protocol.bins)
        b = episode.bin if b is None else b  # the same light; a removed garment can nudge the mean
        self.counts[b] += 1
        self.attempt_no += 1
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
        return {"success": o.success, "reason": reason, "lifted": o.garment_category, "carried_along": list(o.carried),
                "inside_fraction": o.inside_fraction, "bin": bin_label(self.protocol.bins, b),
                "round": episode.round, "part": bin_label(self.protocol.bins, episode.bin),
                "attempt": self.attempt_no - 1, "scene": episode.scene, "scene_type": episode.scene_type,
                "target": categories[target_id - 1] if target_id > 0 else None}
