"""Fourier domain adaptation (Yang & Soatto, CVPR 2020): a source image with a target image's low-frequency amplitude.

Per channel, the 2-D spectra of source and target are taken; the source keeps its phase
(where things are) and takes the target's amplitude (how the camera renders them) inside
a low-frequency window of half-width b = floor(min(h, w) * L) around DC. L = 0.01 is the
default band; 0.05 and 0.09 the others.

The window is the reference numpy variant's: frequencies -b..b on each axis, a centred
(2b+1)^2 block after fftshift (on the unshifted spectrum, corner blocks of b+1 and b rows and
columns). Being symmetric, it keeps the spectrum Hermitian, so the restyled image is exactly
real and has exactly the target's amplitude there. (The reference torch code swaps -b..b-1,
whose lone -b line is then halved by taking the real part.)
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F


def window(h: int, w: int, L: float) -> int:
    """b = floor(min(h, w) * L), the half-width of the swapped low-frequency block."""
    if not 0.0 <= L < 0.5:
        raise ValueError(f"FDA band L must be in [0, 0.5), got {L}")
    return int(math.floor(min(h, w) * L))


def low_frequency_mask(h: int, w: int, b: int, device: torch.device | None = None) -> torch.Tensor:
    """(h, w) bool: frequencies -b..b on both axes of an unshifted spectrum."""
    if 2 * b + 1 > min(h, w):
        raise ValueError(f"FDA window {2 * b + 1} is wider than the {h} x {w} image")
    rows = torch.zeros(h, dtype=torch.bool, device=device)
    cols = torch.zeros(w, dtype=torch.bool, device=device)
    if b > 0:
        rows[:b + 1], rows[h - b:] = True, True
        cols[:b + 1], cols[w - b:] = True, True
    return rows[:, None] & cols[None, :]


def fda(source: torch.Tensor, target: torch.Tensor, L: float = 0.01, clip: bool = True) -> torch.Tensor:
    """``source`` (B, C, H, W) restyled by ``target`` (B, C, h, w; resized to H x W) at band ``L``.

    Images are float in [0, 1] (FDA is linear, so this equals swapping on 0-255 and scaling);
    ``clip`` keeps the result in [0, 1] as the networks expect. L = 0 returns the source.
    """
    if source.ndim != 4 or target.ndim != 4 or source.shape[:2] != target.shape[:2]:
        raise ValueError(f"FDA needs (B, C, H, W) source and target with the same B and C, got "
                         f"{tuple(source.shape)} and {tuple(target.shape)}")
    h, w = source.shape[-2:]
    b = window(h, w, L)
    if b == 0:
        return source.clone()
    if target.shape[-2:] != (h, w):
        target = F.interpolate(target, size=(h, w), mode="bilinear", align_corners=False, antialias=True)
    fs = torch.fft.fft2(source.double())
    ft = torch.fft.fft2(target.double())
    mask = low_frequency_mask(h, w, b, source.device)
    amplitude = torch.where(mask, ft.abs(), fs.abs())
    out = torch.fft.ifft2(torch.polar(amplitude, fs.angle())).real.to(source.dtype)
    return out.clamp(0.0, 1.0) if clip else out
