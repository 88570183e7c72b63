"""A trained checkpoint as the grasp loop's segmenter: one RGB-D frame in, a class-id mask at frame size out.

The checkpoint may be an exported ``.onnx`` file (``graspall.export``): it then runs in ONNX Runtime.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from graspall.grasp import Window
from graspall.hal import Observation
from graspall.model import CheckpointError
from graspall.model.inputs import prepare, to_tensors


@torch.inference_mode()
def predict_logits(model: torch.nn.Module, rgb: list[np.ndarray], depth: list[np.ndarray], size: int,
                   depth_scale_m: float, depth_enhance: bool = False) -> torch.Tensor:
    """(B, K, H, W) logits at the frames' size for uint8 RGB frames and metric depth frames of one size."""
    frames = [prepare(c, d, size, depth_scale_m, depth_enhance) for c, d in zip(rgb, depth)]
    rgb_t, depth_t = to_tensors(np.stack([f[0] for f in frames]), np.stack([f[1] for f in frames]))
    logits = model(rgb_t, depth_t)
    h, w = rgb[0].shape[:2]
    if logits.shape[-2:] != (h, w):
        logits = F.interpolate(logits, size=(h, w), mode="bilinear", align_corners=False)
    return logits


class ModelSegmenter:
    """``graspall.loop.Segmenter`` backed by a checkpoint; maps its categories onto the loop's class names."""

    def __init__(self, checkpoint: str | Path, class_names: list[str] | None = None, depth_enhance: bool | None = None,
                 threads: int | None = None):
        from graspall.export import load_predictor  # a .pt checkpoint, or an exported .onnx (ONNX Runtime)
        if threads:
            torch.set_num_threads(threads)
        self.model, self.cfg, payload = load_predictor(checkpoint, threads)
        self.categories: list[str] = payload["categories"]
        self.path = Path(checkpoint)
        self.depth_enhance = self.cfg.train.depth_enhance if depth_enhance is None else depth_enhance
        names = self.categories if class_names is None else list(class_names)
        unknown = [c for c in self.categories if c not in names]
        if unknown:
            raise CheckpointError(f"{checkpoint}: the model predicts {unknown}, which the loop has no basket "
                                  f"class for (loop classes: {names})")
        # model id (1..K) -> loop id (1..len(names)); background stays 0
        self.to_loop = np.array([0] + [names.index(c) + 1 for c in self.categories], dtype=np.uint8)

    def segment(self, observation: Observation, window: Window | None = None) -> np.ndarray:
        rgb, depth = observation.rgb, observation.depth
        if window is not None:  # the closer look: the square alone, at the network's input size
            r0, c0, side = window
            rgb, depth = rgb[r0:r0 + side, c0:c0 + side], depth[r0:r0 + side, c0:c0 + side]
        logits = predict_logits(self.model, [rgb], [depth], self.cfg.model.input_size,
                                self.cfg.model.depth_scale_m, self.depth_enhance)
        return self.to_loop[logits[0].argmax(0).numpy()]
