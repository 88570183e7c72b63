"""RealSense recordings made without a camera: pyrealsense2's software device, recorded to a file.

    python -m real.emulators.realsense --data data/cell_val --scene 0 --out runs/scene0.db3

``write_recording`` builds a software device with a colour stream (rgb8) and a depth stream (z16 in
``depth_scale_m`` units) of the given intrinsics, feeds it frames with the given timestamps through
pyrealsense2's recorder, and leaves a recording that ``driver.camera.playback`` replays through the
camera driver's own pipeline: stream negotiation, the depth scale read from the device, alignment of
depth to colour, the colour intrinsics, frame timeouts. The command records a dataset scene's frames
(its camera's intrinsics, depth in millimetres) so the robot-side PC can be rehearsed on a scene whose
answer is known.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from real.drivers.camera import import_realsense


def _intrinsics(rs, K: np.ndarray, width: int, height: int):
    i = rs.intrinsics()
    i.width, i.height = width, height
    i.fx, i.fy, i.ppx, i.ppy = float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])
    i.model, i.coeffs = rs.distortion.none, [0.0] * 5
    return i


def _stream(rs, kind, uid: int, fmt, bpp: int, K: np.ndarray, width: int, height: int, fps: int):
    s = rs.video_stream()
    s.type, s.index, s.uid, s.fmt, s.bpp = kind, 0, uid, fmt, bpp
    s.width, s.height, s.fps, s.intrinsics = width, height, fps, _intrinsics(rs, K, width, height)
    return s


def write_recording(path: str | Path, rgb: list[np.ndarray], depth_raw: list[np.ndarray] | None, K_colour: np.ndarray,
                    K_depth: np.ndarray | None = None, depth_scale_m: float = 0.001, fps: int = 30,
                    timestamps_s: list[float] | None = None, serial: str = "000000000001") -> Path:
    """Record colour frames (H, W, 3 uint8) and raw depth frames (H, W uint16, ``depth_scale_m`` a unit) to ``path``.

    ``depth_raw`` None records a colour stream alone (a camera whose depth stream is gone). The
    depth camera sits at the colour camera (identity extrinsics) with intrinsics ``K_depth``
    (default: the colour's). Frame ``n`` carries ``timestamps_s[n]`` (default n / fps).
    """
    rs = import_realsense()
    path = Path(path)
    if path.suffix != ".db3":
        raise ValueError(f"{path}: pyrealsense2 records to a .db3 file")
    h, w = rgb[0].shape[:2]
    if depth_raw is not None and (len(depth_raw) != len(rgb) or depth_raw[0].shape != (h, w) or depth_raw[0].dtype != np.uint16):
        raise ValueError(f"depth_raw: expected {len(rgb)} uint16 frames of {h} x {w}")
    stamps = timestamps_s or [n / fps for n in range(len(rgb))]
    dev = rs.software_device()
    dev.register_info(rs.camera_info.name, "Emulated RealSense")
    dev.register_info(rs.camera_info.serial_number, serial)
    colour_sensor = dev.add_sensor("Color")
    colour = colour_sensor.add_video_stream(_stream(rs, rs.stream.color, 1, rs.format.rgb8, 3, K_colour, w, h, fps))
    streams = [(colour_sensor, colour, rgb, 3)]
    if depth_raw is not None:
        depth_sensor = dev.add_sensor("Depth")
        depth = depth_sensor.add_video_stream(_stream(rs, rs.stream.depth, 0, rs.format.z16, 2,
                                                      K_colour if K_depth is None else K_depth, w, h, fps))
        depth_sensor.add_read_only_option(rs.option.depth_units, float(depth_scale_m))
        identity = rs.extrinsics()
        identity.rotation, identity.translation = [1, 0, 0, 0, 1, 0, 0, 0, 1], [0, 0, 0]
        depth.register_extrinsics_to(colour, identity)
        streams.append((depth_sensor, depth, depth_raw, 2))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.db3")
    tmp.unlink(missing_ok=True)
    recorder = rs.recorder(str(tmp), dev)
    recorded = {s.get_info(rs.camera_info.name): s for s in recorder.query_sensors()}
    for sensor, profile, _, _ in streams:
        r = recorded[sensor.get_info(rs.camera_info.name)]
        r.open(profile)
        r.start(lambda frame: None)
    for n, stamp in enumerate(stamps):
        for sensor, profile, frames, bpp in streams:
            f = rs.software_video_frame()
            f.pixels, f.bpp, f.stride = np.ascontiguousarray(frames[n]), bpp, w * bpp
            f.timestamp, f.domain, f.frame_number = stamp * 1000.0, rs.timestamp_domain.global_time, n
            f.profile = profile.as_video_stream_profile()
            sensor.on_video_frame(f)
        time.sleep(1.0 / fps)  # at the camera's rate: the recorder keeps up, and the file's times are a camera's
    for r in recorded.values():
        r.stop()
        r.close()
    del recorder, recorded  # the file is complete once the recorder is gone
    tmp.replace(path)
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m real.emulators.realsense", description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="dataset folder (python -m sim.generate)")
    ap.add_argument("--scene", type=int, default=0, help="position of the scene in the folder")
    ap.add_argument("--level", type=int, default=0, help="which illumination of the scene (0 = brightest)")
    ap.add_argument("--frames", type=int, default=60, help="how many frames to record (the same scene each time)")
    ap.add_argument("--out", required=True, help="the recording to write (.db3)")
    args = ap.parse_args(argv)
    from graspall.dataset import MiggDataset
    from graspall.imaging import depth_to_mm
    try:
        group = MiggDataset(args.data, "all").group(args.scene)
        order = np.argsort(group.luminance)[::-1]
        rgb = group.rgb[int(order[args.level])]
        K = np.array(group.meta["camera"]["intrinsics"], float)
        write_recording(args.out, [rgb] * args.frames, [depth_to_mm(group.depth)] * args.frames, K)
    except (ValueError, IndexError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
