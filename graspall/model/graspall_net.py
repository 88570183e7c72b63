"""GraspALL (Sec. 3): PLC -> luminance alignment and M_L -> structural modelling and M_S -> compensated segmentation.

Forward order, as the paper's data flows:
1. PLC (Eq. 2; Suppl. w_n): the input's luminance CDF picks a curve ID (hard) and weights (soft).
2. Luminance alignment (Eq. 3, training only): a shared encoder-decoder maps I_n to I_max (L1);
   its bottleneck F_en writes slot ID of M_L by EMA (Eq. 4); L_sc pulls F_en towards sum_n w_n M_L^n,
   which is what trains the curves (Eq. 5).
3. Structural modelling (Eq. 6-8): Q from M_L^ID, K and V from the depth encoder; the result F_s is
   decoded to the Canny map of I_max (BCE) and written to slot ID of M_S by EMA.
4. Segmentation (Eq. 9-10): Retinex decomposition into I_L (3 ch) and I_S (1 ch), an encoder for
   each, channel attention against M_L^ID and M_S^ID (and, by default, this frame's F_s),
   concatenation, MLP, decoder to the semantic mask (CE).
At inference only steps 1, 3 (without its decoder) and 4 run, on one RGB-D frame.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from graspall.model.blocks import ChannelAttention, Decoder, Encoder, segmentation_loss
from graspall.model.config import ModelConfig
from graspall.model.plc import CurveBank, FixedIndex, ResponseLibrary, spectral_consistency
from graspall.model.retinex import DecomNet, decomposition_loss


class LightEncoder(nn.Module):
    """A half-width encoder for the 1- and 2-channel inputs, lifted to the bottleneck width."""

    def __init__(self, cin: int, width: int):
        super().__init__()
        self.encoder = Encoder(cin, max(width // 2, 1))
        self.lift = nn.Conv2d(4 * max(width // 2, 1), 4 * width, 1)

    def forward(self, x: torch.Tensor, all_stages: bool = False):
        """(B, 4w, H/16, W/16); with ``all_stages`` also the H/2, H/4, H/8 stage outputs (half width)."""
        feats = self.encoder(x)
        top = self.lift(feats[-1])
        return (top, feats[:3]) if all_stages else top


class GraspALL(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        w, c = cfg.width, 4 * cfg.width
        self.index = (CurveBank(cfg.curves, cfg.curve_points, cfg.temperature, cfg.curve_init)
                      if cfg.plc == "learned" else FixedIndex(cfg.curves, cfg.plc))
        self.lrl = ResponseLibrary(cfg.curves, c, cfg.library_size, cfg.ema_alpha) if cfg.use_lrl else None
        self.srl = ResponseLibrary(cfg.curves, c, cfg.library_size, cfg.ema_alpha) if cfg.use_srl else None
        # Luminance alignment (training only).
        self.align_encoder = Encoder(3, w)
        self.align_decoder = Decoder(w, 3)
        # Structural modelling.
        self.depth_encoder = LightEncoder(2, w)
        self.structure_attention = ChannelAttention(c, cfg.heads)
        self.edge_decoder = Decoder(w, 1, skips=False)  # training only
        # Segmentation.
        self.decom = DecomNet(max(w // 2, 4))
        self.lum_encoder = Encoder(3, w)
        self.str_encoder = LightEncoder(1, w)
        self.lum_attention = ChannelAttention(c, cfg.heads) if cfg.use_lrl else None
        self.live = cfg.structure_source == "library+live"
        kv = c * ((1 if cfg.use_srl else 0) + (1 if self.live else 0))
        self.str_attention = ChannelAttention(c, cfg.heads, kv_channels=kv) if kv else None
        self.mlp = nn.Sequential(nn.Conv2d(2 * c, 2 * c, 1), nn.ReLU(inplace=True), nn.Conv2d(2 * c, c, 1))
        self.seg_decoder = Decoder(w, cfg.num_classes)
        # Optional (ours, off in the paper's model): the depth encoder's H/2..H/8 stages added to the
        # decoder's skips through 1x1 convs, so fine-scale depth reaches the mask and not only the H/16
        # bottleneck through the structural attention.
        half = max(w // 2, 1)
        self.depth_skips = (nn.ModuleList(nn.Conv2d(a, b, 1) for a, b in zip((half, 2 * half, 4 * half), (w, 2 * w, 4 * w)))
                            if cfg.depth_skips else None)
        self.register_buffer("ce_weight", torch.ones(cfg.num_classes))  # set by the trainer from the data

    # --- 1. PLC -------------------------------------------------------------------------------
    def luminance_index(self, rgb: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Curve IDs (B,) and soft weights (B, N). At inference, slots never written in training are
        skipped (they hold zeros), so the ID is the nearest curve that has library features."""
        d = self.index.distances(rgb)  # (B, N)
        library = self.lrl if self.lrl is not None else self.srl
        if not self.training and library is not None and bool(library.filled.any()):
            d = d.masked_fill(~library.filled.unsqueeze(0), float("inf"))
        return d.argmin(1), self.index.weights(d)

    # --- 3. structural modelling ------------------------------------------------------------------
    def structure(self, depth: torch.Tensor, ids: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """F_s = F_de + Attn(Q = M_L^ID, K, V = F_de) (Eq. 6-7; the residual keeps depth detail), and the
        depth encoder's finer stages (for ``depth_skips``)."""
        f_de, stages = self.depth_encoder(depth, all_stages=True)  # (B, C, H/16, W/16)
        query = self.lrl.read(ids) if self.lrl is not None else f_de  # without M_L: depth queries itself
        if query.shape[-2:] != f_de.shape[-2:]:
            query = F.interpolate(query, size=f_de.shape[-2:], mode="bilinear", align_corners=False)
        return f_de + self.structure_attention(query, f_de), stages

    # --- 4. segmentation --------------------------------------------------------------------------
    def segment(self, rgb: torch.Tensor, ids: torch.Tensor, f_s: torch.Tensor,
                decomposed: tuple[torch.Tensor, torch.Tensor], depth_stages: list[torch.Tensor]) -> torch.Tensor:
        i_l, i_s = decomposed  # (B, 3, H, W), (B, 1, H, W)
        lum = self.lum_encoder(i_l)
        f_l = lum[-1]  # (B, C, H/16, W/16)
        f_str = self.str_encoder(i_s)
        if self.lum_attention is not None:
            f_l = f_l + self.lum_attention(f_l, self.lrl.read(ids))
        if self.str_attention is not None:
            sources = []
            if self.srl is not None:
                sources.append(F.interpolate(self.srl.read(ids), size=f_str.shape[-2:], mode="bilinear",
                                             align_corners=False))
            if self.live:
                sources.append(f_s)
            f_str = f_str + self.str_attention(f_str, torch.cat(sources, 1))
        fused = self.mlp(torch.cat([f_str, f_l], 1))  # Eq. 10: MLP(Concat(F_S^en, F_L^en))
        skips = lum[:3]
        if self.depth_skips is not None:
            skips = [f + proj(d) for f, proj, d in zip(skips, self.depth_skips, depth_stages)]
        return self.seg_decoder(fused, skips, size=rgb.shape[-2:])  # (B, K, H, W)

    def forward(self, rgb: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        """Semantic logits (B, K, H, W) for RGB (B, 3, H, W) in [0, 1] and depth (B, 2, H, W)."""
        ids, _ = self.luminance_index(rgb)
        f_s, depth_stages = self.structure(depth, ids)
        return self.segment(rgb, ids, f_s, self.decom(rgb), depth_stages)

    def losses(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """All training losses for a batch; writes the libraries (EMA) as a side effect."""
        cfg, rgb = self.cfg, batch["rgb"]
        ids, weights = self.luminance_index(rgb)
        out: dict[str, torch.Tensor] = {}
        # 2. luminance alignment, M_L, L_sc
        align = self.align_encoder(rgb)
        restored = torch.sigmoid(self.align_decoder(align[-1], align[:3], size=rgb.shape[-2:]))
        out["align"] = (restored - batch["rgb_max"]).abs().mean()
        if self.lrl is not None:
            self.lrl.update(ids, align[-1])
            written = self.lrl.filled.to(weights.dtype)  # soft read over written slots only
            soft = weights * written / (weights * written).sum(1, keepdim=True).clamp_min(1e-12)
            out["sc"] = spectral_consistency(align[-1], self.lrl.read_soft(soft))
        # 3. structural modelling, M_S, L_bce
        f_s, depth_stages = self.structure(batch["depth"], ids)
        edges = self.edge_decoder(f_s, size=rgb.shape[-2:])
        out["bce"] = F.binary_cross_entropy_with_logits(edges, batch["canny_max"])
        if self.srl is not None:
            self.srl.update(ids, f_s)
        # 4. segmentation and the decomposition it rests on
        decomposed = self.decom(rgb)
        out["retinex"] = decomposition_loss(self.decom, rgb, batch["rgb_max"], decomposed)
        logits = self.segment(rgb, ids, f_s, decomposed, depth_stages)
        out["ce"] = segmentation_loss(logits, batch["semantic"], self.ce_weight)
        weights_by_name = {"ce": cfg.w_ce, "align": cfg.w_align, "sc": cfg.w_sc, "bce": cfg.w_bce,
                           "retinex": cfg.w_retinex}
        out["total"] = sum(weights_by_name[k] * v for k, v in out.items())
        return out

    def inference_modules(self) -> list[nn.Module]:
        """The parts that run on a frame at inference (for parameter counts)."""
        parts = [self.index, self.depth_encoder, self.structure_attention, self.decom, self.lum_encoder,
                 self.str_encoder, self.mlp, self.seg_decoder]
        return parts + [m for m in (self.lum_attention, self.str_attention, self.lrl, self.srl, self.depth_skips)
                        if m is not None]
