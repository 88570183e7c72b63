"""Training and evaluation arrays: a dataset split loaded once into memory at the model's size.

Every group becomes K RGB images, one depth encoding, one semantic mask and the Canny map
of its brightest image (the structural target S_can), all already resized, so a training
step only indexes arrays. 300 scenes at 128 x 128 take ~120 MB.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from tqdm import tqdm

from graspall.dataset import MiggDataset
from graspall.imaging import grey
from graspall.model.inputs import prepare, to_tensors


@dataclass
class GroupArrays:
    rgb: np.ndarray  # (S, K, s, s, 3) uint8, level 0 brightest
    depth: np.ndarray  # (S, 2, s, s) float32 (graspall.model.inputs encoding)
    semantic: np.ndarray  # (S, s, s) uint8, at the model size
    canny: np.ndarray  # (S, s, s) uint8 0/1: Canny of the brightest image
    luminance: np.ndarray  # (S, K) of the full-size images
    scenes: np.ndarray  # (S,) scene indices
    categories: list[str]

    def __len__(self) -> int:
        return len(self.scenes)

    def batch(self, rng: np.random.Generator, size: int, flip: bool) -> dict[str, torch.Tensor]:
        """A random batch of (scene, level) pairs with the targets GraspALL needs."""
        s = rng.integers(len(self), size=size)
        lvl = rng.integers(self.rgb.shape[1], size=size)
        rgb, rgb_max = self.rgb[s, lvl], self.rgb[s, 0]
        depth, sem, canny = self.depth[s], self.semantic[s], self.canny[s]
        if flip:
            for horizontal in (True, False):
                for i in np.flatnonzero(rng.random(size) < 0.5):
                    w = slice(None, None, -1)
                    hw = (slice(None), w) if horizontal else (w,)  # flip W or H of an (H, W, ...) image
                    for arr, idx in ((rgb, hw), (rgb_max, hw), (sem, hw), (canny, hw), (depth, (slice(None),) + hw)):
                        arr[i] = arr[i][idx].copy()
        rgb_t, depth_t = to_tensors(rgb, depth)
        rgb_max_t, _ = to_tensors(rgb_max, depth)
        return {"rgb": rgb_t, "depth": depth_t, "rgb_max": rgb_max_t,
                "canny_max": torch.from_numpy(canny[:, None].astype(np.float32)),
                "semantic": torch.from_numpy(sem.astype(np.int64))}


def load_groups(root: str | Path, split: str, size: int, depth_scale_m: float, canny: tuple[int, int],
                depth_enhance: bool = False, progress: bool = True) -> GroupArrays:
    """Read a split of a dataset folder into arrays at ``size`` x ``size``."""
    ds = MiggDataset(root, split)
    if len(ds.scenes) == 0:
        raise ValueError(f"{root}: split '{split}' has no scenes")
    rgbs, depths, sems, edges, lums = [], [], [], [], []
    for group in tqdm(ds.groups(), total=len(ds.scenes), desc=f"loading {split}", disable=not progress):
        order = np.argsort(group.luminance)[::-1]  # brightest first, whatever the files' order
        frames = [prepare(group.rgb[i], group.depth, size, depth_scale_m, depth_enhance) for i in order]
        rgbs.append(np.stack([f[0] for f in frames]))
        depths.append(frames[0][1])
        sems.append(cv2.resize(group.semantic, (size, size), interpolation=cv2.INTER_NEAREST))
        edges.append((cv2.Canny(grey(frames[0][0]), *canny) > 0).astype(np.uint8))
        lums.append(np.asarray(group.luminance)[order])
    return GroupArrays(np.stack(rgbs), np.stack(depths), np.stack(sems), np.stack(edges), np.stack(lums),
                       np.array([m["index"] for m in ds.scenes]), ds.categories)
