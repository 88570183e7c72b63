"""One-garment trial scenes picked with perfect masks: what the placement and held-view benchmarks share.

A scene is drawn from the stream (seed, index), laid in the cell's pick area as the trials lay it,
and lit by a random setting of its own ladder; the oracle's plan (the protocol's strategy on the
simulator's masks) chooses the grasp point, as ``run_sim.py --perception oracle`` would.
"""
from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from sim.config import TrialConfig


@contextmanager
def one_garment_scene(cfg: TrialConfig, seed: int, index: int, category: str) -> Iterator[tuple]:
    """``(trial world, robot, observation)`` of a settled scene holding one ``category`` garment; the world is
    closed when the block ends."""
    from sim.backend import SimRobot
    from sim.lighting import sample_ladder
    from sim.trials import TrialWorld
    tw = TrialWorld(cfg)
    try:
        rng = np.random.default_rng([seed, index])
        tw.new_scene(rng, categories=[category])
        robot = SimRobot(tw, rng)
        ladder = sample_ladder(cfg.world.lighting, rng)
        robot.set_light(ladder[int(rng.integers(len(ladder)))])
        yield tw, robot, robot.observe()
    finally:
        tw.close()


def oracle_pick(cfg: TrialConfig, robot, observation) -> str:
    """Pick the garment where the oracle's plan says; '' when the gripper holds it, else why not."""
    from graspall.grasp import deproject
    from graspall.loop import GraspLoop
    from sim.backend import OracleSegmenter
    names = list(cfg.world.scene.categories)
    _, g = GraspLoop(robot, OracleSegmenter(robot), names, cfg.protocol).plan(observation)
    if g is None:
        return "no grasp point"
    point = deproject(g.u, g.v, observation.depth[g.v, g.u], observation.intrinsics, observation.T_base_cam)
    pick = robot.pick(point, cfg.protocol.approach_height_m)
    return "" if pick.holding else (pick.reason or "nothing held")


def along_long_axis(vertices: np.ndarray) -> np.ndarray:
    """Each of the (V, 3) vertices' place (m) along the principal axis of them all seen from above, about their
    mean: a garment's length, whichever way it lies."""
    centred = vertices[:, :2] - vertices[:, :2].mean(axis=0)
    return centred @ np.linalg.eigh(np.cov(centred.T))[1][:, -1]


def pick_along(cfg: TrialConfig, tw, robot, share: float) -> str:
    """Pick the garment at its top-layer vertex ``share`` of the way along its long axis (the principal axis of
    its vertices seen from above; 0 and 1 are its ends), in place of the oracle's plan; '' when the gripper
    holds it, else why not."""
    v = tw.state.garments[0].vertices(tw.client)
    along = along_long_axis(v)
    target = along.min() + share * np.ptp(along)
    near = np.argsort(np.abs(along - target))[:8]
    top = near[np.argmax(v[near, 2])]  # the upper layer where the garment is folded
    pick = robot.pick(tw.arm.to_cell(v[top]), cfg.protocol.approach_height_m)
    return "" if pick.holding else (pick.reason or "nothing held")
