"""Grasping and placing physically: a pick on a garment lifts it, a pick on bare furniture lifts nothing,
the wrong basket scores a failure, an unreachable grasp is a failed attempt; the loop and run_sim's checks."""
from __future__ import annotations

import numpy as np
import pytest

from graspall.grasp import deproject, depth_optimal, lifted_votes
from graspall.loop import NOTHING_SEEN, GraspLoop
from sim.backend import OracleSegmenter, SimRobot
from sim.config import TrialConfig, validate_trials
from sim.lighting import sample_ladder
from sim.trials import Episode, TrialSchedule, TrialWorld
from graspall.protocol import TrialProtocol

APPROACH = TrialProtocol().approach_height_m  # the protocol's pre-grasp hover


def _cfg(flat: bool = True, **pick_area) -> TrialConfig:
    """A small trial world; ``flat`` garments land unfolded and barely tilted, ``pick_area`` overrides its keys."""
    cfg = TrialConfig()
    cfg.world.camera.size = 128
    cfg.world.scene.settle_max_s = 1.0
    if flat:
        cfg.world.scene.fold_probability = 0.0
        cfg.world.scene.max_tilt_deg = 10.0
    for key, value in pick_area.items():
        setattr(cfg.pick_area, key, value)
    return validate_trials(cfg)


@pytest.fixture(scope="module")
def tw():
    t = TrialWorld(_cfg())
    yield t
    t.close()


def _robot(tw, seed: int, categories: list[str], scene_type: str = "sofa") -> SimRobot:
    rng = np.random.default_rng(seed)
    tw.new_scene(rng, scene_type=scene_type, categories=categories)
    robot = SimRobot(tw, rng)
    robot.set_light(sample_ladder(tw.cfg.world.lighting, rng)[0])
    return robot


def _oracle_point(robot: SimRobot):
    obs = robot.observe()
    g = depth_optimal(robot.oracle_mask(), obs.depth, 50)
    return g, deproject(g.u, g.v, obs.depth[g.v, g.u], obs.intrinsics, obs.T_base_cam)


def test_pick_at_the_oracle_point_lifts_the_garment_and_its_basket_takes_it(tw):
    robot = _robot(tw, 1, ["sock"])
    sock = tw.state.garments[0]
    z0 = sock.vertices(tw.client)[:, 2].mean()
    g, point = _oracle_point(robot)
    result = robot.pick(point, APPROACH)
    assert result.holding, result.reason
    assert robot.last_lifted == sock.body
    lift = tw.cfg.arm.lift_height_m
    assert sock.vertices(tw.client)[:, 2].mean() > z0 + lift / 3, "the sock did not come up with the gripper"
    robot.place("sock")
    outcome = tw.judge(robot.last_lifted, "sock")
    assert outcome.success, outcome.reason
    assert outcome.inside_fraction > 0.5


def test_a_look_while_holding_leaves_the_scenes_frames_and_truth_alone(tw):
    """The loop's look after the lift is a frame of its own: it draws no noise from the scene's stream (the
    scene's frames draw the same noise with the look on or off), the judge still reads the scene's truth,
    and the lifted cloth's votes name the garment held."""
    robot = _robot(tw, 1, ["sock"])
    sock = tw.state.garments[0]
    obs = robot.observe()
    scene = robot.oracle_mask()
    g = depth_optimal(scene, obs.depth, 50)
    assert robot.pick(deproject(g.u, g.v, obs.depth[g.v, g.u], obs.intrinsics, obs.T_base_cam), APPROACH).holding
    state = robot.rng.bit_generator.state
    held = robot.observe()
    assert robot.rng.bit_generator.state == state
    assert robot.oracle_mask() is scene
    votes = lifted_votes(scene, obs.depth, robot.oracle_mask(held), held.depth, TrialProtocol().lift_look_rise_m)
    assert int(np.argmax(votes)) == sock.category_id and votes.sum() >= TrialProtocol().lift_look_min_px, votes
    robot.place("sock")


