"""Baselines trained by the same command: RGB-only, RGB-D early fusion and RGB-D two-stream feature fusion.

All three are U-Nets built from the same blocks as GraspALL; their widths are chosen in
``graspall.model.build`` so their sizes are comparable. The two-stream model is a static
multimodal fusion in the spirit of the paper's baselines: an RGB and a depth encoder, fused
at every scale by concatenation and a 1x1 conv, one decoder.
"""
from __future__ import annotations

import torch
from torch import nn

from graspall.model.blocks import Decoder, Encoder, segmentation_loss, stage_widths
from graspall.model.config import ModelConfig


class UNet(nn.Module):
    """RGB-only (3 input channels) or early fusion (RGB and the 2 depth channels stacked: 5)."""

    def __init__(self, cfg: ModelConfig, use_depth: bool):
        super().__init__()
        self.cfg, self.use_depth = cfg, use_depth
        self.encoder = Encoder(5 if use_depth else 3, cfg.width)
        self.decoder = Decoder(cfg.width, cfg.num_classes)
        self.register_buffer("ce_weight", torch.ones(cfg.num_classes))  # set by the trainer from the data

    def forward(self, rgb: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        x = torch.cat([rgb, depth], 1) if self.use_depth else rgb
        feats = self.encoder(x)
        return self.decoder(feats[-1], feats[:3], size=rgb.shape[-2:])

    def losses(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        ce = segmentation_loss(self(batch["rgb"], batch["depth"]), batch["semantic"], self.ce_weight)
        return {"ce": ce, "total": ce}

    def inference_modules(self) -> list[nn.Module]:
        return [self]


class TwoStream(nn.Module):
    """Separate RGB and depth encoders, fused per scale (concat + 1x1 conv), one shared decoder."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        self.rgb_encoder = Encoder(3, cfg.width)
        self.depth_encoder = Encoder(2, cfg.width)
        self.fuse = nn.ModuleList(nn.Sequential(nn.Conv2d(2 * c, c, 1), nn.ReLU(inplace=True))
                                  for c in stage_widths(cfg.width))
        self.decoder = Decoder(cfg.width, cfg.num_classes)
        self.register_buffer("ce_weight", torch.ones(cfg.num_classes))

    def forward(self, rgb: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        fused = [f(torch.cat([a, b], 1)) for f, a, b in zip(self.fuse, self.rgb_encoder(rgb), self.depth_encoder(depth))]
        return self.decoder(fused[-1], fused[:3], size=rgb.shape[-2:])

    losses = UNet.losses
    inference_modules = UNet.inference_modules
