"""run_sim.py --rerun: a recording is written, holds every attempt on its timeline and the expected entities,
and its pick path passes through the grasp point; ``python -m graspall.rerun_log --screenshot`` pictures it."""
from __future__ import annotations

import glob
import json

import cv2
import numpy as np
from rerun.chunk import RrdReader

from graspall.rerun_log import ENTITIES, main as rerun_log_main


def _vulkan_available() -> bool:
    """A Vulkan driver the headless viewer can render with (a GPU's, or Mesa's lavapipe)."""
    return bool(glob.glob("/usr/share/vulkan/icd.d/*.json") + glob.glob("/etc/vulkan/icd.d/*.json"))


def test_a_trial_run_is_written_as_a_rerun_recording_and_reads_back(reference_trials, tmp_path):
    """The reference run of tests/conftest.py is made with --rerun, over a record folder holding an earlier record."""
    out, rrd = reference_trials, reference_trials / "trials.rrd"
    chunks = list(RrdReader(rrd).stream())
    entities = {c.entity_path.lstrip("/") for c in chunks}
    assert set(ENTITIES) | {"camera/truth", "world/tcp"} | {f"arm/joints/j{j}" for j in range(1, 7)} <= entities
    attempts = set()
    for c in chunks:
        if "attempt" in c.timeline_names:
            attempts |= set(c.to_record_batch().column("attempt").to_pylist())
    assert attempts == {0, 1, 2}  # the run's three attempts, not the stale record
    for path in (out / "record").glob("r0_*.json"):
        row = json.loads(path.read_text())
        if row["tcp_path"]:  # the arm's kinematics along the recorded joints reach the chosen point
            gap = np.linalg.norm(np.array(row["tcp_path"]) - np.array(row["point_base"]), axis=1).min()
            assert gap < 0.02, (path.name, gap)
    if _vulkan_available():  # the picture of it, in the saved layout (no Vulkan driver: nothing to render with)
        png = tmp_path / "shot.png"
        assert rerun_log_main([str(rrd), "--screenshot", str(png), "--attempt", "1", "--window-size", "800x450"]) == 0
        image = cv2.imread(str(png))
        assert image is not None and image.shape[1] >= 800 and image.std() > 10, "a blank or missing screenshot"


def test_a_screenshot_of_a_missing_recording_is_refused_naming_it(tmp_path, capsys):
    assert rerun_log_main([str(tmp_path / "none.rrd"), "--screenshot", str(tmp_path / "s.png")]) == 2
    assert "none.rrd: no such recording" in capsys.readouterr().err
    assert not (tmp_path / "s.png").exists()


def test_an_unwritable_recording_is_refused_before_any_trial(tmp_path, capsys):
    import run_sim
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert run_sim.main(["--perception", "oracle", "--out", str(tmp_path / "o"), "--rerun", str(blocker / "t.rrd")]) == 2
    assert "--rerun" in capsys.readouterr().err
