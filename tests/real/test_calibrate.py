"""The overhead-camera calibration recovers a known camera pose from a rendered ChArUco board."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from real.calibrate import Board, CalibrationError, calibrate, main

K = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])
PX_PER_SQUARE = 120


def pose(rotvec_deg, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(np.deg2rad(rotvec_deg)).as_matrix()
    T[:3, 3] = t
    return T


# Camera 0.9 m above the table looking down (its z axis is the base's -z), slightly tilted; the
# board lies printed side up on the table, turned 20 degrees (its z axis, printed x right and
# y down, points into the table).
T_BASE_CAM = pose([178.0, 3.0, 0.0], [0.45, 0.02, 0.9])
T_BASE_BOARD = pose([0.0, 0.0, 20.0], [0.30, -0.12, 0.0]) @ pose([180.0, 0.0, 0.0], [0.0, 0.0, 0.0])


def render(board: Board, T_base_cam=T_BASE_CAM, noise: float = 2.0, seed: int = 0) -> np.ndarray:
    cols, rows = board.squares
    art = board.charuco().generateImage((cols * PX_PER_SQUARE, rows * PX_PER_SQUARE), marginSize=0)
    T_cam_board = np.linalg.inv(T_base_cam) @ T_BASE_BOARD
    scale = np.diag([board.square_m / PX_PER_SQUARE, board.square_m / PX_PER_SQUARE, 1.0])
    H = K @ np.column_stack([T_cam_board[:3, 0], T_cam_board[:3, 1], T_cam_board[:3, 3]]) @ scale
    image = cv2.warpPerspective(art, H, (640, 480), flags=cv2.INTER_AREA, borderValue=160)
    rng = np.random.default_rng(seed)
    return np.clip(image + rng.normal(0, noise, image.shape), 0, 255).astype(np.uint8)


def touches(board: Board, ids=(0, 5, 18, 23), error_m: float = 0.0005, seed: int = 1) -> dict:
    rng = np.random.default_rng(seed)
    return {i: (T_BASE_BOARD @ np.append(board.corner(i), 1))[:3] + rng.normal(0, error_m, 3) for i in ids}


def test_a_known_camera_pose_is_recovered_within_millimetres():
    board = Board()
    record = calibrate([render(board, seed=s) for s in range(3)], board, K, np.zeros(5), touches(board))
    T = np.array(record["T_base_cam"])
    assert np.linalg.norm(T[:3, 3] - T_BASE_CAM[:3, 3]) < 0.005
    angle = Rotation.from_matrix(T[:3, :3].T @ T_BASE_CAM[:3, :3]).magnitude()
    assert np.rad2deg(angle) < 0.3
    assert record["reprojection_rms_px"] < 1.0 and record["touch_fit_rms_mm"] < 2.0


def test_bad_inputs_are_refused_with_the_reason():
    board = Board()
    with pytest.raises(CalibrationError, match="at least 3"):
        calibrate([render(board)], board, K, np.zeros(5), dict(list(touches(board).items())[:2]))
    with pytest.raises(CalibrationError, match="one line"):
        calibrate([render(board)], board, K, np.zeros(5), touches(board, ids=(0, 1, 2)))
    with pytest.raises(CalibrationError, match="ChArUco corners"):
        calibrate([np.full((480, 640), 128, np.uint8)], board, K, np.zeros(5), touches(board))
    with pytest.raises(CalibrationError, match="corner id 99"):
        board.corner(99)


def test_the_command_writes_the_extrinsics_file_the_driver_reads(tmp_path):
    from real.drivers.realman import load_extrinsics
    board = Board()
    cv2.imwrite(str(tmp_path / "board.png"), render(board))
    (tmp_path / "K.yaml").write_text(yaml.safe_dump({"K": K.tolist()}))
    touch = [a for i, p in touches(board).items() for a in ("--touch", str(i), *map(str, p))]
    out = tmp_path / "extrinsics.yaml"
    assert main(["--images", str(tmp_path / "board.png"), "--intrinsics", str(tmp_path / "K.yaml"), *touch,
                 "--out", str(out)]) == 0
    assert np.linalg.norm(load_extrinsics(out)[:3, 3] - T_BASE_CAM[:3, 3]) < 0.005
    assert main(["--images", str(tmp_path / "nothing.png"), "--intrinsics", str(tmp_path / "K.yaml"), *touch,
                 "--out", str(tmp_path / "other.yaml")]) == 2
    assert not (tmp_path / "other.yaml").exists()
