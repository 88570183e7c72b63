"""What a real lens and camera pipeline do to a frame beyond the sensor: vignetting, blur, tone curve, JPEG.

All of it is off in the training sim; the real-like domain (``optics`` in
configs/dataset_real_like.yaml) turns it on to measure sim-to-real adaptation honestly.
"""
from __future__ import annotations

import cv2
import numpy as np

from sim.config import OpticsConfig


def vignette(size: tuple[int, int], strength: float) -> np.ndarray:
    """(H, W) gain falling from 1 at the centre to ``1 - strength`` at the corners (cos^4-like, quadratic in r)."""
    h, w = size
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    r2 = ((xx - (w - 1) / 2) ** 2 + (yy - (h - 1) / 2) ** 2) / (((w - 1) / 2) ** 2 + ((h - 1) / 2) ** 2)
    return 1.0 - strength * r2


def lens(radiance: np.ndarray, cfg: OpticsConfig) -> np.ndarray:
    """Linear radiance after the lens: light fall-off towards the corners, then defocus blur."""
    out = radiance
    if cfg.vignetting > 0:
        out = out * vignette(out.shape[:2], cfg.vignetting)[..., None]
    if cfg.blur_sigma_px > 0:
        out = cv2.GaussianBlur(out, (0, 0), cfg.blur_sigma_px)
    return out


_FILMIC_AT_1 = (2.51 + 0.03) / (2.43 + 0.59 + 0.14)


def filmic(x: np.ndarray) -> np.ndarray:
    """A camera-like S-shaped tone curve on [0, 1] (Narkowicz's ACES fit, scaled so 1 stays 1):
    a toe that deepens shadows and a shoulder that rolls off highlights."""
    return np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14) / _FILMIC_AT_1, 0.0, 1.0)


def jpeg_round_trip(rgb: np.ndarray, quality: int) -> np.ndarray:
    """``rgb`` (H, W, 3) uint8 as it comes back from JPEG compression at ``quality``."""
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
