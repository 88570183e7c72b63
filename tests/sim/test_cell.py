"""The sorting cell physically: a top lowered into its tub lands there, a pinch lifts only the garment it
meets (a coarse one too, where no vertex lies between the pads), a garment carried along with the held one
is reported where it ends up, the arm keeps to its commanded joints,
the loop never chooses a point the arm does not serve, and a cell the arm cannot serve is refused."""
from __future__ import annotations

import numpy as np
import pytest

from graspall.config import ConfigError
from graspall.grasp import deproject, depth_optimal
from graspall.loop import GraspLoop, base_points
from graspall.protocol import TrialProtocol
from sim.backend import OracleSegmenter
from sim.config import TrialConfig, validate_trials
from sim.robot import jaw_contact
from sim.trials import TrialWorld, preflight
from sim.world import crossing_pairs, lies_on_furniture

from .test_trials import _cfg, _oracle_point, _robot  # one small trial world and scene helper for the trial tests

APPROACH = TrialProtocol().approach_height_m


@pytest.fixture(scope="module")
def tw():
    t = TrialWorld(_cfg(flat=False))
    yield t
    t.close()


@pytest.mark.parametrize("scene_type,seed", [("sofa", 11), ("bed", 12)])
def test_a_top_lowered_into_its_tub_lands_there(tw, scene_type, seed):
    robot = _robot(tw, seed, ["top"], scene_type)
    obs = robot.observe()
    loop = GraspLoop(robot, OracleSegmenter(robot), list(tw.cfg.world.scene.categories))
    _, g = loop.plan(obs)
    point = deproject(g.u, g.v, obs.depth[g.v, g.u], obs.intrinsics, obs.T_base_cam)
    assert robot.pick(point, APPROACH).holding
    top = tw.state.garments[0]
    assert robot.place("top").released
    outcome = tw.judge(robot.last_lifted, "top")
    assert outcome.success and outcome.inside_fraction > 0.5, outcome.reason
    assert tw.basket("top").inside(top.vertices(tw.client)).mean() > 0.5  # the judge's verdict, from the cloth


@pytest.fixture
def stacked():
    """A top stacked on a pair of trousers (a tiny drop patch), with the robot over them. Settled at the full step
    throughout, as scenes were before stacked garments fell at finer steps: on this seed the top's cloth then lies
    partly through the trousers' (so the pair comes up together, what the judge's report of garments carried
    along is tested on); the finer fall does not lay this pair without crossing within the layouts it may try."""
    cfg = _cfg(flat=False, drop_reach_m=[0.31, 0.32], drop_across_m=[-0.01, 0.01])
    cfg.world.scene.stacked_fall_substeps, cfg.world.scene.reject_crossing_cloth = 1, False
    t = TrialWorld(cfg)
    try:
        robot = _robot(t, 5, ["trousers", "top"], "sofa")
        lower, upper = t.state.garments
        assert crossing_pairs(t.client, [lower, upper]), "the pair no longer crosses: the carried-along tests lose their case"
        yield t, robot, lower, upper, t.arm.to_cell(lower.vertices(t.client)), t.arm.to_cell(upper.vertices(t.client))
    finally:
        t.close()


def test_a_pinch_on_a_garment_lying_on_another_lifts_only_the_upper_one(stacked):
    t, robot, lower, upper, lo_v, up_v = stacked
    # A point of the upper garment with the lower one right beneath it, within the served region.
    ws_lo, ws_hi = robot.workspace
    served = np.all((up_v >= ws_lo) & (up_v <= ws_hi), axis=1)
    def over_the_lower(p: np.ndarray) -> bool:  # the lower garment right beneath, and nowhere higher around it
        d = np.linalg.norm(lo_v[:, :2] - p[:2], axis=1)
        return bool((d < 0.015).any() and (lo_v[d < 0.06, 2] < p[2] - 0.003).all())
    near = np.array([over_the_lower(p) for p in up_v])
    candidates = np.nonzero(served & near)[0]
    assert candidates.size, "the scene does not stack the top on the trousers"
    point = up_v[candidates[np.argmax(up_v[candidates, 2])]]
    z_lower = lower.vertices(t.client)[:, 2].copy()
    result = robot.pick(point, APPROACH)
    assert result.holding and robot.last_lifted == upper.body
    assert set(t.arm.pinch.vertices) == {upper.body}, "only the garment the fingers met is held"
    rose = lower.vertices(t.client)[:, 2] - z_lower
    assert np.median(rose) < 0.02, "the garment underneath stayed where it lay"


