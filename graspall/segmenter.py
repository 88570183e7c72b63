"""A trained checkpoint as the grasp loop's segmenter: one RGB-D frame in, a class-id mask at frame size out.

The checkpoint may be an exported ``.onnx`` file (``graspall.export``): it then runs in ONNX Runtime.
With ``turns`` > 1 the frame is segmented in that many of its eight right-angle turns and mirrors
(the shipped models are trained on all eight) and the class probabilities are averaged, each turned
back first: test-time augmentation, one batch through the network.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from graspall.grasp import Window
from graspall.hal import Observation
from graspall.imaging import class_map
from graspall.model import CheckpointError
from graspall.model.inputs import prepare, to_tensors


# The eight right-angle turns and mirrors of a square image as (transpose, flipped axes), the identity first.
TURNS = ((False, ()), (True, (3,)), (False, (2, 3)), (True, (2,)),  # rotations by 0, 90, 180, 270 degrees
         (False, (3,)), (False, (2,)), (True, ()), (True, (2, 3)))  # and their mirrors


def turn_batch(x: torch.Tensor, transpose: bool, flips: tuple[int, ...]) -> torch.Tensor:
    """(B, C, H, W) ``x`` in one of ``TURNS``."""
    x = x.transpose(2, 3) if transpose else x
    return x.flip(flips) if flips else x


def unturn_batch(x: torch.Tensor, transpose: bool, flips: tuple[int, ...]) -> torch.Tensor:
    """``turn_batch`` undone."""
    x = x.flip(flips) if flips else x
    return x.transpose(2, 3) if transpose else x


@torch.inference_mode()
def predict_logits(model: torch.nn.Module, rgb: list[np.ndarray], depth: list[np.ndarray], size: int,
                   depth_scale_m: float, depth_enhance: bool = False, turns: int = 1) -> torch.Tensor:
    """(B, K, H, W) logits at the frames' size for uint8 RGB frames and metric depth frames of one size.

    With ``turns`` > 1 (up to 8): the log of the class probabilities averaged over the first ``turns``
    of ``TURNS`` (softmax of it gives the averaged probabilities; its argmax is the averaged vote).
    """
    if not 1 <= turns <= len(TURNS):
        raise ValueError(f"turns: {turns} must be from 1 to {len(TURNS)} (the right-angle turns and mirrors)")
    frames = [prepare(c, d, size, depth_scale_m, depth_enhance) for c, d in zip(rgb, depth)]
    rgb_t, depth_t = to_tensors(np.stack([f[0] for f in frames]), np.stack([f[1] for f in frames]))
    if turns == 1:
        logits = model(rgb_t, depth_t)
    else:
        b, used = rgb_t.shape[0], TURNS[:turns]
        out = model(torch.cat([turn_batch(rgb_t, *t) for t in used]),
                    torch.cat([turn_batch(depth_t, *t) for t in used]))
        probs = [unturn_batch(p, *t).softmax(1) for p, t in zip(out.split(b), used)]
        logits = torch.log(torch.stack(probs).mean(0).clamp_min(1e-12))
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
        self.loop_classes = len(names)

    def logits(self, observation: Observation, window: Window | None = None, turns: int = 1) -> torch.Tensor:
        """(K, H, W) logits in the model's class order, of the frame or of ``window`` alone (the closer look) at
        the network's input size; ``mask`` and ``loop_probabilities`` read them in the loop's class ids."""
        rgb, depth = observation.rgb, observation.depth
        if window is not None:
            r0, c0, side = window
            rgb, depth = rgb[r0:r0 + side, c0:c0 + side], depth[r0:r0 + side, c0:c0 + side]
        return predict_logits(self.model, [rgb], [depth], self.cfg.model.input_size,
                              self.cfg.model.depth_scale_m, self.depth_enhance, turns)[0]

    def mask(self, logits: torch.Tensor) -> np.ndarray:
        """The (H, W) loop class-id mask of ``logits``."""
        return self.to_loop[class_map(logits)]

    def loop_probabilities(self, logits: torch.Tensor) -> np.ndarray:
        """(L + 1, H, W) float32 class probabilities of ``logits`` indexed by loop class id (0 background; a loop
        class this model does not predict has 0), so models with different class lists can be averaged; their
        argmax is ``mask``'s (but for exact ties)."""
        probs = logits.softmax(0).numpy()
        out = np.zeros((self.loop_classes + 1, *probs.shape[1:]), np.float32)
        out[self.to_loop] = probs
        return out

    def segment(self, observation: Observation, window: Window | None = None, turns: int = 1) -> np.ndarray:
        return self.mask(self.logits(observation, window, turns))

    def probabilities(self, observation: Observation, window: Window | None = None, turns: int = 1) -> np.ndarray:
        """``loop_probabilities`` of the frame (or ``window``)."""
        return self.loop_probabilities(self.logits(observation, window, turns))
