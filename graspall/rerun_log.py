"""Trials a person can watch: a ``--record`` folder as a Rerun recording (``run_sim.py --rerun FILE.rrd``).

Per attempt, on the ``attempt`` timeline: the RGB frame, depth, the predicted mask and (in the
simulator) the true one, the grasp pixel, the point cloud and the grasp point in the cell frame,
the pick's joint path (and TCP path where the caller knew the kinematics) on a ``pick_step``
timeline, and the outcome with its reason. ``rerun FILE.rrd`` opens it in the layout of
``blueprint()``. The recording is built from the record folder after the run, so trials in several
worker processes make one file.

rerun-sdk is the optional ``rerun`` extra, imported only here.
"""
from __future__ import annotations

import contextlib
import json
import os
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from graspall.imaging import mm_to_depth

ENTITIES = ("camera/rgb", "camera/depth", "camera/mask", "camera/grasp", "world/points", "world/grasp",
            "outcome")  # always logged; camera/truth, arm/joints/j*, world/tcp where the record has them


def _rerun():
    try:
        import rerun as rr
    except ImportError as exc:
        raise ImportError(f"--rerun needs the rerun extra: pip install -e \".[rerun]\" ({exc})") from None
    return rr


def check_rerun_available() -> None:
    """Raise ImportError with the install line before any trial runs."""
    _rerun()


def _cloud(depth_m: np.ndarray, K: np.ndarray, T: np.ndarray, rgb: np.ndarray, stride: int = 2):
    """(N, 3) cell-frame points and (N, 3) colours of every ``stride``-th valid pixel."""
    v, u = np.mgrid[0:depth_m.shape[0]:stride, 0:depth_m.shape[1]:stride]
    z = depth_m[v, u]
    keep = z > 0
    u, v, z = u[keep], v[keep], z[keep]
    cam = np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z, np.ones_like(z)])
    return (T @ cam)[:3].T, rgb[v, u]


