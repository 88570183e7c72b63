"""RGB-D cameras for the real cell: one ``frame()`` call gives colour, registered metric depth and intrinsics.

``realsense`` uses Intel's ``pyrealsense2`` (the ``[realsense]`` extra): colour and depth
streams at the configured size, depth aligned to the colour camera, depth scale from the
device, intrinsics of the colour stream, the colour frame's own timestamp. Auto-exposure gets
``warmup_frames`` to settle. ``playback`` replays a RealSense recording through the same
pipeline instead of the live camera (the tests replay recordings made with pyrealsense2's
software device). pyrealsense2 links libusb-1.0; where the machine has none, the copy the
``libusb-package`` wheel ships is loaded first.
"""
from __future__ import annotations

import numpy as np

from graspall.hal import RobotError
from real.config import CameraConfig


def import_realsense():
    """pyrealsense2, loading the libusb-package wheel's libusb-1.0 first where the system has none."""
    try:
        import pyrealsense2 as rs
        return rs
    except ImportError as exc:
        if "libusb" not in str(exc):
            raise RobotError("the realsense camera needs pyrealsense2: pip install -e '.[realsense]'") from None
        first = exc
    try:
        import ctypes

        import libusb_package
        ctypes.CDLL(str(libusb_package.get_library_path()), mode=ctypes.RTLD_GLOBAL)
        import pyrealsense2 as rs
        return rs
    except (ImportError, OSError, TypeError):
        raise RobotError(f"pyrealsense2 cannot load libusb-1.0 ({first}): install the system's libusb-1.0 or "
                         "pip install libusb-package") from None


class RealSenseCamera:
    def __init__(self, cfg: CameraConfig):
        rs = import_realsense()
        self.rs, self.timeout_ms = rs, int(round(cfg.frame_timeout_s * 1000))
        self.pipeline = rs.pipeline()
        config = rs.config()
        source = f"recording {cfg.playback}" if cfg.playback else "camera"
        if cfg.playback:
            config.enable_device_from_file(cfg.playback, repeat_playback=False)
        config.enable_stream(rs.stream.color, cfg.width, cfg.height, rs.format.rgb8, cfg.fps)
        config.enable_stream(rs.stream.depth, cfg.width, cfg.height, rs.format.z16, cfg.fps)
        try:
            profile = self.pipeline.start(config)
        except RuntimeError as exc:
            raise RobotError(f"cannot start the RealSense {source} with colour (rgb8) and depth (z16) at "
                             f"{cfg.width} x {cfg.height} @ {cfg.fps} fps (driver.camera): {exc}") from None
        if cfg.playback:  # one frame set per request, none dropped: a recording of N frames serves N looks
            profile.get_device().as_playback().set_real_time(False)
        self.depth_scale = profile.get_device().first_depth_sensor().get_depth_scale()  # metres per unit
        self.align = rs.align(rs.stream.color)
        i = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self.K = np.array([[i.fx, 0, i.ppx], [0, i.fy, i.ppy], [0, 0, 1]], dtype=np.float64)
        for _ in range(cfg.warmup_frames):
            self._frames()

    def _frames(self):
        try:
            return self.pipeline.wait_for_frames(self.timeout_ms)
        except RuntimeError as exc:
            raise RobotError(f"no frame set from the RealSense within {self.timeout_ms / 1000:g} s "
                             f"(driver.camera.frame_timeout_s): {exc}") from None

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """RGB (H, W, 3) uint8, depth (H, W) float32 metres aligned to colour (0 = no reading), K, the colour
        frame's timestamp (s)."""
        frames = self.align.process(self._frames())
        colour, depth = frames.get_color_frame(), frames.get_depth_frame()
        missing = [name for name, f in (("colour", colour), ("depth", depth)) if not f]
        if missing:
            raise RobotError(f"the RealSense frame set has no {' and no '.join(missing)} frame (a dropped stream)")
        rgb = np.asanyarray(colour.get_data()).copy()
        metres = np.asanyarray(depth.get_data()).astype(np.float32) * np.float32(self.depth_scale)  # 0 stays invalid
        return rgb, metres, self.K.copy(), colour.get_timestamp() / 1000.0

    def close(self) -> None:
        self.pipeline.stop()


def make_camera(cfg: CameraConfig):
    if cfg.driver == "realsense":
        return RealSenseCamera(cfg)
    raise RobotError(f"driver.camera.driver: unknown camera '{cfg.driver}'; allowed: realsense")