def test_pick_on_bare_furniture_lifts_nothing(tw):
    robot = _robot(tw, 2, ["sock"])
    obs = robot.observe()
    mask = robot.oracle_mask()
    v, u = np.nonzero(mask)
    cv, cu = int(v.mean()), int(u.mean())
    ys, xs = np.nonzero(mask == 0)
    # A bare patch pixel near the sock but well clear of it (>= 12 px from any garment pixel).
    from scipy.ndimage import distance_transform_edt
    clear = distance_transform_edt(mask == 0) >= 12
    cand = []
    for y, x in zip(ys, xs):
        if clear[y, x]:
            p = deproject(x, y, obs.depth[y, x], obs.intrinsics, obs.T_base_cam)
            lo, hi = robot.workspace
            if np.all(p >= lo + [0.03, 0.03, 0.0]) and np.all(p <= hi - [0.03, 0.03, 0.0]):  # well inside what it serves
                cand.append((abs(y - cv) + abs(x - cu), p))
    assert cand, "no bare, reachable furniture pixel near the sock"
    point = min(cand, key=lambda c: c[0])[1]
    z0 = tw.state.garments[0].vertices(tw.client)[:, 2].mean()
    result = robot.pick(point, APPROACH)
    assert not result.holding and result.reason == "nothing between the fingers"
    assert abs(tw.state.garments[0].vertices(tw.client)[:, 2].mean() - z0) < 0.02
    assert not tw.judge(robot.last_lifted, "sock").success


def test_placing_in_the_wrong_basket_is_a_failure(tw):
    robot = _robot(tw, 1, ["sock"])
    _, point = _oracle_point(robot)
    assert robot.pick(point, APPROACH).holding
    robot.place("hat")
    outcome = tw.judge(robot.last_lifted, "hat")
    assert not outcome.success and "a sock was put in the hat basket" in outcome.reason


def test_unreachable_grasp_is_a_failed_attempt_not_a_crash(tw):
    robot = _robot(tw, 3, ["sock"])
    result = robot.pick(np.array([1.5, 0.0, 0.0]), APPROACH)
    assert not result.holding and result.reason.startswith("unreachable")


def test_unknown_basket_is_refused(tw):
    from graspall.hal import UnknownBasketError
    robot = _robot(tw, 3, ["sock"])
    with pytest.raises(UnknownBasketError, match="no basket named 'cape'"):
        robot.place("cape")


def _judged_run(tw, robot, segmenter, max_attempts=3):
    """Run the loop on the current scene with the trial schedule's judge; (attempts, verdicts)."""
    schedule = TrialSchedule(tw, SimRobot)
    ep = Episode(0, 0, tw.state.layout.scene_type, robot, 0, max_attempts)
    loop = GraspLoop(robot, segmenter, list(tw.cfg.world.scene.categories), max_attempts=max_attempts)
    verdicts = []
    attempts = loop.run(lambda a: verdicts.append(schedule.judge(ep, a.luminance, a.holding, a.placed, a.basket,
                                                                 a.pixel)))
    return attempts, verdicts, schedule


def test_grasp_loop_with_the_oracle_clears_a_scene(tw):
    robot = _robot(tw, 1, ["sock"])
    attempts, verdicts, schedule = _judged_run(tw, robot, OracleSegmenter(robot))
    assert attempts[0].basket == "sock" and verdicts[0]["success"] and verdicts[0]["target"] == "sock"
    assert len(attempts) == 2 and attempts[1].reason == NOTHING_SEEN, "once the sock is in its basket nothing is left"
    assert verdicts[1] is None, "the look at a cleared scene is not an attempt"
    assert sum(schedule.counts) == 1


class _Blind:
    def segment(self, observation, window=None, turns=1):
        return np.zeros(observation.depth.shape, np.uint8)


def test_a_model_that_sees_nothing_while_a_garment_lies_there_fails_the_attempt(tw):
    robot = _robot(tw, 1, ["sock"])
    attempts, verdicts, schedule = _judged_run(tw, robot, _Blind())
    assert len(attempts) == 1 and attempts[0].reason == NOTHING_SEEN
    assert verdicts[0] is not None and not verdicts[0]["success"], "a missed garment must stay in the denominator"
    assert "no garment" in verdicts[0]["reason"] and sum(schedule.counts) == 1


