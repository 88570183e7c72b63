"""Folders of plain target-domain images: what a real camera gives, as ``run_real.py --record`` writes it.

A target folder holds RGB images (``*.png``, ``*.jpg``, ``*.jpeg``; 8-bit, 3 channels) and, beside
each, optional files named after its stem (a trailing ``_rgb`` dropped)::

    <stem>_depth.png   16-bit single-channel depth in millimetres, 0 = invalid, same size as the RGB
                       (required: every model here reads its frame through the RGB-D input path)
    <stem>_label.png   8-bit class ids (0 = background, 255 = ignore): evaluation folders only

Files ending in ``_depth``, ``_label``, ``_mask`` or ``_grasp`` are never read as RGB images.
Unreadable files, wrong channel counts or bit depths, size mismatches, a missing depth where the
depth and an empty folder are errors naming the file.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from graspall.depth import enhance_depth
from graspall.imaging import luminance, mm_to_depth
from graspall.model.inputs import InputError, prepare

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
COMPANIONS = ("_depth", "_label", "_mask", "_grasp")


class TargetFolderError(ValueError):
    """A target folder or one of its files cannot be used; the message names it."""


@dataclass
class TargetFrame:
    name: str
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 metres, 0 = invalid
    label: np.ndarray | None  # (H, W) uint8
    luminance: float  # mean grey level 0-255 of the RGB


def stem_of(path: Path) -> str:
    stem = path.stem
    return stem[:-4] if stem.endswith("_rgb") else stem


def rgb_files(folder: Path) -> list[Path]:
    """The RGB images of a folder, sorted by name."""
    if not folder.is_dir():
        raise TargetFolderError(f"target folder {folder} does not exist or is not a folder")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES
                   and not any(p.stem.endswith(c) for c in COMPANIONS))
    if not files:
        raise TargetFolderError(f"{folder}: no RGB images ({', '.join('*' + s for s in IMAGE_SUFFIXES)}) to adapt to")
    return files


def _read(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise TargetFolderError(f"{path}: unreadable (not an image, or corrupt)")
    return image


def read_rgb(path: Path) -> np.ndarray:
    image = _read(path)
    if image.dtype != np.uint8:
        raise TargetFolderError(f"{path}: expected 8-bit RGB, got {image.dtype}")
    if image.ndim != 3 or image.shape[2] != 3:
        channels = 1 if image.ndim == 2 else image.shape[2]
        raise TargetFolderError(f"{path}: expected 3 colour channels, got {channels}")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def _companion(rgb_path: Path, suffix: str) -> Path:
    return rgb_path.with_name(f"{stem_of(rgb_path)}{suffix}.png")


def read_depth(path: Path, size: tuple[int, int]) -> np.ndarray:
    image = _read(path)
    if image.dtype != np.uint16 or image.ndim != 2:
        raise TargetFolderError(f"{path}: expected 16-bit single-channel depth in millimetres, got {image.dtype} "
                                f"with {1 if image.ndim == 2 else image.shape[2]} channel(s)")
    if image.shape != size:
        raise TargetFolderError(f"{path}: depth is {image.shape[1]} x {image.shape[0]}, its RGB image is "
                                f"{size[1]} x {size[0]}")
    return mm_to_depth(image)


def read_label(path: Path, size: tuple[int, int], classes: int) -> np.ndarray:
    image = _read(path)
    if image.dtype != np.uint8 or image.ndim != 2:
        raise TargetFolderError(f"{path}: expected an 8-bit single-channel label image, got {image.dtype}")
    if image.shape != size:
        raise TargetFolderError(f"{path}: label is {image.shape[1]} x {image.shape[0]}, its RGB image is "
                                f"{size[1]} x {size[0]}")
    bad = np.setdiff1d(np.unique(image), np.r_[np.arange(classes), 255])
    if bad.size:
        raise TargetFolderError(f"{path}: class ids {bad.tolist()[:5]} outside 0-{classes - 1} (and 255 = ignore)")
    return image


def read_folder(folder: str | Path, classes: int | None = None) -> list[TargetFrame]:
    """Every frame of a target folder; ``classes`` set = an evaluation folder, whose labels are required."""
    folder = Path(folder)
    frames = []
    for path in rgb_files(folder):
        rgb = read_rgb(path)
        size = rgb.shape[:2]
        depth_path, label_path = _companion(path, "_depth"), _companion(path, "_label")
        if not depth_path.is_file():
            raise TargetFolderError(f"{path}: its depth {depth_path.name} is missing (the model reads RGB-D frames)")
        depth = read_depth(depth_path, size)
        label = None
        if classes is not None:
            if not label_path.is_file():
                raise TargetFolderError(f"{path}: evaluation folder without its label {label_path.name}")
            label = read_label(label_path, size, classes)
        frames.append(TargetFrame(stem_of(path), rgb, depth, label, luminance(rgb)))
    return frames


@dataclass
class TargetArrays:
    """Target frames at the model's size, ready for batches (the trainer's view of a target folder)."""
    rgb: np.ndarray  # (N, s, s, 3) uint8
    depth: np.ndarray  # (N, 2, s, s) float32 (graspall.model.inputs encoding)
    luminance: np.ndarray  # (N,) of the full-size frames
    names: list[str]

    def __len__(self) -> int:
        return len(self.names)


def with_enhanced_depth(frames: list[TargetFrame]) -> list[TargetFrame]:
    """The frames with TSD-En applied to their depth (``graspall.depth.enhance_depth``), once per distinct
    depth image: a scene's illuminations share one depth frame, and enhancing a frame with holes costs
    about 0.1 s."""
    done: dict[bytes, np.ndarray] = {}
    out = []
    for f in frames:
        key = hashlib.sha1(f.depth.tobytes()).digest()
        if key not in done:
            done[key] = enhance_depth(f.depth)
        out.append(replace(f, depth=done[key]))
    return out


def to_arrays(frames: list[TargetFrame], size: int, depth_scale_m: float, depth_enhance: bool) -> TargetArrays:
    if depth_enhance:
        frames = with_enhanced_depth(frames)
    prepared = []
    for f in frames:
        try:
            prepared.append(prepare(f.rgb, f.depth, size, depth_scale_m))
        except InputError as exc:
            raise TargetFolderError(f"{f.name}: {exc}") from None
    return TargetArrays(np.stack([p[0] for p in prepared]), np.stack([p[1] for p in prepared]),
                        np.array([f.luminance for f in frames]), [f.name for f in frames])
