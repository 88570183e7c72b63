"""Frames to network inputs: checks on what comes in, resizing to the model's size, the depth encoding.

One function for training, evaluation and the grasp loop, so the three can never disagree.
Depth enters as two channels: height above the frame's median depth in ``depth_scale_m``
units (0 where invalid) and the validity mask.
"""
from __future__ import annotations

import cv2
import numpy as np
import torch

from graspall.depth import enhance_depth

DEPTH_RANGE_M = (0.05, 20.0)  # a median valid depth outside this is not metres from an RGB-D sensor


class InputError(ValueError):
    """An RGB or depth frame is not what the model takes; the message says what was expected."""


def median_valid_depth(depth: np.ndarray) -> float:
    """The median of the frame's valid (finite, positive) depths; 0 when there is none."""
    valid = np.isfinite(depth) & (depth > 0)
    return float(np.median(depth[valid])) if valid.any() else 0.0


def check_frame(rgb: np.ndarray, depth: np.ndarray) -> float:
    """Refuse wrong channel counts, dtypes, mismatched sizes and depth that is not in metres; returns the median
    valid depth (m), which the depth encoding measures heights from."""
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise InputError(f"rgb: expected (H, W, 3), got shape {rgb.shape}")
    if rgb.dtype != np.uint8:
        raise InputError(f"rgb: expected uint8 0-255, got {rgb.dtype}")
    if depth.ndim != 2:
        raise InputError(f"depth: expected (H, W) metres, got shape {depth.shape}")
    if depth.shape != rgb.shape[:2]:
        raise InputError(f"depth {depth.shape} and rgb {rgb.shape[:2]} differ in size; register them first")
    if not np.issubdtype(depth.dtype, np.floating):
        raise InputError(f"depth: expected float metres, got {depth.dtype} (uint16 millimetres? use "
                         "graspall.imaging.mm_to_depth)")
    median = median_valid_depth(depth)
    if median == 0.0:  # valid depths are positive, so only a frame without one has this median
        raise InputError("depth: no valid pixel (all zero or non-finite)")
    if not DEPTH_RANGE_M[0] <= median <= DEPTH_RANGE_M[1]:
        hint = " (millimetres? divide by 1000)" if median > DEPTH_RANGE_M[1] else ""
        raise InputError(f"depth: median valid value {median:.3g} is outside {DEPTH_RANGE_M} metres{hint}")
    return median


def encode_depth(depth: np.ndarray, scale_m: float, median: float | None = None) -> np.ndarray:
    """(2, H, W) float32: height above ``median`` (default: this frame's median valid depth) in units of scale_m,
    and validity."""
    valid = np.isfinite(depth) & (depth > 0)
    median = median_valid_depth(depth) if median is None else median
    height = np.where(valid, (median - np.nan_to_num(depth)) / scale_m, 0.0)
    return np.stack([height, valid]).astype(np.float32)


def prepare(rgb: np.ndarray, depth: np.ndarray, size: int, depth_scale_m: float,
            depth_enhance: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """A frame at the model's size: RGB (size, size, 3) uint8 and depth (2, size, size) float32."""
    median = check_frame(rgb, depth)
    if depth_enhance:
        depth = enhance_depth(depth)
        median = median_valid_depth(depth)
    if rgb.shape[:2] != (size, size):
        rgb = cv2.resize(rgb, (size, size), interpolation=cv2.INTER_AREA)
    if depth.shape != (size, size):
        # Nearest-neighbour resizing picks whole pixels, and the encoding is pixel by pixel: picking the depths
        # first and encoding the picks gives the same channels for a quarter of the work (the median is the
        # whole frame's, measured once). cv2 resizes 32- and 64-bit floats only; others are widened first.
        if depth.dtype not in (np.float32, np.float64):
            depth = depth.astype(np.float32)
        depth = cv2.resize(depth, (size, size), interpolation=cv2.INTER_NEAREST)
    return rgb, encode_depth(depth, depth_scale_m, median)


def to_tensors(rgb: np.ndarray, depth: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    """Batched tensors from (B, H, W, 3) uint8 and (B, 2, H, W) float32 arrays (or single frames)."""
    if rgb.ndim == 3:
        rgb, depth = rgb[None], depth[None]
    rgb_t = torch.from_numpy(np.ascontiguousarray(rgb)).permute(0, 3, 1, 2).float() / 255.0
    return rgb_t, torch.from_numpy(np.ascontiguousarray(depth)).float()
