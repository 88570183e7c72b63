"""Fixed overhead camera to arm base calibration with a ChArUco board: ``python -m real.calibrate ...``.

Lay the board flat in the workspace; touch three or more of its inner corners with the
gripper's TCP and note their base-frame positions (``state`` over the bridge, or the
pendant); take one or more images with the overhead camera without moving the board.
The board's pose in the camera comes from ``cv2.solvePnP`` on the detected ChArUco
corners (their ids make every corner unique, so the board cannot be read rotated), its
pose in the base from a least-squares rigid fit to the touched corners, and

    T_base_cam = T_base_board @ inv(T_cam_board)

is written, with the reprojection error and the touch-fit residual, to the extrinsics file
that ``real.drivers.realman`` reads (``driver.camera.extrinsics``).
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from graspall.dataset import atomic_write_bytes


class CalibrationError(ValueError):
    """The images, board or touched points cannot give a calibration; the message says which and why."""


@dataclass(frozen=True)
class Board:
    squares: tuple[int, int] = (7, 5)  # squares across, down
    square_m: float = 0.04
    marker_m: float = 0.03
    dictionary: str = "DICT_5X5_100"

    def charuco(self) -> cv2.aruco.CharucoBoard:
        if not hasattr(cv2.aruco, self.dictionary):
            raise CalibrationError(f"--dictionary: unknown ArUco dictionary '{self.dictionary}'")
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard(self.squares, self.square_m, self.marker_m, d)

    def corner(self, corner_id: int) -> np.ndarray:
        """Board-frame position (m) of an inner corner: ids run row by row from the first square's corner."""
        cols = self.squares[0] - 1
        if not 0 <= corner_id < cols * (self.squares[1] - 1):
            raise CalibrationError(f"corner id {corner_id} is not on a {self.squares[0]} x {self.squares[1]} board")
        return np.array([(corner_id % cols + 1) * self.square_m, (corner_id // cols + 1) * self.square_m, 0.0])


def rigid_fit(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, float]:
    """(4, 4) T with dst ~ T @ src (Kabsch, no scale) and the RMS residual in metres."""
    cs, cd = src.mean(0), dst.mean(0)
    U, _, Vt = np.linalg.svd((src - cs).T @ (dst - cd))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, cd - R @ cs
    residual = float(np.sqrt(np.mean(np.sum((src @ R.T + T[:3, 3] - dst) ** 2, axis=1))))
    return T, residual


def board_in_camera(image: np.ndarray, board: Board, K: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, float, int]:
    """(T_cam_board, RMS reprojection px, corners used) from one image."""
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    cb = board.charuco()
    corners, ids, _, _ = cv2.aruco.CharucoDetector(cb).detectBoard(grey)
    if corners is None or len(corners) < 6:
        raise CalibrationError(f"found {0 if corners is None else len(corners)} ChArUco corners; at least 6 are needed "
                               f"(is the whole {board.squares[0]} x {board.squares[1]} {board.dictionary} board in view?)")
    obj, img = cb.matchImagePoints(corners, ids)
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise CalibrationError("solvePnP found no board pose")
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img.reshape(-1, 2)) ** 2, axis=1))))
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = cv2.Rodrigues(rvec)[0], tvec.ravel()
    return T, rms, len(corners)


def calibrate(images: list[np.ndarray], board: Board, K: np.ndarray, dist: np.ndarray,
              touched: dict[int, np.ndarray]) -> dict:
    """The extrinsics record: T_base_cam and how well it fits."""
    if len(touched) < 3:
        raise CalibrationError(f"{len(touched)} touched corners; at least 3 non-collinear ones are needed")
    src = np.array([board.corner(i) for i in touched])
    if np.linalg.matrix_rank(src - src.mean(0), tol=1e-6) < 2:
        raise CalibrationError("the touched corners lie on one line: touch corners from at least two rows and columns")
    T_base_board, touch_rms = rigid_fit(src, np.array(list(touched.values())))
    poses = [board_in_camera(im, board, K, dist) for im in images]
    T_cam_board = np.eye(4)
    T_cam_board[:3, :3] = Rotation.from_matrix(np.stack([p[0][:3, :3] for p in poses])).mean().as_matrix()
    T_cam_board[:3, 3] = np.mean([p[0][:3, 3] for p in poses], axis=0)
    T_base_cam = T_base_board @ np.linalg.inv(T_cam_board)
    return {"T_base_cam": T_base_cam.tolist(), "intrinsics": K.tolist(), "distortion": dist.ravel().tolist(),
            "reprojection_rms_px": round(max(p[1] for p in poses), 4), "touch_fit_rms_mm": round(1000 * touch_rms, 3),
            "images": len(images), "corners_per_image": [p[2] for p in poses],
            "board": {"squares": list(board.squares), "square_m": board.square_m, "marker_m": board.marker_m,
                      "dictionary": board.dictionary}}


def _intrinsics(path: str) -> tuple[np.ndarray, np.ndarray]:
    p = Path(path)
    if not p.is_file():
        raise CalibrationError(f"--intrinsics: {p} not found")
    data = yaml.safe_load(p.read_text()) or {}
    K = np.array(data.get("K", []), dtype=float)
    if K.shape != (3, 3):
        raise CalibrationError(f"{p}: field 'K' must be the 3 x 3 camera matrix, got {data.get('K')!r}")
    return K, np.array(data.get("distortion", [0, 0, 0, 0, 0]), dtype=float)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m real.calibrate", description=__doc__.splitlines()[0])
    ap.add_argument("--images", nargs="+", required=True, help="overhead camera images of the board (not moved between them)")
    ap.add_argument("--intrinsics", required=True, help="YAML with K (3 x 3) and optional distortion")
    ap.add_argument("--touch", nargs=4, action="append", metavar=("ID", "X", "Y", "Z"), required=True,
                    help="an inner corner id and its base-frame position in metres (give 3 or more)")
    ap.add_argument("--squares", default="7x5", help="squares across x down (default 7x5)")
    ap.add_argument("--square-m", type=float, default=0.04)
    ap.add_argument("--marker-m", type=float, default=0.03)
    ap.add_argument("--dictionary", default="DICT_5X5_100")
    ap.add_argument("--out", default="configs/camera_extrinsics.yaml")
    args = ap.parse_args(argv)
    try:
        cols, rows = (int(x) for x in args.squares.lower().split("x"))
        board = Board((cols, rows), args.square_m, args.marker_m, args.dictionary)
        K, dist = _intrinsics(args.intrinsics)
        images = []
        for path in args.images:
            im = cv2.imread(path)
            if im is None:
                raise CalibrationError(f"--images: cannot read {path} as an image")
            images.append(im)
        touched = {int(t[0]): np.array([float(x) for x in t[1:]]) for t in args.touch}
        record = calibrate(images, board, K, dist, touched)
    except (CalibrationError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    atomic_write_bytes(Path(args.out), yaml.safe_dump(record, sort_keys=False).encode())
    print(f"wrote {args.out}: reprojection {record['reprojection_rms_px']} px, touch fit {record['touch_fit_rms_mm']} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