@pytest.mark.parametrize("args,message", [
    (["--strategy", "random"], "strategy"),
    (["--trials", "0"], "trials"),
    (["--perception", "/no/such/checkpoint.pt"], "does not exist"),
    (["--namer", "/no/such/namer.pt"], "--namer: checkpoint /no/such/namer.pt does not exist"),
    (["--namer", "checkpoints/graspall.pt"], "--namer: "),  # a segmentation checkpoint is no namer
    (["--set", "arm.carry_hieght_m=0.65"], "carry_hieght_m"),  # a mistyped key, refused as in the file
    (["--set", "arm.carry_radius_m=2"], "arm.carry_radius_m"),  # validated as the file is
])
def test_run_sim_refuses_bad_input_before_running(args, message, capsys, tmp_path):
    import run_sim
    assert run_sim.main(args + ["--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_gui_without_a_display_is_a_clear_error(tmp_path, capsys, monkeypatch):
    import run_sim
    monkeypatch.delenv("DISPLAY", raising=False)
    assert run_sim.main(["--gui", "--perception", "oracle", "--trials", "1", "--rounds", "1", "--out", str(tmp_path / "o")]) == 2
    assert "needs a display" in capsys.readouterr().err


def test_run_sim_defaults_to_the_shipped_checkpoint_and_runs_trials_with_it_from_any_folder(reference_trials):
    """The reference run is ``python /path/to/run_sim.py --out out`` from a newcomer's folder (tests/conftest.py)."""
    import json
    from pathlib import Path

    import run_sim
    assert run_sim.DEFAULT_CHECKPOINT == "checkpoints/graspall.pt"
    summary = json.loads((reference_trials / "summary.json").read_text())  # written into that folder's out/
    assert Path(summary["perception"]).resolve() == (Path(run_sim.__file__).parent / "checkpoints/graspall.pt").resolve()
    assert sum(b["attempts"] for b in summary["per_bin"].values()) == 3


def test_an_unwritable_out_is_refused_before_any_trial(tmp_path, capsys):
    import run_sim
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert run_sim.main(["--perception", "oracle", "--out", str(blocker / "out")]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and str(blocker / "out") in err


def test_run_trials_refuses_an_unwritable_record_folder_before_any_scene(tmp_path, monkeypatch):
    """The library call (each worker's part) checks its record folder first, as run_sim.py does: a folder
    that cannot be made fails before a scene is built, not after the first attempt's simulation."""
    import sim.trials
    from graspall.config import load_config
    from sim.run import run_trials

    def no_world(*_a, **_k):
        raise AssertionError("a world was built before the record folder was checked")
    monkeypatch.setattr(sim.trials, "TrialWorld", no_world)
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    cfg = load_config(TrialConfig, "configs/sim_trials.yaml")
    with pytest.raises(OSError, match="record"):
        run_trials(cfg, blocker / "record", quiet=True)


def test_any_number_of_workers_gives_the_same_attempts(tmp_path, reference_trials):
    import run_sim
    args = ["--trials", "1", "--rounds", "1", "--workers", "2", "--out", str(tmp_path / "two")]
    assert run_sim.main(args) == 0
    one, two = ((d / "attempts.csv").read_text() for d in (reference_trials, tmp_path / "two"))
    assert one == two and one.count("\n") == 4  # a header and the three parts' attempts


def test_a_checkpoint_for_other_categories_is_refused_before_running(tmp_path, capsys):
    import torch

    import run_sim
    from graspall.model import read_checkpoint
    payload = read_checkpoint("checkpoints/graspall.pt")
    payload["categories"] = ["top", "trousers", "brief", "skirt", "sock", "glove", "hat", "tie", "cape"]
    torch.save(payload, tmp_path / "other.pt")
    assert run_sim.main(["--perception", str(tmp_path / "other.pt"), "--out", str(tmp_path / "o")]) == 2
    assert "cape" in capsys.readouterr().err and not (tmp_path / "o").exists()
