"""The Parametric Luminance Curve bank (Sec. 3.1, Eq. 2; Suppl. Sec. 2) and the response libraries (Eq. 4).

Choices the paper leaves open, made here:
- H_R is compared as a cumulative histogram (the luminance CDF at R points) and every curve
  C(P_n) = cumsum(softmax(P_n)) is a monotone CDF from ~0 to 1. The distance
  mean_i |H_i - C_n,i| is then the 1-D Wasserstein distance between luminance distributions
  (in units of the 0-255 range), so "most matching points" means "closest luminance pattern",
  and a small temperature gives a sharp but differentiable assignment.
- A library slot is a (C, s, s) feature map; an EMA step per batch moves each selected slot
  towards the mean feature of the batch images assigned to it. A slot that was never written
  takes its first feature as is (a zero start would drag every early read towards zero).
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from graspall.imaging import GREY_WEIGHTS


def grey_histogram(rgb: torch.Tensor, bins: int) -> torch.Tensor:
    """(B, bins) normalised grey-level histograms of (B, 3, H, W) RGB in [0, 1] (as graspall.imaging)."""
    weights = torch.tensor(GREY_WEIGHTS, dtype=rgb.dtype, device=rgb.device).view(1, 3, 1, 1)
    levels = torch.round((rgb * 255.0 * weights).sum(1)).clamp(0, 255).long().flatten(1)  # (B, HW)
    counts = torch.zeros(rgb.shape[0], 256, dtype=rgb.dtype, device=rgb.device)
    counts.scatter_add_(1, levels, torch.ones_like(levels, dtype=rgb.dtype))
    counts = counts.view(rgb.shape[0], bins, 256 // bins).sum(-1)
    return counts / counts.sum(1, keepdim=True)


def histogram_mean(rgb: torch.Tensor) -> torch.Tensor:
    """(B,) luminance: mean of the grey-level histogram, 0-255."""
    hist = grey_histogram(rgb, 256)
    return hist @ torch.arange(256, dtype=rgb.dtype, device=rgb.device)


def ladder_levels(n: int) -> torch.Tensor:
    """n grey levels on a geometric ladder from 4 to 200: dense in the dark, where images differ most."""
    return torch.tensor([4.0 * (50.0 ** (i / max(n - 1, 1))) for i in range(n)])


class CurveBank(nn.Module):
    """N learnable luminance curves of R points, matched against an image's cumulative histogram."""

    def __init__(self, curves: int = 12, points: int = 256, temperature: float = 0.02, init: str = "ladder"):
        super().__init__()
        self.points, self.temperature = points, temperature
        if init == "ladder":
            # Raw parameters whose softmax is a Gaussian-shaped density around each ladder level.
            centres = ladder_levels(curves).view(-1, 1) / 256.0 * points
            spread = 0.35 * centres + 2.0 * points / 256.0
            x = torch.arange(points, dtype=torch.float32).view(1, -1) + 0.5
            raw = -0.5 * ((x - centres) / spread) ** 2
        else:
            raw = 0.01 * torch.randn(curves, points, generator=torch.Generator().manual_seed(0))
        self.raw = nn.Parameter(raw)  # P: (N, R)

    def curves(self) -> torch.Tensor:
        """(N, R) monotone curves C(P_n) in (0, 1]."""
        return torch.cumsum(torch.softmax(self.raw, dim=1), dim=1)

    def distances(self, rgb: torch.Tensor) -> torch.Tensor:
        """(B, N) mean |H - C(P_n)| between each image's luminance CDF and each curve."""
        cdf = torch.cumsum(grey_histogram(rgb, self.points), dim=1)  # (B, R)
        return (cdf.unsqueeze(1) - self.curves().unsqueeze(0)).abs().mean(-1)

    def weights(self, distances: torch.Tensor) -> torch.Tensor:
        """Soft assignment w_n = softmax(-d_n / tau) (Suppl. Sec. 2); the hard ID is the argmin (Eq. 2)."""
        return torch.softmax(-distances / self.temperature, dim=1)


class FixedIndex(nn.Module):
    """Non-learnable luminance index for the ablations: one slot, or the nearest histogram-mean level."""

    def __init__(self, curves: int, mode: str):
        super().__init__()
        self.mode, self.n = mode, curves
        self.register_buffer("levels", ladder_levels(curves))

    def distances(self, rgb: torch.Tensor) -> torch.Tensor:
        """(B, N): "none" puts every image nearest slot 0; "histogram-mean" measures |mean - level| / 256."""
        if self.mode == "none":
            d = torch.ones(rgb.shape[0], self.n, dtype=rgb.dtype, device=rgb.device)
            d[:, 0] = 0.0
            return d
        return (histogram_mean(rgb).unsqueeze(1) - self.levels.unsqueeze(0)).abs() / 256.0

    def weights(self, distances: torch.Tensor) -> torch.Tensor:
        """One-hot on the nearest slot: nothing here is learnt."""
        return F.one_hot(distances.argmin(1), self.n).to(distances.dtype)


class ResponseLibrary(nn.Module):
    """N feature slots M^1..M^N, written by EMA (Eq. 4) and read by hard ID or soft weights."""

    def __init__(self, slots: int, channels: int, size: int, alpha: float = 0.05):
        super().__init__()
        self.alpha, self.size = alpha, size
        self.register_buffer("slots", torch.zeros(slots, channels, size, size))
        self.register_buffer("filled", torch.zeros(slots, dtype=torch.bool))

    @torch.no_grad()
    def update(self, ids: torch.Tensor, features: torch.Tensor) -> None:
        """M^n <- (1 - alpha) M^n + alpha * mean(features of the batch images with ID n), for each n present."""
        pooled = F.adaptive_avg_pool2d(features.detach().float(), self.size)  # (B, C, s, s)
        for n in torch.unique(ids).tolist():
            mean = pooled[ids == n].mean(0)
            if self.filled[n]:
                self.slots[n].mul_(1.0 - self.alpha).add_(self.alpha * mean)
            else:
                self.slots[n].copy_(mean)
                self.filled[n] = True

    def read(self, ids: torch.Tensor) -> torch.Tensor:
        """(B, C, s, s) slot of each image's ID."""
        return self.slots[ids]

    def read_soft(self, weights: torch.Tensor) -> torch.Tensor:
        """(B, C, s, s) sum_n w_n M^n (Suppl. Sec. 2): differentiable in the weights."""
        return torch.einsum("bn,nchw->bchw", weights, self.slots)


def spectral_consistency(features: torch.Tensor, library_soft: torch.Tensor) -> torch.Tensor:
    """L_sc = || F_en - sum_n w_n M_L^n ||_1 (mean), with F_en pooled to the library's slot size."""
    pooled = F.adaptive_avg_pool2d(features, library_soft.shape[-1])
    return (pooled - library_soft).abs().mean()


def entropy_bits(weights: torch.Tensor) -> float:
    """Mean entropy of soft assignments in bits (a diagnostic of how decided the PLC is)."""
    return float(-(weights.clamp_min(1e-12) * weights.clamp_min(1e-12).log()).sum(1).mean() / math.log(2))
