"""Building blocks shared by GraspALL and the baselines: conv stages, a U-Net encoder/decoder, channel attention."""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def class_weights(masks, classes: int, exponent: float) -> torch.Tensor:
    """Median-frequency balancing, (median f / f_c) ** exponent, from uint8 masks (255 ignored)."""
    counts = torch.bincount(torch.as_tensor(masks).flatten().long().clamp(max=classes), minlength=classes + 1)
    freq = counts[:classes].double() / counts[:classes].sum().clamp_min(1)
    present = freq > 0
    w = torch.ones(classes, dtype=torch.float64)
    w[present] = (freq[present].median() / freq[present]) ** exponent
    return w.float()


def segmentation_loss(logits: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Cross-entropy against the semantic mask (255 = ignore), class-weighted."""
    return F.cross_entropy(logits, target, weight=weight, ignore_index=255)


def conv_block(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    """Two 3x3 convs with batch norm and ReLU; the first may downsample."""
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, 1, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True),
    )


def stage_widths(width: int) -> list[int]:
    """Channels of the four stride-2 stages (H/2, H/4, H/8, H/16)."""
    return [width, 2 * width, 4 * width, 4 * width]


class Encoder(nn.Module):
    """Four stride-2 stages; returns every stage's output, the last one being the bottleneck (H/16)."""

    def __init__(self, cin: int, width: int):
        super().__init__()
        widths = stage_widths(width)
        self.stages = nn.ModuleList(conv_block(a, b, stride=2) for a, b in zip([cin] + widths[:-1], widths))

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        feats = []
        for stage in self.stages:
            x = stage(x)
            feats.append(x)
        return feats  # [(B, w, H/2, W/2), (B, 2w, H/4), (B, 4w, H/8), (B, 4w, H/16)]


class Decoder(nn.Module):
    """Upsampling decoder from the bottleneck to full resolution, with optional U-Net skips."""

    def __init__(self, width: int, cout: int, skips: bool = True):
        super().__init__()
        w = stage_widths(width)
        self.skips = skips
        ins = [w[3] + (w[2] if skips else 0), w[2] + (w[1] if skips else 0), w[1] + (w[0] if skips else 0)]
        outs = [w[2], w[1], w[0]]
        self.ups = nn.ModuleList(conv_block(a, b) for a, b in zip(ins, outs))
        # The head works at H/2 and only its few output channels are upsampled: full-resolution
        # convolutions would cost more than the rest of the decoder together on a CPU.
        self.head = nn.Conv2d(w[0], cout, 1)

    def forward(self, bottleneck: torch.Tensor, skip_feats: list[torch.Tensor] | None = None,
                size: tuple[int, int] | None = None) -> torch.Tensor:
        x = bottleneck
        for i, up in enumerate(self.ups):
            skip = skip_feats[2 - i] if (self.skips and skip_feats is not None) else None
            target = skip.shape[-2:] if skip is not None else (x.shape[-2] * 2, x.shape[-1] * 2)
            x = F.interpolate(x, size=target, mode="bilinear", align_corners=False)
            x = up(torch.cat([x, skip], 1) if skip is not None else x)
        size = size or (x.shape[-2] * 2, x.shape[-1] * 2)
        return F.interpolate(self.head(x), size=size, mode="bilinear", align_corners=False)


class ChannelAttention(nn.Module):
    """Transposed (channel-wise) multi-head attention, Q from one map and K, V from another.

    Eq. (5)-(6) of the paper write Q K over HW x C tokens; we form the C x C score per head
    (Restormer's MDTA) so the cost is O(HW C^2) instead of O((HW)^2 C): cheap at any resolution.
    Q and K are L2-normalised over positions and scaled by a learnt temperature per head.
    """

    def __init__(self, channels: int, heads: int, kv_channels: int | None = None):
        super().__init__()
        assert channels % heads == 0, f"{channels} channels do not split into {heads} heads"
        self.heads = heads
        self.q = nn.Conv2d(channels, channels, 1, bias=False)
        self.kv = nn.Conv2d(kv_channels or channels, 2 * channels, 1, bias=False)
        self.proj = nn.Conv2d(channels, channels, 1, bias=False)
        self.temperature = nn.Parameter(torch.ones(heads, 1, 1))

    def forward(self, query: torch.Tensor, source: torch.Tensor) -> torch.Tensor:
        b, c, h, w = query.shape
        if source.shape[-2:] != (h, w):
            source = F.interpolate(source, size=(h, w), mode="bilinear", align_corners=False)
        q = self.q(query).reshape(b, self.heads, c // self.heads, h * w)  # (B, heads, C/heads, HW)
        k, v = self.kv(source).reshape(b, 2, self.heads, c // self.heads, h * w).unbind(1)
        q, k = F.normalize(q, dim=-1), F.normalize(k, dim=-1)
        score = torch.softmax(q @ k.transpose(-2, -1) * self.temperature, dim=-1)  # (B, heads, C/h, C/h)
        return self.proj((score @ v).reshape(b, c, h, w))  # (B, C, H, W)
