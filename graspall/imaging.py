"""Image conventions shared by every part: luminance, and metric depth <-> uint16 millimetres.

Luminance is the paper's definition: the mean of the image's grey-level histogram (0-255).
Depth is float32 metres in memory (0 = invalid) and uint16 millimetres on disk and on the wire.
"""
from __future__ import annotations

import numpy as np

# ITU-R BT.601 weights, the ones OpenCV's RGB->GRAY uses, so every part agrees on "grey".
GREY_WEIGHTS = np.array([0.299, 0.587, 0.114], dtype=np.float64)
DEPTH_MM_MAX = 65535  # uint16 ceiling: 65.535 m, far beyond any indoor sensor


def grey(rgb: np.ndarray) -> np.ndarray:
    """uint8 grey levels of an (H, W, 3) uint8 RGB image."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"expected an (H, W, 3) uint8 RGB image, got {rgb.dtype} {rgb.shape}")
    g = rgb.astype(np.float64) @ GREY_WEIGHTS
    return np.clip(np.rint(g), 0, 255).astype(np.uint8)


def grey_histogram(rgb: np.ndarray, bins: int = 256) -> np.ndarray:
    """Normalised histogram of the grey levels over ``bins`` equal intervals of 0-255."""
    counts = np.bincount(grey(rgb).ravel(), minlength=256).astype(np.float64)
    if bins != 256:
        if 256 % bins:
            raise ValueError(f"bins must divide 256, got {bins}")
        counts = counts.reshape(bins, 256 // bins).sum(axis=1)
    return counts / counts.sum()


def luminance(rgb: np.ndarray) -> float:
    """Mean of the grey-level histogram, 0-255 (the paper's image luminance)."""
    hist = grey_histogram(rgb)
    return float(hist @ np.arange(256))


def depth_to_mm(depth_m: np.ndarray) -> np.ndarray:
    """float metres (0 or non-finite = invalid) -> uint16 millimetres (0 = invalid), rounded to the nearest.

    Raises instead of clipping: a negative depth, or one beyond the uint16 range, is a bug upstream.
    """
    mm = np.multiply(depth_m, 1000.0, dtype=np.float64)
    invalid = ~np.isfinite(mm)
    if invalid.any():
        mm[invalid] = 0.0
    np.rint(mm, out=mm)
    if mm.size and mm.min() < 0:
        raise ValueError(f"negative depth {mm.min() / 1000:.3f} m: invalid pixels must be 0 or NaN")
    if mm.size and mm.max() > DEPTH_MM_MAX:
        raise ValueError(f"depth {mm.max() / 1000:.3f} m exceeds the uint16 millimetre range")
    return mm.astype(np.uint16)


def mm_to_depth(depth_mm: np.ndarray) -> np.ndarray:
    """uint16 millimetres (0 = invalid) -> float32 metres (0 = invalid)."""
    if depth_mm.dtype != np.uint16:
        raise ValueError(f"expected uint16 millimetres, got {depth_mm.dtype}")
    return depth_mm.astype(np.float32) / 1000.0


def class_map(scores, axis: int = 0) -> np.ndarray:
    """uint8 class ids from per-pixel class scores: the index of the highest score along ``axis`` (the
    first of equals, as ``argmax`` takes it), for (K, H, W) or (B, K, H, W) logits or probabilities, a numpy
    array or a CPU torch tensor.

    The same ids as ``argmax`` (for scores without NaN), several times faster: an argmax over the class
    axis of one 256 x 256 frame's ten logits took 11-17 ms in torch at 2 threads and 4.4 ms in numpy, this
    running maximum over the classes 2.5 ms (``bench/results/class_map/``).
    """
    if hasattr(scores, "detach"):  # a torch tensor
        scores = scores.detach().cpu().numpy()
    scores = np.moveaxis(np.asarray(scores), axis, 0)
    if not 1 <= scores.shape[0] <= 256:
        raise ValueError(f"expected 1 to 256 classes along axis {axis}, got {scores.shape[0]}")
    best = scores[0].copy()
    ids = np.zeros(best.shape, np.uint8)
    better = np.empty(best.shape, bool)
    for c in range(1, scores.shape[0]):
        np.greater(scores[c], best, out=better)  # strictly: an equal score keeps the lower class
        np.copyto(ids, c, where=better)
        np.maximum(best, scores[c], out=best)
    return ids