def blueprint():
    """The viewer's layout saved with the recording: the frame with the predicted mask and the grasp pixel, the
    true mask, depth and the cell in 3-D across the top; the pick's joints and the outcomes below."""
    import rerun.blueprint as rrb
    frame = ["camera/rgb", "camera/grasp"]
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial2DView(name="frame, predicted mask, grasp pixel", origin="camera",
                                  contents=frame + ["camera/mask"]),
                rrb.Spatial2DView(name="true mask", origin="camera", contents=frame + ["camera/truth"]),
                rrb.Spatial2DView(name="depth (m)", origin="camera", contents=["camera/depth", "camera/grasp"]),
                rrb.Spatial3DView(name="cell frame: point cloud, grasp point, TCP path", origin="world",
                                  eye_controls=rrb.EyeControls3D(tracking_entity="world/grasp", eye_up=(0.0, 0.0, 1.0))),
                column_shares=[1, 1, 1, 1.3]),
            rrb.Horizontal(
                rrb.TimeSeriesView(name="pick joints (rad; scrub the pick_step timeline)", origin="arm/joints"),
                rrb.TextLogView(name="outcomes", origin="outcome"),
                column_shares=[1, 2]),
            row_shares=[3, 2]),
        rrb.TimePanel(timeline="attempt", state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"))


def attempt_files(record: Path, rows: list[dict] | None = None) -> list[Path]:
    """The record's attempt JSONs: those of ``rows`` in their order, or all of them by name (round, part, attempt)."""
    if rows is not None:
        from graspall.trials import record_name
        return [Path(record) / f"{record_name(r)}.json" for r in rows]
    return sorted(Path(record).glob("r*_a*.json"))


def write_rrd(record: str | Path, out: str | Path, class_names: list[str], rows: list[dict] | None = None,
              name: str = "graspall trials") -> int:
    """Write the attempts saved in ``record`` (``graspall.trials.record_attempt``; only ``rows``' when given, so a
    folder holding an earlier run's records adds nothing) to ``out``; returns their count."""
    rr = _rerun()
    record, out = Path(record), Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".rrd.tmp")
    rec = rr.RecordingStream(name)
    rec.save(str(tmp), default_blueprint=blueprint())
    # Background transparent, so a mask drawn over the frame shows the frame around the garments.
    labels = [rr.AnnotationInfo(id=0, label="background", color=(0, 0, 0, 0))]
    labels += [rr.AnnotationInfo(id=i + 1, label=c) for i, c in enumerate(class_names)]
    rec.log("camera", rr.AnnotationContext(labels), static=True)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)  # the cell frame: z up
    files = attempt_files(record, rows)
    for i, path in enumerate(files):
        row = json.loads(path.read_text())
        stem = str(path)[:-len(".json")]
        rec.set_time("attempt", sequence=i)
        rgb = cv2.cvtColor(cv2.imread(f"{stem}_rgb.png", cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        depth = mm_to_depth(cv2.imread(f"{stem}_depth.png", cv2.IMREAD_UNCHANGED))
        rec.log("camera/rgb", rr.Image(rgb))
        rec.log("camera/depth", rr.DepthImage(depth, meter=1.0))
        rec.log("camera/mask", rr.SegmentationImage(cv2.imread(f"{stem}_mask.png", cv2.IMREAD_UNCHANGED)))
        if Path(f"{stem}_truth.png").exists():
            rec.log("camera/truth", rr.SegmentationImage(cv2.imread(f"{stem}_truth.png", cv2.IMREAD_UNCHANGED)))
        pixel = [row["pixel"]] if row.get("pixel") else np.zeros((0, 2))
        rec.log("camera/grasp", rr.Points2D(pixel, radii=4, colors=(255, 0, 0)))
        if row.get("intrinsics") is not None:
            points, colours = _cloud(depth, np.array(row["intrinsics"]), np.array(row["T_base_cam"]), rgb)
            rec.log("world/points", rr.Points3D(points, colors=colours, radii=0.003))
        grasp = [row["point_base"]] if row.get("point_base") else np.zeros((0, 3))
        rec.log("world/grasp", rr.Points3D(grasp, radii=0.015, colors=(255, 0, 0)))
        verdict = "success" if row["success"] else f"failure: {row['reason']}"
        renamed = f" (planned {row['renamed_from']}, renamed by the look after the lift)" if row.get("renamed_from") else ""
        rec.log("outcome", rr.TextLog(f"{row.get('scene_type')} scene {row.get('scene')}, luminance "
                                      f"{row['luminance']}: predicted {row['predicted']}{renamed}, lifted "
                                      f"{row['lifted']}: {verdict}", level="INFO" if row["success"] else "WARN"))
        for k, q in enumerate(row.get("joint_path") or []):
            rec.set_time("pick_step", sequence=k)
            for j, angle in enumerate(q):
                rec.log(f"arm/joints/j{j + 1}", rr.Scalars(angle))
        if row.get("tcp_path"):
            rec.log("world/tcp", rr.LineStrips3D([row["tcp_path"]], colors=(0, 160, 255)))
        rec.reset_time()
    rec.flush()
    rec.disconnect()
    tmp.replace(out)
    return len(files)


@contextlib.contextmanager
def _environment(**defaults: str):
    """Environment variables set to ``defaults`` where unset, for the block."""
    added = [k for k in defaults if k not in os.environ]
    os.environ.update({k: defaults[k] for k in added})
    try:
        yield
    finally:
        for k in added:
            os.environ.pop(k, None)


def _free_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def screenshot(rrd: str | Path, png: str | Path, attempt: int = 0, window_size: str = "1600x900",
               load_wait_s: float = 3.0) -> None:
    """Save a picture of the viewer showing ``rrd`` at ``attempt`` (the saved layout, playback paused).

    A headless viewer is started on a free port and shut down after. It renders with Vulkan, so it
    needs a GPU or Mesa's software rasteriser lavapipe (Debian: ``apt-get install mesa-vulkan-drivers``).
    """
    rr = _rerun()
    rrd, png = Path(rrd).resolve(), Path(png).resolve()
    if not rrd.is_file():
        raise FileNotFoundError(f"{rrd}: no such recording (write one with run_sim.py --rerun FILE.rrd)")
    png.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as runtime, _environment(XDG_RUNTIME_DIR=runtime, RUST_LOG="error"):
        try:  # the viewer inherits the environment: a runtime folder it asks for, its log kept to errors
            viewer = rr.Viewer.spawn(headless=True, port=_free_port(), hide_welcome_screen=True,
                                     extra_args=["--window-size", window_size, "--renderer", "vulkan"])
        except Exception as exc:  # the viewer's own message says what is missing
            raise RuntimeError(f"the headless Rerun viewer did not start ({exc}); it needs a GPU or Mesa's "
                               "lavapipe (apt-get install mesa-vulkan-drivers)") from exc
        try:
            viewer.open(str(rrd))
            time.sleep(load_wait_s)  # ``open`` returns before the chunks are in
            viewer.set_time("attempt", sequence=int(attempt), play_state="paused")
            time.sleep(load_wait_s)  # the frame of that attempt painted
            tmp = png.with_suffix(".tmp.png")
            viewer.save_screenshot(str(tmp))
            tmp.replace(png)
        finally:
            viewer.quit()


def main(argv: list[str] | None = None) -> int:
    """``python -m graspall.rerun_log FILE.rrd --screenshot PNG [--attempt N]``: a picture of a recording."""
    import argparse
    import sys
    ap = argparse.ArgumentParser(prog="python -m graspall.rerun_log", description=main.__doc__.split(": ", 1)[1])
    ap.add_argument("recording", help="a .rrd written by run_sim.py or run_real.py --rerun")
    ap.add_argument("--screenshot", required=True, help="PNG to write")
    ap.add_argument("--attempt", type=int, default=0, help="the attempt shown (its index on the attempt timeline)")
    ap.add_argument("--window-size", default="1600x900", help="viewer size in points, WIDTHxHEIGHT")
    args = ap.parse_args(argv)
    try:
        screenshot(args.recording, args.screenshot, args.attempt, args.window_size)
    except (FileNotFoundError, RuntimeError, ImportError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.screenshot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
