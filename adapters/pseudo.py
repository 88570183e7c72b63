"""Pseudo-labels for self-training on the target domain: class-wise confidence thresholds (CBST-style).

Per class c, the threshold is the 66th percentile of the confidences of the pixels predicted
as c (over the whole target set), capped at 0.9; a pixel keeps its predicted class when its
confidence reaches its class's threshold and is set to ignore (255) otherwise. Per-class
thresholds keep rare, hard classes from being thresholded away by the easy background.
Probabilities may be one model's or the average of the three FDA bands' models (``average``).
"""
from __future__ import annotations

import numpy as np
import torch

from graspall.imaging import class_map

IGNORE = 255


def class_thresholds(confidence: np.ndarray, predicted: np.ndarray, classes: int,
                     percentile: float = 66.0, cap: float = 0.9) -> np.ndarray:
    """(classes,) thresholds from per-pixel ``confidence`` (max probability) and ``predicted`` class ids.

    A class nobody predicts gets the cap (it yields no labels anyway).
    """
    if confidence.shape != predicted.shape:
        raise ValueError(f"confidence {confidence.shape} and predictions {predicted.shape} differ in shape")
    if not 0.0 <= percentile <= 100.0:
        raise ValueError(f"percentile must be in [0, 100], got {percentile}")
    out = np.full(classes, cap, dtype=np.float64)
    for c in range(classes):
        values = confidence[predicted == c]
        if values.size:
            out[c] = min(float(np.percentile(values, percentile)), cap)
    return out


def apply_thresholds(confidence: np.ndarray, predicted: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """uint8 labels: the predicted class where its confidence reaches the class threshold, else 255."""
    labels = predicted.astype(np.uint8)
    labels[confidence < thresholds[predicted]] = IGNORE
    return labels


def pseudo_labels(probabilities: np.ndarray, percentile: float = 66.0, cap: float = 0.9) -> tuple[np.ndarray, np.ndarray]:
    """uint8 labels (N, H, W) with 255 where unsure, and the thresholds, from (N, C, H, W) probabilities."""
    confidence = probabilities.max(1)
    predicted = class_map(probabilities, axis=1)
    thresholds = class_thresholds(confidence, predicted, probabilities.shape[1], percentile, cap)
    return apply_thresholds(confidence, predicted, thresholds), thresholds


def average(probabilities: list[torch.Tensor]) -> torch.Tensor:
    """Equal-weight mean of several models' softmax outputs (multi-band transfer)."""
    if not probabilities:
        raise ValueError("no probabilities to average")
    return torch.stack(probabilities).mean(0)
