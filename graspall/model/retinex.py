"""Retinex decomposition N_Retinex (Sec. 3.3.1, Eq. 8), a small DecomNet trained from scratch.

The paper uses RetinexNet's decomposition network; no pretrained weights exist here, so this
one is trained on the same-scene illumination pairs every MIGG group provides, with
RetinexNet's decomposition losses: each image is rebuilt from its own reflectance and
illumination, and from the other image's reflectance (the scene is the same, so reflectance
should be too), and the illumination map is kept smooth where the reflectance is.
I_L is the 3-channel map (reflectance), I_S the 1-channel map (illumination).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class DecomNet(nn.Module):
    """RGB (B, 3, H, W) in [0, 1] -> reflectance (B, 3, H, W) and illumination (B, 1, H, W), both in [0, 1]."""

    def __init__(self, width: int = 16, layers: int = 3):
        super().__init__()
        # RetinexNet feeds max(R, G, B) beside the image: a free, strong hint of illumination.
        body = [nn.Conv2d(4, width, 3, 1, 1), nn.ReLU(inplace=True)]
        for _ in range(layers - 1):
            body += [nn.Conv2d(width, width, 3, 1, 1), nn.ReLU(inplace=True)]
        self.body = nn.Sequential(*body, nn.Conv2d(width, 4, 3, 1, 1))

    def forward(self, rgb: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([rgb.amax(1, keepdim=True), rgb], 1)
        out = torch.sigmoid(self.body(x))
        return out[:, :3], out[:, 3:]


def _gradients(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    gx = F.pad(x[..., :, 1:] - x[..., :, :-1], (0, 1, 0, 0)).abs()
    gy = F.pad(x[..., 1:, :] - x[..., :-1, :], (0, 0, 0, 1)).abs()
    return gx, gy


def smoothness(illumination: torch.Tensor, reflectance: torch.Tensor) -> torch.Tensor:
    """RetinexNet's structure-aware smoothness: illumination gradients, forgiven where reflectance has edges."""
    grey = reflectance.mean(1, keepdim=True)
    ix, iy = _gradients(illumination)
    rx, ry = _gradients(grey)
    return (ix * torch.exp(-10 * rx) + iy * torch.exp(-10 * ry)).mean()


def decomposition_loss(net: DecomNet, low: torch.Tensor, high: torch.Tensor,
                       decomposed_low: tuple[torch.Tensor, torch.Tensor] | None = None) -> torch.Tensor:
    """RetinexNet's loss on a (darker, brighter) pair of the same scene, weights as in its release."""
    r_low, i_low = decomposed_low if decomposed_low is not None else net(low)
    r_high, i_high = net(high)
    recon = (r_low * i_low - low).abs().mean() + (r_high * i_high - high).abs().mean()
    mutual = (r_high * i_low - low).abs().mean() + (r_low * i_high - high).abs().mean()
    equal_r = (r_low - r_high.detach()).abs().mean()
    smooth = smoothness(i_low, r_low) + smoothness(i_high, r_high)
    return recon + 0.001 * mutual + 0.1 * equal_r + 0.1 * smooth
