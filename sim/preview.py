"""Contact sheets of a dataset: ``python -m sim.preview --data DIR [--scene N] --out sheet.png``.

One scene under all its illuminations (with each image's luminance), then its depth,
semantic mask (with a category legend), instance mask and a mask overlay: the data at a glance.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

from graspall.dataset import DatasetError, MiggDataset, atomic_write_bytes

# Distinct colours for background + up to 15 classes (RGB).
PALETTE = np.array([
    [0, 0, 0], [230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200], [245, 130, 48], [145, 30, 180],
    [70, 240, 240], [240, 50, 230], [210, 245, 60], [250, 190, 212], [0, 128, 128], [220, 190, 255],
    [170, 110, 40], [255, 250, 200], [128, 0, 0]], dtype=np.uint8)


def colour_mask(mask: np.ndarray) -> np.ndarray:
    return PALETTE[np.minimum(mask, len(PALETTE) - 1)]


def colour_depth(depth: np.ndarray) -> np.ndarray:
    """Depth by rank (histogram-equalised) so centimetre folds on a flat surface still show."""
    valid = depth > 0
    out = np.zeros((*depth.shape, 3), np.uint8)
    if valid.any():
        order = np.argsort(depth[valid], kind="stable")
        rank = np.empty(order.size)
        rank[order] = np.arange(order.size) / max(order.size - 1, 1)
        ranks = np.zeros(depth.shape)
        ranks[valid] = rank
        out = cv2.applyColorMap((255 * (1 - ranks)).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1].copy()
        out[~valid] = 0
    return out


def _label(img: np.ndarray, text: str) -> np.ndarray:
    img = img.copy()
    scale = img.shape[0] / 192
    cv2.rectangle(img, (0, 0), (img.shape[1], int(20 * scale)), (0, 0, 0), -1)
    cv2.putText(img, text, (4, int(15 * scale)), cv2.FONT_HERSHEY_SIMPLEX, 0.5 * scale, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def contact_sheet(data: MiggDataset, position: int = 0, tile: int = 192) -> np.ndarray:
    """(H, W, 3) uint8 RGB sheet of the ``position``-th scene of the dataset."""
    g = data.group(position)
    rs = lambda im, interp=cv2.INTER_AREA: cv2.resize(im, (tile, tile), interpolation=interp)
    top = [_label(rs(im), f"L={lum:.0f}") for im, lum in zip(g.rgb, g.luminance)]
    overlay = (0.55 * g.rgb[g.brightest] + 0.45 * colour_mask(g.semantic)).astype(np.uint8)
    overlay[g.semantic == 0] = g.rgb[g.brightest][g.semantic == 0]
    bottom = [_label(rs(colour_depth(g.depth), cv2.INTER_NEAREST), "depth"),
              _label(rs(colour_mask(g.semantic), cv2.INTER_NEAREST), "semantic"),
              _label(rs(colour_mask(g.instance), cv2.INTER_NEAREST), "instance"),
              _label(rs(overlay), "overlay")]
    legend = np.zeros((tile, tile, 3), np.uint8)
    present = [c for c in np.unique(g.semantic) if c > 0]
    for row, c in enumerate(present):
        y = 18 + 20 * row
        cv2.rectangle(legend, (6, y - 12), (20, y + 2), PALETTE[c].tolist(), -1)
        cv2.putText(legend, data.categories[c - 1], (26, y), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    cv2.putText(legend, f"{g.meta['scene_type']} scene {g.meta['index']}", (6, tile - 10), cv2.FONT_HERSHEY_SIMPLEX,
                0.4, (200, 200, 200), 1, cv2.LINE_AA)
    bottom.append(legend)
    width = max(len(top), len(bottom))
    blank = np.zeros((tile, tile, 3), np.uint8)
    rows = [np.concatenate(r + [blank] * (width - len(r)), axis=1) for r in (top, bottom)]
    return np.concatenate(rows, axis=0)


def write_contact_sheet(root: Path, out: Path, scene: int | None = None, tile: int = 192) -> Path:
    data = MiggDataset(root, "all")
    if not data.scenes:
        raise DatasetError(f"{root} holds no complete scene yet")
    position = 0
    if scene is not None:
        indices = [m["index"] for m in data.scenes]
        if scene not in indices:
            raise DatasetError(f"scene {scene} is not in {root}; it has scenes {indices[0]}..{indices[-1]}")
        position = indices.index(scene)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(contact_sheet(data, position, tile), cv2.COLOR_RGB2BGR))
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out, buf.tobytes())
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.preview", description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="dataset folder")
    ap.add_argument("--scene", type=int, help="scene index (default: the first)")
    ap.add_argument("--out", default="preview.png")
    ap.add_argument("--tile", type=int, default=192, help="pixels per tile")
    args = ap.parse_args(argv)
    try:
        print(write_contact_sheet(Path(args.data), Path(args.out), args.scene, args.tile))
    except DatasetError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
