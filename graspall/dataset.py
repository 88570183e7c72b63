"""The on-disk multi-illumination dataset (MIGG-style): layout, manifest, split, atomic writer and reader.

Torch-free and pybullet-free: ``sim.generate`` writes it, training, evaluation and the
adapters read it.

Layout of a dataset folder::

    dataset.json             format version, category names, the config fingerprint(s) that made it
    configs/<fp>.yaml        the full config behind each fingerprint
    scenes/<000123>/         one settled scene = one illumination group, written atomically
        meta.json            seed, scene type, garments, camera, light settings, per-image luminance, split
        rgb_00.png ...       K RGB images, brightest first (uint8)
        depth.png            uint16 millimetres, 0 = invalid, shared by the group
        semantic.png         uint8 category ids, 0 = background
        instance.png         uint8 garment instance ids, 0 = background
    manifest.json            every complete scene's meta, gathered (rebuilt by each generator run)

A scene folder is first written under ``scenes/.tmp-*`` and renamed into place, so a
scene either exists whole or not at all; an interrupted run resumes by generating the
scenes whose folders are missing.
"""
from __future__ import annotations

import json
import os
import shutil
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from graspall.imaging import depth_to_mm, mm_to_depth

FORMAT_VERSION = 1
SPLITS = ("train", "test", "all")


class DatasetError(RuntimeError):
    """A dataset folder is missing, incomplete, or does not match what was asked of it."""


def scene_name(index: int) -> str:
    return f"{index:06d}"


def rgb_name(level: int) -> str:
    return f"rgb_{level:02d}.png"


def split_of(seed: int, index: int, test_fraction: float) -> str:
    """Train or test for a scene, from the dataset seed and scene index alone.

    Stable when a dataset is extended with more scenes, and a scene is in exactly one split.
    """
    u = np.random.SeedSequence([seed, index, 0x5EED5]).generate_state(1)[0] / 2.0 ** 32
    return "test" if u < test_fraction else "train"