def _bare_point_of_the_lower(robot, lo_v: np.ndarray, up_v: np.ndarray) -> np.ndarray:
    """A served point of the lower garment that the upper one does not cover, as near the upper one as there is."""
    ws_lo, ws_hi = robot.workspace
    bare = np.array([np.linalg.norm(up_v[:, :2] - p[:2], axis=1).min() > 0.05 for p in lo_v])
    served = np.all((lo_v >= ws_lo) & (lo_v <= ws_hi), axis=1)
    candidates = np.nonzero(bare & served)[0]
    assert candidates.size, "no bare part of the trousers to pinch"
    return lo_v[candidates[np.argmin(np.linalg.norm(lo_v[candidates, :2] - up_v[:, :2].mean(0), axis=1))]]


def test_a_garment_carried_along_with_the_one_lifted_is_reported_where_it_ends_up(stacked):
    # The pinch takes the trousers where the top, its cloth partly through theirs, does not cover them.
    t, robot, lower, upper, lo_v, up_v = stacked
    assert robot.pick(_bare_point_of_the_lower(robot, lo_v, up_v), APPROACH).holding and robot.last_lifted == lower.body
    assert robot.place("trousers").released
    outcome = t.judge(robot.last_lifted, "trousers")
    v = upper.vertices(t.client)
    assert not lies_on_furniture(t.state.layout, v), "the scene no longer carries the top along with the trousers"
    (carried,) = outcome.carried
    assert carried["garment"] == "top"
    share = {b.name: float(b.inside(v).mean()) for b in t.baskets}
    where = max(share, key=share.get)
    assert carried["basket"] == (where if share[where] > 0 else None)
    assert carried["inside"] == pytest.approx(share[where], abs=1e-3)
    assert t.judge(robot.last_lifted, "trousers").carried == (), "each garment carried along is reported once"


def test_two_garments_set_down_lie_on_the_furniture_again(stacked):
    t, robot, lower, upper, lo_v, up_v = stacked
    z_upper = upper.vertices(t.client)[:, 2].copy()
    assert robot.pick(_bare_point_of_the_lower(robot, lo_v, up_v), APPROACH).holding
    assert (upper.vertices(t.client)[:, 2] - z_upper > 0.03).mean() > 0.2, "the top does not come up with the trousers"
    robot.set_down()
    robot.home()
    assert t.arm.pinch.empty
    for g in (lower, upper):
        assert lies_on_furniture(t.state.layout, g.vertices(t.client)), f"the {g.category} is not back on the sofa"
    assert t.judge(None, None).carried == ()


@pytest.mark.parametrize("category,seed", [("sock", 1), ("trousers", 3)])
def test_the_arm_keeps_to_its_commanded_joints_while_its_pads_press_the_seat_and_it_carries_cloth(tw, category, seed):
    # A real arm is stiff: neither the seat under its pads nor a hanging garment moves its joints. Simulated,
    # the seat used to push the wrist 0.02-0.12 rad off its command as the jaw closed, and the anchored
    # cloth was yanked back with it at the next command.
    robot = _robot(tw, seed, [category])
    arm, strayed, step = tw.arm, [], tw.step

    def step_and_look(moving=None) -> None:
        step(moving)
        q = np.array([tw.client.getJointState(arm.body, j)[0] for j in arm.arm_joints])
        strayed.append(float(np.abs(q - arm.q).max()))

    tw.step = step_and_look
    try:
        _, point = _oracle_point(robot)
        assert robot.pick(point, APPROACH).holding
        robot.place(category)
    finally:
        del tw.step
    assert len(strayed) > 1000 and max(strayed) < 0.01, f"a joint strayed {max(strayed):.3f} rad from its command"


