"""RGB-D cameras for the real cell: one ``frame()`` call gives colour, registered metric depth and intrinsics.

``realsense`` uses Intel's ``pyrealsense2`` (the ``[realsense]`` extra): colour and depth
streams at the configured size, depth aligned to the colour camera, depth scale from the
device, intrinsics of the colour stream. Auto-exposure gets ``warmup_frames`` to settle.
"""
from __future__ import annotations

import time

import numpy as np

from graspall.hal import RobotError
from real.config import CameraConfig


class RealSenseCamera:
    def __init__(self, cfg: CameraConfig):
        try:
            import pyrealsense2 as rs
        except ImportError:
            raise RobotError("the realsense camera needs pyrealsense2: pip install -e '.[realsense]'") from None
        self.rs = rs
        self.pipeline = rs.pipeline()
        config = rs.config()
        config.enable_stream(rs.stream.color, cfg.width, cfg.height, rs.format.rgb8, cfg.fps)
        config.enable_stream(rs.stream.depth, cfg.width, cfg.height, rs.format.z16, cfg.fps)
        try:
            profile = self.pipeline.start(config)
        except RuntimeError as exc:
            raise RobotError(f"cannot start the RealSense at {cfg.width} x {cfg.height} @ {cfg.fps} fps: {exc}") from None
        self.depth_scale = profile.get_device().first_depth_sensor().get_depth_scale()  # metres per unit
        self.align = rs.align(rs.stream.color)
        i = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self.K = np.array([[i.fx, 0, i.ppx], [0, i.fy, i.ppy], [0, 0, 1]], dtype=np.float64)
        for _ in range(cfg.warmup_frames):
            self.pipeline.wait_for_frames()

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        frames = self.align.process(self.pipeline.wait_for_frames(5000))
        colour, depth = frames.get_color_frame(), frames.get_depth_frame()
        if not colour or not depth:
            raise RobotError("the RealSense returned an incomplete frame set")
        rgb = np.asanyarray(colour.get_data()).copy()
        metres = np.asanyarray(depth.get_data()).astype(np.float32) * np.float32(self.depth_scale)  # 0 stays invalid
        return rgb, metres, self.K.copy(), time.time()

    def close(self) -> None:
        self.pipeline.stop()


def make_camera(cfg: CameraConfig):
    if cfg.driver == "realsense":
        return RealSenseCamera(cfg)
    raise RobotError(f"driver.camera.driver: unknown camera '{cfg.driver}'; allowed: realsense")
