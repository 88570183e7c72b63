"""Entropy minimisation on unlabelled target images: confident predictions where the model is unsure.

ent = -sum_c p_c log p_c / ln(C), in [0, 1] per pixel; the loss is the Charbonnier-style
penalty mean((ent^2 + 1e-8) ** ita) with ita = 2 (FDA's reference), weighted 0.005
against the supervised loss by the adaptation config.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F


def normalised_entropy(probabilities: torch.Tensor) -> torch.Tensor:
    """(B, H, W) entropy of (B, C, H, W) class probabilities, divided by ln(C); 0 log 0 = 0."""
    c = probabilities.shape[1]
    if c < 2:
        raise ValueError("entropy needs at least two classes")
    plogp = torch.where(probabilities > 0, probabilities * torch.log(probabilities.clamp_min(1e-30)),
                        torch.zeros_like(probabilities))
    return -plogp.sum(1) / math.log(c)


def entropy_loss(logits: torch.Tensor, ita: float = 2.0) -> torch.Tensor:
    """mean((ent^2 + 1e-8) ** ita) of the softmax of (B, C, H, W) logits."""
    ent = normalised_entropy(F.softmax(logits, dim=1))
    return ((ent ** 2 + 1e-8) ** ita).mean()