def test_no_chosen_grasp_point_falls_outside_the_served_region(tw):
    lo, hi = None, None
    chosen = 0
    for seed in range(6):
        robot = _robot(tw, 100 + seed, ["trousers", "scarf"], ("sofa", "bed")[seed % 2])
        lo, hi = robot.workspace
        obs = robot.observe()
        mask, g = GraspLoop(robot, OracleSegmenter(robot), list(tw.cfg.world.scene.categories)).plan(obs)
        points = base_points(obs)
        assert np.all((points[mask > 0] >= lo - 1e-6) & (points[mask > 0] <= hi + 1e-6)), "a kept pixel lies outside"
        if g is not None:
            p = deproject(g.u, g.v, obs.depth[g.v, g.u], obs.intrinsics, obs.T_base_cam)
            assert np.all(p >= lo - 1e-6) and np.all(p <= hi + 1e-6)
            chosen += 1
    assert chosen >= 4


def test_the_depth_optimal_point_keeps_clear_of_a_neighbouring_garment():
    mask = np.zeros((40, 60), np.uint8)
    depth = np.full((40, 60), 1.5, np.float32)
    mask[5:35, 5:40] = 2
    depth[5:35, 5:40] = 1.40
    mask[5:35, 40:50] = 5  # a second garment right beside the first
    depth[10:30, 36:40] = 1.30  # class 2's highest fold runs along that border
    paper = depth_optimal(mask, depth, k=20)
    ours = depth_optimal(mask, depth, k=20, clearance_px=6)
    assert paper.u >= 36, "the paper's search takes the fold at the border"
    assert ours.class_id == 2 and 40 - ours.u >= 6, "with clearance the point keeps 6 px from the neighbour"