def check_writable(folder: Path, what: str = "") -> None:
    """Make ``folder`` and prove a file can be written there, before any work; ``OSError`` naming it otherwise."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise OSError(f"{what + ': ' if what else ''}cannot write into {folder}: {exc.strerror or exc}") from None


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file and a rename: readers never see half a file."""
    tmp = path.with_name(f".{path.name}.tmp-{uuid.uuid4().hex[:8]}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def atomic_write_json(path: Path, obj) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=1) + "\n").encode())


def png_bytes(image: np.ndarray) -> bytes:
    """``image`` encoded as PNG (8- or 16-bit, 1 or 3 channels in OpenCV's BGR order)."""
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise DatasetError(f"could not encode a {image.dtype} {image.shape} image as PNG")
    return buf.tobytes()


def write_scene(root: Path, index: int, rgb: list[np.ndarray], depth_m: np.ndarray, semantic: np.ndarray,
                instance: np.ndarray, meta: dict) -> Path:
    """Write one scene group atomically (temporary folder, then rename) and return its folder."""
    scenes = root / "scenes"
    final = scenes / scene_name(index)
    if final.exists():
        raise DatasetError(f"scene {final} already exists; refusing to write it twice")
    tmp = scenes / f".tmp-{scene_name(index)}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir(parents=True)
    try:
        for level, image in enumerate(rgb):
            (tmp / rgb_name(level)).write_bytes(png_bytes(cv2.cvtColor(image, cv2.COLOR_RGB2BGR)))
        (tmp / "depth.png").write_bytes(png_bytes(depth_to_mm(depth_m)))
        (tmp / "semantic.png").write_bytes(png_bytes(semantic.astype(np.uint8)))
        (tmp / "instance.png").write_bytes(png_bytes(instance.astype(np.uint8)))
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
        os.rename(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def remove_stale_temporaries(root: Path) -> int:
    """Delete half-written scene folders an interrupted run left behind; returns how many."""
    scenes = root / "scenes"
    stale = list(scenes.glob(".tmp-*")) if scenes.is_dir() else []
    for path in stale:
        shutil.rmtree(path, ignore_errors=True)
    return len(stale)


def complete_scenes(root: Path) -> list[int]:
    """Indices of the scenes whose folders are in place (each was renamed in whole)."""
    scenes = root / "scenes"
    if not scenes.is_dir():
        return []
    return sorted(int(p.name) for p in scenes.iterdir() if p.is_dir() and p.name.isdigit())


def write_manifest(root: Path) -> dict:
    """Gather every complete scene's meta into ``manifest.json``; returns the manifest."""
    header = read_header(root)
    scenes = [json.loads((root / "scenes" / scene_name(i) / "meta.json").read_text()) for i in complete_scenes(root)]
    manifest = {"format": FORMAT_VERSION, "categories": header["categories"], "scenes": scenes,
                "counts": {s: sum(1 for m in scenes if m["split"] == s) for s in ("train", "test")},
                "images": sum(len(m["images"]) for m in scenes)}
    atomic_write_json(root / "manifest.json", manifest)
    return manifest


def read_header(root: Path) -> dict:
    path = root / "dataset.json"
    if not path.is_file():
        raise DatasetError(f"{root} is not a dataset folder: {path.name} is missing (write one with `python -m sim.generate`)")
    header = json.loads(path.read_text())
    if header.get("format") != FORMAT_VERSION:
        raise DatasetError(f"{path}: format {header.get('format')} is not the supported format {FORMAT_VERSION}")
    return header


@dataclass
class Sample:
    """One image of a group with the group's shared geometry."""
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 metres, 0 = invalid
    semantic: np.ndarray  # (H, W) uint8 category ids, 0 = background
    instance: np.ndarray  # (H, W) uint8 instance ids
    luminance: float  # mean grey level, 0-255
    scene: int
    level: int  # 0 = brightest setting of the group


@dataclass
class Group:
    """One scene under all its illuminations; ``rgb[0]`` is the brightest (GraspALL's I_max)."""
    rgb: list[np.ndarray]
    depth: np.ndarray
    semantic: np.ndarray
    instance: np.ndarray
    luminance: list[float]
    meta: dict

    @property
    def brightest(self) -> int:
        return int(np.argmax(self.luminance))


def _read(path: Path, flags: int) -> np.ndarray:
    image = cv2.imread(str(path), flags)
    if image is None:
        raise DatasetError(f"cannot read {path}: missing or not an image")
    return image


class MiggDataset:
    """Reader over a dataset folder: scenes of a split, images by flat index, or whole groups."""

    def __init__(self, root: str | Path, split: str = "all", every: int = 1):
        """``every``: only every ``every``-th scene of the split, the first kept (a sample of a large
        split, e.g. the training scenes a model is scored on to see how well it fits them)."""
        if split not in SPLITS:
            raise DatasetError(f"unknown split '{split}'; allowed: {list(SPLITS)}")
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise DatasetError(f"every: expected a whole number >= 1 (every k-th scene), got {every!r}")
        self.root = Path(root)
        header = read_header(self.root)
        manifest_path = self.root / "manifest.json"
        if not manifest_path.is_file():
            raise DatasetError(f"{manifest_path} is missing: the generator was interrupted; run it again to finish")
        manifest = json.loads(manifest_path.read_text())
        self.categories: list[str] = header["categories"]
        self.split = split
        self.scenes: list[dict] = [m for m in manifest["scenes"] if split == "all" or m["split"] == split][::every]
        self._index = [(si, lvl) for si, m in enumerate(self.scenes) for lvl in range(len(m["images"]))]

    def __len__(self) -> int:
        return len(self._index)

    @property
    def num_classes(self) -> int:
        """Semantic classes including background (id 0)."""
        return len(self.categories) + 1

    def _dir(self, meta: dict) -> Path:
        return self.root / "scenes" / scene_name(meta["index"])

    def _geometry(self, meta: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = self._dir(meta)
        depth = mm_to_depth(_read(d / "depth.png", cv2.IMREAD_UNCHANGED))
        return depth, _read(d / "semantic.png", cv2.IMREAD_UNCHANGED), _read(d / "instance.png", cv2.IMREAD_UNCHANGED)

    def _rgb(self, meta: dict, level: int) -> np.ndarray:
        return cv2.cvtColor(_read(self._dir(meta) / rgb_name(level), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)

    def __getitem__(self, i: int) -> Sample:
        si, level = self._index[i]
        meta = self.scenes[si]
        depth, semantic, instance = self._geometry(meta)
        return Sample(self._rgb(meta, level), depth, semantic, instance,
                      meta["images"][level]["luminance"], meta["index"], level)

    def group(self, position: int) -> Group:
        """The ``position``-th scene of this split with all its illuminations."""
        meta = self.scenes[position]
        depth, semantic, instance = self._geometry(meta)
        rgb = [self._rgb(meta, lvl) for lvl in range(len(meta["images"]))]
        return Group(rgb, depth, semantic, instance, [im["luminance"] for im in meta["images"]], meta)

    def groups(self) -> Iterator[Group]:
        for position in range(len(self.scenes)):
            yield self.group(position)
