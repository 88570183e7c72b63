"""The RealSense driver's own pipeline on recordings made with pyrealsense2's software device (no camera)."""
from __future__ import annotations

import numpy as np
import pytest

from graspall.hal import RobotError
from real.config import CameraConfig

rs = pytest.importorskip("real.drivers.camera").import_realsense  # skips cleanly if the wheel is absent
try:
    rs()
except RobotError as exc:
    pytest.skip(f"pyrealsense2 unavailable: {exc}", allow_module_level=True)
from real.drivers.camera import RealSenseCamera  # noqa: E402
from real.emulators.realsense import write_recording  # noqa: E402

W, H, FPS = 64, 48, 30
K_COLOUR = np.array([[60.0, 0, 32.0], [0, 60.0, 24.0], [0, 0, 1]])
K_DEPTH = np.array([[50.0, 0, 32.0], [0, 50.0, 24.0], [0, 0, 1]])  # a wider depth camera at the colour camera


def frames(n: int = 12):
    """A floor 1 m away with a 0.2 m-high box whose edge is at depth column 44, and a red colour image."""
    depth = np.full((H, W), 1000, np.uint16)  # millimetres at depth_scale 0.001
    depth[:, 44:] = 800
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[..., 0] = 200
    return [rgb] * n, [depth] * n


def camera(path, **cfg) -> RealSenseCamera:
    return RealSenseCamera(CameraConfig(width=W, height=H, fps=FPS, warmup_frames=0, playback=str(path), **cfg))


def test_frames_come_aligned_to_colour_in_metres_with_the_colour_intrinsics_and_timestamps(tmp_path):
    rgb, depth = frames()
    stamps = [100.0 + n / FPS for n in range(len(rgb))]
    path = write_recording(tmp_path / "rec.db3", rgb, depth, K_COLOUR, K_DEPTH, 0.001, FPS, stamps)
    cam = camera(path)
    colour, metres, K, stamp = cam.frame()
    assert colour.shape == (H, W, 3) and colour.dtype == np.uint8 and colour[..., 0].mean() == 200
    assert K == pytest.approx(K_COLOUR)
    assert cam.depth_scale == pytest.approx(0.001)
    assert metres.dtype == np.float32 and metres.shape == (H, W)
    assert metres[24, 10] == pytest.approx(1.0, abs=1e-6)  # uint16 millimetres become metres
    # aligned to colour: the edge at depth column 44 (12 px right of the centre at fx 50) is 14.4 px right of the
    # centre at the colour camera's fx 60 (the box's nearer 0.8 m shifts nothing: no baseline)
    row = metres[24]
    edge = int(np.argmax(row > 0.9) if row[0] < 0.9 else np.argmax(row < 0.9))
    assert abs(edge - (32 + 12 * 60 / 50)) <= 1.0
    assert min(abs(stamp - s) for s in stamps) < 1e-3  # the colour frame's own timestamp, in seconds
    assert cam.frame()[3] == pytest.approx(stamp + 1 / FPS, abs=1e-3)  # the next look gets the next frame set
    cam.close()


def test_a_camera_that_stops_sending_is_an_error_naming_the_timeout(tmp_path):
    rgb, depth = frames(4)
    cam = camera(write_recording(tmp_path / "short.db3", rgb, depth, K_COLOUR), frame_timeout_s=0.5)
    with pytest.raises(RobotError, match=r"no frame set from the RealSense within 0.5 s \(driver.camera.frame_timeout_s\)"):
        for _ in range(6):  # four frame sets, one per look; then the wait times out
            cam.frame()
    cam.close()


def test_a_missing_depth_stream_is_named_before_any_frame(tmp_path):
    rgb, _ = frames(4)
    path = write_recording(tmp_path / "colour_only.db3", rgb, None, K_COLOUR)
    with pytest.raises(RobotError, match=r"cannot start the RealSense recording .* colour \(rgb8\) and depth \(z16\)"):
        camera(path)