@pytest.mark.parametrize("yaml_text,message", [
    ("pick_area:\n  reach_m: [0.2, 0.7]\n", "cannot pick"),
    ("baskets:\n  row_offset_m: 0.8\n", "cannot lower"),
    ("baskets:\n  gap_m: -0.05\n", "baskets.gap_m"),
    ("baskets:\n  lower_end_far_m: 0.25\n", "baskets.lower_end_far_m"),
    ("baskets:\n  lower_start_far_m: -0.3\n", "baskets.lower_start_far_m"),
    ("rail:\n  travel_m: [-0.4, 0.4]\n", "rail.travel_m"),
    ("pick_area:\n  drop_reach_m: [0.1, 0.3]\n", "pick_area.drop_reach_m"),
    ("baskets:\n  row_offset_m: 0.25\n", "overlap the pedestal"),
])
def test_a_cell_the_arm_cannot_serve_is_refused_before_any_scene(tmp_path, capsys, yaml_text, message):
    import run_sim
    bad = tmp_path / "cell.yaml"
    bad.write_text(yaml_text)
    assert run_sim.main(["--config", str(bad), "--perception", "oracle", "--out", str(tmp_path / "o")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("section,key,value", [
    ("arm", "carry_radius_m", 0.0), ("arm", "standoff_m", -0.1), ("arm", "base_above_surface_m", -0.2),
    ("arm", "grasp_depth_m", 0.2), (None, "settle_after_place_s", -1.0), (None, "settle_after_place_s", 0.0),
])
def test_an_arm_or_judge_setting_outside_its_range_is_refused_naming_the_key(section, key, value):
    cfg = TrialConfig()
    setattr(getattr(cfg, section) if section else cfg, key, value)
    with pytest.raises(ConfigError, match=rf"{section + '.' if section else ''}{key}: must be in"):
        validate_trials(cfg)


def test_the_default_cell_passes_its_preflight():
    preflight(validate_trials(TrialConfig()))  # raises ConfigError naming the key otherwise
    with pytest.raises(ConfigError, match="rail.centre_along_edge_m"):
        cfg = TrialConfig()
        cfg.rail.centre_along_edge_m = {"sofa": 0.0}
        validate_trials(cfg)


def test_a_carry_pose_the_arm_cannot_hold_is_refused_naming_the_arm_keys_and_the_highest_it_holds():
    cfg = TrialConfig()
    cfg.arm.carry_height_m = 2.0  # once blamed on the tubs' keys, which were fine
    with pytest.raises(ConfigError, match=r"arm.carry_height_m / carry_radius_m: .* allowed: a carry_height_m up to "
                                          r"0\.\d\d m places garments in these tubs") as err:
        preflight(validate_trials(cfg))
    highest = float(str(err.value).split("up to ")[1].split(" m")[0])
    cfg.arm.carry_height_m = highest
    preflight(validate_trials(cfg))  # the height it names is one the arm holds


def _move_cloth(tw, garment, offset) -> None:
    tw.client.resetMeshData(garment.body, vertices=(garment.vertices(tw.client) + offset).tolist())


def test_resting_cloth_leaves_the_simulation_while_another_moves_clear_and_wakes_when_it_comes_near(tw):
    _robot(tw, 21, ["sock", "top"], "sofa")
    sock, top = tw.state.garments
    lay = top.vertices(tw.client)
    every = tw._check_every
    _move_cloth(tw, sock, [0.0, 0.0, 1.0])  # the sock held high above everything
    tw.step(moving=sock.body)
    assert top.parked is not None, "the top, far from the moving sock, is parked"
    assert np.linalg.norm(top.vertices(tw.client) - lay, axis=1).max() == 0.0 and \
        tw.client.getMeshData(top.body, -1)[1][0][2] > 1000.0, "out of everything's reach, its lay remembered"
    for _ in range(3 * every):
        tw.step(moving=sock.body)
    assert np.array_equal(top.vertices(tw.client), lay), "a parked garment stays exactly where it lay"
    # Within twice the clearance but not within it: still parked (the margin keeps it from flickering).
    clear = tw.cfg.rest.clearance_m
    sock_v = sock.vertices(tw.client)
    _move_cloth(tw, sock, [0.0, 0.0, lay[:, 2].max() + 1.5 * clear - sock_v[:, 2].min()])
    for _ in range(every):
        tw.step(moving=sock.body)
    assert top.parked is not None
    _move_cloth(tw, sock, [0.0, 0.0, -clear])  # now 0.5 x clearance above the top's box
    for _ in range(every):
        tw.step(moving=sock.body)
    assert top.parked is None, "the top is back before the sock reaches it"
    assert np.linalg.norm(top.vertices(tw.client) - lay, axis=1).max() < 0.002, "it came back as it lay, at rest"


def test_a_garment_carried_to_its_tub_leaves_the_others_as_they_lay_and_in_view(tw):
    robot = _robot(tw, 22, ["sock", "top"], "sofa")
    sock, top = tw.state.garments
    # The sock laid 0.25 m along the edge from the top, on the side away from the top's tub, so that
    # nothing of the top's can drag it along: riding the rail towards its tub, the held top hangs to
    # 0.33 m above the floor, below the seat, and brushes what lies on that side (the sock moved 1.5 cm).
    edge = tw.arm.T_world_cell[:3, 1]
    s_v, t_v = sock.vertices(tw.client) @ edge, top.vertices(tw.client) @ edge
    side = 1.0 if tw.basket("top").centre @ edge < t_v.mean() else -1.0
    gap = s_v.min() - t_v.max() if side > 0 else t_v.min() - s_v.max()
    _move_cloth(tw, sock, side * max(0.0, 0.25 - gap) * edge)
    tw.settle(1.5)
    lay = {g.body: g.vertices(tw.client) for g in tw.state.garments}
    g, point = _oracle_point(robot)
    seen_before = np.bincount(robot.oracle_mask().ravel(), minlength=10)
    parked_during_carry = []
    step = tw.step
    tw.step = lambda moving=None: (step(moving), parked_during_carry.extend(
        o.parked is not None for o in tw.state.garments if moving is not None and o.body != moving))
    try:
        assert robot.pick(point, APPROACH).holding
        held = tw.garment(robot.last_lifted)
        assert robot.place(held.category).released
    finally:
        tw.step = step
    (other,) = [o for o in tw.state.garments if o is not held]
    assert np.mean(parked_during_carry) > 0.5, f"the resting {other.category} was parked for most of the carry"
    assert all(o.parked is None for o in tw.state.garments), "every garment is back once the placement ends"
    verdict = tw.judge(robot.last_lifted, held.category)
    assert verdict.success and verdict.carried == (), "nothing else was carried off the seat"
    moved = np.linalg.norm(other.vertices(tw.client) - lay[other.body], axis=1)
    assert np.median(moved) < 0.005, f"the {other.category} lies where it lay"
    robot.observe()
    seen = int((robot.oracle_mask() == other.category_id).sum())
    assert seen >= 0.95 * seen_before[other.category_id], f"the {other.category} is drawn again in the next frame"


@pytest.mark.parametrize("key,value,message", [
    ("clearance_m", 0.0, r"rest\.clearance_m: must be in \[0\.02, 1\.0\] m"),
    ("check_every_s", 0.5, r"rest\.check_every_s: must be in \(0, clearance_m / 3 m/s"),
])
def test_a_parking_rule_that_could_miss_the_moving_cloth_is_refused(key, value, message):
    cfg = TrialConfig()
    setattr(cfg.rest, key, value)
    with pytest.raises(ConfigError, match=message):
        validate_trials(cfg)


def test_a_cloth_the_simulation_tore_apart_is_judged_a_blow_up_not_a_partial_landing(tw):
    _robot(tw, 23, ["glove", "top"], "sofa")
    glove, top = tw.state.garments
    assert not glove.blown_up(tw.client) and not top.blown_up(tw.client), "settled cloth is whole"
    assert tw.judge(glove.body, "glove").reason.startswith("only 0% of the glove")  # on the sofa, not in its tub
    _move_cloth(tw, top, [0.0, 0.0, 1.0])  # moved whole is still whole
    assert not top.blown_up(tw.client)
    v = glove.vertices(tw.client)
    tw.client.resetMeshData(glove.body, vertices=(v.mean(0) + 4.0 * (v - v.mean(0))).tolist())  # torn to 4x its size
    outcome = tw.judge(glove.body, "glove")
    assert not outcome.success and outcome.reason == "the glove cloth blew up in the simulation"


def _triangle(z: float, half: float, at: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """A triangle of the TCP frame around the jaw's axis, its corners ``half`` m out, at depth ``z``."""
    x, y = at
    return np.array([[x - half, y - half, z], [x + half, y - half, z], [x, y + half, z]])


def test_the_jaw_holds_coarse_cloth_running_between_its_pads_though_no_vertex_lies_there():
    # A top's mesh is 5.5 cm coarse: the jaw (2 cm pads) can close inside one triangle.
    corners = _triangle(-0.012, 0.06)
    held, depth = jaw_contact(corners, np.array([[0, 1, 2]]), opening=0.04)
    assert held.tolist() == [0, 1, 2] and np.isclose(depth, -0.012)
    # Beside the jaw, or above the finger tips, it is not between the pads.
    assert jaw_contact(_triangle(-0.012, 0.03, at=(0.2, 0.0)), np.array([[0, 1, 2]]), opening=0.04) is None
    assert jaw_contact(_triangle(0.2, 0.06), np.array([[0, 1, 2]]), opening=0.04) is None


def test_coarse_cloth_met_above_a_fine_one_is_the_top_layer_the_jaw_takes():
    # TCP-frame z runs from the palm (low) to the tips: the cloth on top lies nearer the palm.
    upper = jaw_contact(_triangle(-0.03, 0.06), np.array([[0, 1, 2]]), opening=0.04)  # no vertex between the pads
    fine = np.array([[0.0, 0.005, -0.01], [0.005, -0.005, -0.01], [-0.005, -0.005, -0.01]])
    lower = jaw_contact(fine, np.array([[0, 1, 2]]), opening=0.04)  # every vertex between them, underneath
    assert upper is not None and lower is not None
    assert upper[1] < lower[1], "met nearer the palm: the descending fingers take the coarse cloth on top"
