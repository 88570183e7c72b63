"""TSD-En, the two-stage depth enhancement of Suppl. Sec. 5: bilateral smoothing, then edge-aware hole filling.

Stage 1 (Suppl. eq. D_b): a bilateral filter over valid depth; invalid pixels (0) are kept out
of every average by the intensity kernel (they are metres away from any valid depth) and
stay holes. Stage 2 (Suppl. eq. D_c, w(p, q)): every hole pixel becomes the average of its
valid neighbours weighted by exp(-|grad D_b(q)|^2 / 2 sigma_g^2) * exp(-||p - q||^2 / 2 sigma_s^2).
The paper writes one pass over a neighbourhood; we fill from the hole's rim inwards, one ring
per pass with a small window, so a hole is filled from the surface it sits in and never from
the far side of a depth edge that is farther away than the window. A hole that covers the
edge itself still gets a blend of both sides (the paper's weights cannot tell them apart
once the edge pixels are missing).
"""
from __future__ import annotations

import cv2
import numpy as np


def bilateral(depth: np.ndarray, diameter: int = 5, sigma_space_px: float = 2.0, sigma_depth_m: float = 0.02) -> np.ndarray:
    """Edge-preserving smoothing of valid depth (metres); holes stay 0."""
    valid = depth > 0
    out = cv2.bilateralFilter(depth.astype(np.float32), diameter, sigma_depth_m, sigma_space_px)
    out[~valid] = 0.0
    return out


def _shift(a: np.ndarray, dy: int, dx: int, fill) -> np.ndarray:
    """a[y + dy, x + dx] at every (y, x), ``fill`` outside the image."""
    h, w = a.shape
    out = np.full_like(a, fill)
    ys, yd = (slice(dy, h), slice(0, h - dy)) if dy >= 0 else (slice(0, h + dy), slice(-dy, h))
    xs, xd = (slice(dx, w), slice(0, w - dx)) if dx >= 0 else (slice(0, w + dx), slice(-dx, w))
    out[yd, xd] = a[ys, xs]
    return out


def valid_gradient(depth: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """|grad D| (metres per pixel) from differences between valid neighbours only."""
    grads = []
    for dy, dx in ((0, 1), (1, 0)):
        fwd, bwd = _shift(depth, dy, dx, 0.0), _shift(depth, -dy, -dx, 0.0)
        vf, vb = _shift(valid, dy, dx, False), _shift(valid, -dy, -dx, False)
        g = np.where(vf & vb, (fwd - bwd) / 2, np.where(vf, fwd - depth, np.where(vb, depth - bwd, 0.0)))
        grads.append(np.where(valid, g, 0.0))
    return np.hypot(*grads)


def fill_holes(depth: np.ndarray, radius: int = 2, sigma_space_px: float = 1.5, sigma_grad_m: float = 0.01,
               max_passes: int = 32) -> np.ndarray:
    """Fill zero pixels ring by ring from valid neighbours, down-weighting neighbours on steep depth."""
    d = depth.astype(np.float32).copy()
    valid = d > 0
    grad = valid_gradient(d, valid)
    offsets = [(dy, dx) for dy in range(-radius, radius + 1) for dx in range(-radius, radius + 1) if dy or dx]
    for _ in range(max_passes):
        holes = ~valid
        if not holes.any():
            break
        num = np.zeros_like(d)
        den = np.zeros_like(d)
        for dy, dx in offsets:
            vq = _shift(valid, dy, dx, False)
            w = np.exp(-_shift(grad, dy, dx, 0.0) ** 2 / (2 * sigma_grad_m ** 2)) * np.exp(-(dy * dy + dx * dx) / (2 * sigma_space_px ** 2))
            w = np.where(vq, w, 0.0)
            num += w * _shift(d, dy, dx, 0.0)
            den += w
        ring = holes & (den > 1e-6)
        if not ring.any():
            break
        d[ring] = num[ring] / den[ring]
        valid |= ring  # filled pixels get zero gradient: they are interpolated, hence smooth
    return d


def enhance_depth(depth: np.ndarray, **bilateral_args) -> np.ndarray:
    """TSD-En: bilateral filtering then gradient- and distance-weighted hole filling (metres in, metres out)."""
    if depth.ndim != 2:
        raise ValueError(f"depth: expected (H, W) metres, got shape {depth.shape}")
    clean = np.where(np.isfinite(depth), depth, 0.0).astype(np.float32)
    return fill_holes(bilateral(clean, **bilateral_args))
