"""The whole robot-side PC without hardware: ``python -m real.server --driver realman`` driving the RM65-B through
Realman's SDK into the controller emulator, its camera a RealSense recording of a simulated cell frame, and
``run_real.py`` (dry run, then a short real run) on the other end of the bridge."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

import run_real

pytest.importorskip("Robotic_Arm")
from real.drivers.camera import import_realsense  # noqa: E402
from graspall.hal import RobotError  # noqa: E402

try:
    import_realsense()
except RobotError as exc:
    pytest.skip(f"pyrealsense2 unavailable: {exc}", allow_module_level=True)
from real.emulators.realman import Controller, serve  # noqa: E402
from real.emulators.realsense import write_recording  # noqa: E402

from .twin_servers import TwinServer  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
# One look at a trial scene in the simulated cell, in a process of its own (PyBullet's process-wide state):
# the frame, its camera in the cell frame, the served region and the tub floors in the cell frame.
SIM_LOOK = """
import json, sys
import numpy as np
from graspall.config import load_config
from sim.backend import SimRobot
from sim.config import TrialConfig
from sim.trials import TrialSchedule, TrialWorld
cfg = load_config(TrialConfig, "configs/sim_trials.yaml")
tw = TrialWorld(cfg)
ep = TrialSchedule(tw, SimRobot, [(0, 2)]).next_episode()
obs = ep.robot.observe()
lo, hi = ep.robot.workspace
tubs = {b.name: tw.arm.to_cell(b.centre).tolist() for b in tw.baskets}
np.savez(sys.argv[1], rgb=obs.rgb, depth=obs.depth, K=obs.intrinsics, T=obs.T_base_cam, lo=lo, hi=hi)
json.dump(tubs, open(sys.argv[1] + ".tubs.json", "w"))
"""


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    """A recorded sim frame and the realman driver section that serves it through the emulator."""
    folder = tmp_path_factory.mktemp("robot_pc")
    look = folder / "look.npz"
    done = subprocess.run([sys.executable, "-c", SIM_LOOK, str(look)], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    data = np.load(look)
    tubs = json.loads((folder / "look.npz.tubs.json").read_text())
    depth_mm = np.round(data["depth"] * 1000).astype(np.uint16)
    recording = write_recording(folder / "camera.db3", [data["rgb"]] * 12, [depth_mm] * 12, data["K"])
    (folder / "extrinsics.yaml").write_text(yaml.safe_dump({"T_base_cam": data["T"].tolist()}))
    server, controller = serve("127.0.0.1", 0, Controller(expand_range=(-1300, 1300)))
    controller.object_width = 400  # the fingers stop on cloth
    size = data["rgb"].shape[1]
    driver = {"name": "realman",
              "realman": {"ip": "127.0.0.1", "port": server.server_address[1], "tool_frame": "grip",
                          "speed_percent": 50, "approach_speed_percent": 30, "gripper_timeout_s": 3,
                          # heights the RM65-B reaches with its 0.135 m gripper over the whole served region
                          "lift_height_m": 0.1, "carry_height_m": 0.6, "release_above_floor_m": 0.2,
                          "baskets": tubs, "workspace_min_m": data["lo"].tolist(), "workspace_max_m": data["hi"].tolist(),
                          "rail": {"travel_m": [-1.3, 1.3], "units_per_m": 1000.0, "speed_percent": 50}},
              "camera": {"width": size, "height": data["rgb"].shape[0], "fps": 30, "warmup_frames": 0,
                         "extrinsics": str(folder / "extrinsics.yaml"), "playback": str(recording)}}
    yield folder, driver, controller
    controller.drop_connections()
    server.shutdown()
    server.server_close()
    controller.close()


def test_a_dry_run_over_the_bridge_observes_through_the_camera_driver_and_never_moves(cell, tmp_path):
    folder, driver, controller = cell
    server = TwinServer(tmp_path / "pc", driver=driver).start()
    n = len(controller.commands)
    try:
        assert run_real.main(["--config", str(server.config), "--endpoint", server.endpoint, "--keys",
                              str(server.keys), "--dry-run", "--attempts", "2", "--out", str(tmp_path / "out")]) == 0
    finally:
        server.stop()
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["dry_run"] and summary["attempts"] == 2
    rows = list((tmp_path / "out" / "attempts.csv").read_text().splitlines())
    assert all("dry run: would pick at" in r for r in rows[1:])
    assert not any(c["command"] in ("movej", "movej_p", "movel", "expand_set_pos") for c in controller.commands[n:])


def test_a_short_run_picks_and_places_through_the_sdk_and_the_operator_judges_it(cell, tmp_path):
    folder, driver, controller = cell
    server = TwinServer(tmp_path / "pc", driver=driver).start()
    n = len(controller.commands)
    asked: list[str] = []
    try:
        code = run_real.main(["--config", str(server.config), "--endpoint", server.endpoint, "--keys",
                              str(server.keys), "--attempts", "1", "--out", str(tmp_path / "out")],
                             prompt=lambda q: asked.append(q) or "y")
    finally:
        server.stop()
    assert code == 0, (server.folder / "stderr.log").read_text()[-2000:]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["attempts"] == 1 and summary["success_rate"] == 1.0  # the operator said it landed
    sent = [c["command"] for c in controller.commands[n:]]
    for step in ("expand_set_pos", "set_gripper_release", "movej_p", "movel", "set_gripper_pick_on", "movej"):
        assert step in sent, f"{step} never reached the controller: {sent}"
    assert any("basket" in q for q in asked)
    assert controller.joints == pytest.approx(driver["realman"].get("home_joints_deg", [0, 15, 85, 0, 80, 0]), abs=1e-3)
