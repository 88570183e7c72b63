"""Trials a person can watch: a ``--record`` folder as a Rerun recording (``run_sim.py --rerun FILE.rrd``).

Per attempt, on the ``attempt`` timeline: the RGB frame, depth, the predicted mask and (in the
simulator) the true one, the grasp pixel, the point cloud and the grasp point in the cell frame,
the pick's joint path (and TCP path where the caller knew the kinematics) on a ``pick_step``
timeline, and the outcome with its reason. ``rerun FILE.rrd`` opens it. The recording is built
from the record folder after the run, so trials in several worker processes make one file.

rerun-sdk is the optional ``rerun`` extra, imported only here.
"""
from __future__ import annotations

import json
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
    rec.save(str(tmp))
    labels = [rr.AnnotationInfo(id=0, label="background", color=(0, 0, 0))]
    labels += [rr.AnnotationInfo(id=i + 1, label=c) for i, c in enumerate(class_names)]
    rec.log("camera", rr.AnnotationContext(labels), static=True)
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
        rec.log("outcome", rr.TextLog(f"{row.get('scene_type')} scene {row.get('scene')}, luminance "
                                      f"{row['luminance']}: predicted {row['predicted']}, lifted {row['lifted']}: "
                                      f"{verdict}", level="INFO" if row["success"] else "WARN"))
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
