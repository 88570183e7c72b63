"""Training and evaluation arrays: a dataset split loaded once into memory at the model's size.

Every group becomes K RGB images, one depth encoding, one semantic mask and the Canny map
of its brightest image (the structural target S_can), all already resized, so a training
step only indexes arrays. 300 scenes at 128 x 128 take ~120 MB.

Training with random crops (``train.crop_min`` < 1) also keeps the frames at their own size
(``Frames``, ~1.5 GB for 800 scenes of 256 x 256): each crop goes through the same ``prepare`` as
a whole frame does at inference, so a crop's depth is encoded about its own median, as the grasp
loop's closer look sees it.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from tqdm import tqdm

from graspall.dataset import MiggDataset
from graspall.depth import enhance_depth
from graspall.imaging import grey
from graspall.model.inputs import prepare, to_tensors


@dataclass
class Frames:
    """A split's frames at their own size, for crops cut before the resize to the model's size."""
    rgb: np.ndarray  # (S, K, H, W, 3) uint8, level 0 brightest
    depth: np.ndarray  # (S, H, W) float32 metres
    semantic: np.ndarray  # (S, H, W) uint8
    size: int  # the model's input size
    depth_scale_m: float
    canny: tuple[int, int]
    depth_enhance: bool

    def crop(self, s: int, levels: tuple[int, ...], box: tuple[int, int, int]) -> tuple[list, np.ndarray, np.ndarray]:
        """Levels ``levels`` of scene ``s`` cut to ``box`` (y0, x0, side), each as ``prepare`` makes it."""
        y0, x0, side = box
        win = (slice(y0, y0 + side), slice(x0, x0 + side))
        depth = self.depth[s][win]
        depth = enhance_depth(depth) if self.depth_enhance else depth  # once: the levels share one depth
        frames = [prepare(self.rgb[s, lvl][win], depth, self.size, self.depth_scale_m) for lvl in levels]
        sem = cv2.resize(self.semantic[s][win], (self.size, self.size), interpolation=cv2.INTER_NEAREST)
        return frames, frames[0][1], sem


def _turn(kind: str, i: int, images: tuple[np.ndarray, ...], depth: np.ndarray) -> None:
    """Mirror ("flip W", "flip H") or transpose sample ``i`` of (B, H, W, ...) ``images`` and (B, 2, H, W) ``depth``."""
    if kind == "transpose":
        for arr in images:
            arr[i] = np.swapaxes(arr[i], 0, 1).copy()
        depth[i] = np.swapaxes(depth[i], 1, 2).copy()
        return
    w = slice(None, None, -1)
    hw = (slice(None), w) if kind == "flip W" else (w,)
    for arr in images:
        arr[i] = arr[i][hw].copy()
    depth[i] = depth[i][(slice(None),) + hw].copy()


def random_box(rng: np.random.Generator, h: int, w: int, crop_min: float) -> tuple[int, int, int]:
    """A square (y0, x0, side) whose side is a uniform fraction in [crop_min, 1] of the shorter frame side."""
    side = int(round(min(h, w) * rng.uniform(crop_min, 1.0)))
    return int(rng.integers(h - side + 1)), int(rng.integers(w - side + 1)), side


def random_patches(rng: np.random.Generator, patch: int, rgb: np.ndarray, rgb_max: np.ndarray, depth: np.ndarray,
                   sem: np.ndarray, canny: np.ndarray) -> tuple[np.ndarray, ...]:
    """One random ``patch`` window per sample of a batch, cut from every array of the sample alike
    ((B, H, W, ...) arrays, ``depth`` (B, 2, H, W))."""
    side = sem.shape[1]
    if patch > side:
        raise ValueError(f"train.patch: {patch} is larger than the arrays ({side} x {side})")
    y0, x0 = rng.integers(side - patch + 1, size=(2, len(sem)))
    cut = [(slice(y, y + patch), slice(x, x + patch)) for y, x in zip(y0, x0)]

    def pick(arr: np.ndarray, lead: tuple = ()) -> np.ndarray:
        return np.stack([arr[i][lead + c] for i, c in enumerate(cut)])
    return pick(rgb), pick(rgb_max), pick(depth, (slice(None),)), pick(sem), pick(canny)


@dataclass
class GroupArrays:
    rgb: np.ndarray  # (S, K, s, s, 3) uint8, level 0 brightest
    depth: np.ndarray  # (S, 2, s, s) float32 (graspall.model.inputs encoding)
    semantic: np.ndarray  # (S, s, s) uint8, at the model size
    canny: np.ndarray  # (S, s, s) uint8 0/1: Canny of the brightest image
    luminance: np.ndarray  # (S, K) of the full-size images
    scenes: np.ndarray  # (S,) scene indices
    categories: list[str]
    frames: Frames | None = None  # kept only for training with crops

    def __len__(self) -> int:
        return len(self.scenes)

    def batch(self, rng: np.random.Generator, size: int, flip: bool, transpose: bool = False,
              crop_min: float = 1.0, patch: int = 0) -> dict[str, torch.Tensor]:
        """A random batch of (scene, level) pairs with the targets GraspALL needs.

        ``flip`` mirrors each pair left-right and up-down at random, ``transpose`` swaps its axes at
        random (with both, every right-angle turn), ``crop_min`` < 1 cuts each from a random square
        of the frame (needs ``frames``), ``patch`` > 0 cuts a random ``patch`` x ``patch`` window of
        each at the arrays' own scale (the network sees garments as large as at inference, for a
        quarter of the cost when ``patch`` is half the size). The random draws of a setting that is
        off are not made, so older configs sample exactly as they did.
        """
        s = rng.integers(len(self), size=size)
        lvl = rng.integers(self.rgb.shape[1], size=size)
        if crop_min < 1.0:
            rgb, rgb_max, depth, sem, canny = self._cropped(rng, s, lvl, crop_min)
        else:
            rgb, rgb_max = self.rgb[s, lvl], self.rgb[s, 0]
            depth, sem, canny = self.depth[s], self.semantic[s], self.canny[s]
            if patch:
                rgb, rgb_max, depth, sem, canny = random_patches(rng, patch, rgb, rgb_max, depth, sem, canny)
        for kind in (["flip W", "flip H"] if flip else []) + (["transpose"] if transpose else []):
            for i in np.flatnonzero(rng.random(size) < 0.5):
                _turn(kind, i, (rgb, rgb_max, sem, canny), depth)
        rgb_t, depth_t = to_tensors(rgb, depth)
        rgb_max_t, _ = to_tensors(rgb_max, depth)
        return {"rgb": rgb_t, "depth": depth_t, "rgb_max": rgb_max_t,
                "canny_max": torch.from_numpy(canny[:, None].astype(np.float32)),
                "semantic": torch.from_numpy(sem.astype(np.int64))}

    def _cropped(self, rng: np.random.Generator, scenes: np.ndarray, levels: np.ndarray, crop_min: float):
        if self.frames is None:
            raise ValueError("train.crop_min < 1 needs the frames at their own size: load_groups(..., keep_frames=True)")
        f = self.frames
        h, w = f.semantic.shape[1:]
        rgb, rgb_max, depth, sem, canny = [], [], [], [], []
        for s, lvl in zip(scenes, levels):
            frames, enc, cut = f.crop(int(s), (int(lvl), 0), random_box(rng, h, w, crop_min))
            rgb.append(frames[0][0]), rgb_max.append(frames[1][0]), depth.append(enc), sem.append(cut)
            canny.append((cv2.Canny(grey(frames[1][0]), *f.canny) > 0).astype(np.uint8))
        return np.stack(rgb), np.stack(rgb_max), np.stack(depth), np.stack(sem), np.stack(canny)


def load_groups(root: str | Path, split: str, size: int, depth_scale_m: float, canny: tuple[int, int],
                depth_enhance: bool = False, progress: bool = True, keep_frames: bool = False) -> GroupArrays:
    """Read a split of a dataset folder into arrays at ``size`` x ``size`` (and ``Frames`` with ``keep_frames``)."""
    ds = MiggDataset(root, split)
    if len(ds.scenes) == 0:
        raise ValueError(f"{root}: split '{split}' has no scenes")
    rgbs, depths, sems, edges, lums = [], [], [], [], []
    full: tuple[list, list, list] = ([], [], [])
    for group in tqdm(ds.groups(), total=len(ds.scenes), desc=f"loading {split}", disable=not progress):
        order = np.argsort(group.luminance)[::-1]  # brightest first, whatever the files' order
        depth = enhance_depth(group.depth) if depth_enhance else group.depth  # once: the levels share one depth
        frames = [prepare(group.rgb[i], depth, size, depth_scale_m) for i in order]
        rgbs.append(np.stack([f[0] for f in frames]))
        depths.append(frames[0][1])
        sems.append(cv2.resize(group.semantic, (size, size), interpolation=cv2.INTER_NEAREST))
        edges.append((cv2.Canny(grey(frames[0][0]), *canny) > 0).astype(np.uint8))
        lums.append(np.asarray(group.luminance)[order])
        if keep_frames:
            for keep, arr in zip(full, (np.stack([group.rgb[i] for i in order]), group.depth, group.semantic)):
                keep.append(arr)
    frames = (Frames(np.stack(full[0]), np.stack(full[1]).astype(np.float32), np.stack(full[2]), size, depth_scale_m,
                     canny, depth_enhance) if keep_frames else None)
    return GroupArrays(np.stack(rgbs), np.stack(depths), np.stack(sems), np.stack(edges), np.stack(lums),
                       np.array([m["index"] for m in ds.scenes]), ds.categories, frames)
