"""An optional RGB-D depth sensor model: range noise and missing returns, as a structured-light camera has.

Off by default (the dataset's depth is then the renderer's exact depth). When on, it
adds noise growing with the square of range, and holes (0 = invalid) beside depth
edges, on dark surfaces and on surfaces seen at glancing angles.
"""
from __future__ import annotations

import cv2
import numpy as np

from sim.config import DepthNoiseConfig


def surface_slant_deg(depth: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """Angle between each pixel's surface normal and its viewing ray, from the depth map."""
    h, w = depth.shape
    fx, fy, cx, cy = intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2], intrinsics[1, 2]
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    pts = np.stack([(u - cx) / fx * depth, (v - cy) / fy * depth, depth], axis=-1)
    du = np.gradient(pts, axis=1)
    dv = np.gradient(pts, axis=0)
    normal = np.cross(du, dv)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True) + 1e-12
    ray = pts / (np.linalg.norm(pts, axis=-1, keepdims=True) + 1e-12)
    return np.rad2deg(np.arccos(np.clip(np.abs((normal * ray).sum(-1)), 0.0, 1.0)))


def apply_depth_noise(depth: np.ndarray, albedo_grey: np.ndarray, intrinsics: np.ndarray,
                      cfg: DepthNoiseConfig, rng: np.random.Generator) -> np.ndarray:
    """A noisy copy of metric ``depth`` (float32 m, 0 = invalid); ``albedo_grey`` is linear in [0, 1]."""
    if not cfg.enabled:
        return depth.copy()
    valid = depth > 0
    out = depth + rng.normal(0.0, 1.0, depth.shape) * (cfg.sigma_m + cfg.sigma_per_m2 * depth ** 2)
    jump = np.maximum(np.abs(cv2.Sobel(depth, cv2.CV_32F, 1, 0, ksize=3)),
                      np.abs(cv2.Sobel(depth, cv2.CV_32F, 0, 1, ksize=3))) / 4.0
    edges = cv2.dilate((jump > cfg.edge_jump_m).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    holes = edges & (rng.uniform(size=depth.shape) < cfg.edge_hole_probability)
    holes |= (albedo_grey < cfg.dark_albedo) & (rng.uniform(size=depth.shape) < cfg.dark_hole_probability)
    holes |= (surface_slant_deg(depth, intrinsics) > cfg.glancing_deg) & (
        rng.uniform(size=depth.shape) < cfg.glancing_hole_probability)
    # Real holes are blobs, not salt: grow the dropped pixels a little.
    holes = cv2.morphologyEx(holes.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)) > 0
    out[holes | ~valid] = 0.0
    return np.clip(out, 0.0, None).astype(np.float32)
