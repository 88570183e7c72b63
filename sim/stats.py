"""Dataset statistics: luminance distribution, per-category frequency, scene mix, as JSON and a figure.

``python -m sim.stats --data DIR [--out docs/img/dataset_stats.png]`` — the dataset's
counterpart of the MIGG figure's statistics panel.
"""
from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from graspall.dataset import DatasetError, MiggDataset, atomic_write_json

LUMINANCE_BINS = (0, 10, 30, 60, 90, 120, 256)  # the paper's table bins, with near-black and bright ends


def dataset_stats(root: Path) -> dict:
    data = MiggDataset(root, "all")
    lum = np.array([im["luminance"] for m in data.scenes for im in m["images"]])
    by_level = np.array([[im["luminance"] for im in m["images"]] for m in data.scenes
                         if len(m["images"]) == len(data.scenes[0]["images"])])
    cats = Counter(g["category"] for m in data.scenes for g in m["garments"])
    visible = Counter(g["category"] for m in data.scenes for g in m["garments"] if g["visible_px"] > 0)
    hist, _ = np.histogram(lum, LUMINANCE_BINS)
    return {
        "scenes": len(data.scenes), "images": int(lum.size),
        "split": dict(Counter(m["split"] for m in data.scenes)),
        "scene_types": dict(Counter(m["scene_type"] for m in data.scenes)),
        "garments_per_scene": dict(sorted(Counter(len(m["garments"]) for m in data.scenes).items())),
        "category_counts": {c: cats.get(c, 0) for c in data.categories},
        "category_visible_counts": {c: visible.get(c, 0) for c in data.categories},
        "luminance": {"min": round(float(lum.min()), 2), "max": round(float(lum.max()), 2),
                      "mean_by_level": np.round(by_level.mean(axis=0), 1).tolist() if by_level.size else [],
                      "bins": [f"{a}-{b}" for a, b in zip(LUMINANCE_BINS, LUMINANCE_BINS[1:])],
                      "images_per_bin": hist.tolist()},
        "monotonic_groups": int(sum(np.all(np.diff(row) < 0) for row in by_level)),
        "layouts_tried_mean": round(float(np.mean([m["settle"]["layouts_tried"] for m in data.scenes])), 3),
    }


def plot_stats(stats: dict, lum: np.ndarray, out: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.6))
    axes[0].hist(lum, bins=np.arange(0, 256, 5), color="#4477aa")
    for edge in (30, 60, 90, 120):
        axes[0].axvline(edge, color="grey", lw=0.8, ls="--")
    axes[0].set(xlabel="image luminance (mean grey level)", ylabel="images", title="Luminance of every image")
    levels = stats["luminance"]["mean_by_level"]
    axes[1].plot(range(len(levels)), levels, "o-", color="#ee6677")
    axes[1].set(xlabel="illumination setting (0 = brightest)", ylabel="mean luminance", title="The ladder, averaged")
    cats = list(stats["category_counts"])
    axes[2].bar(cats, [stats["category_counts"][c] for c in cats], color="#228833", label="dropped")
    axes[2].bar(cats, [stats["category_visible_counts"][c] for c in cats], color="#66ccee", width=0.5, label="visible")
    axes[2].set(title="Garments per category", ylabel="garments")
    axes[2].tick_params(axis="x", rotation=45)
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.stats", description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--out", default="docs/img/dataset_stats.png", help="figure path; JSON goes beside it")
    args = ap.parse_args(argv)
    try:
        stats = dataset_stats(Path(args.data))
    except DatasetError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    data = MiggDataset(args.data)
    lum = np.array([im["luminance"] for m in data.scenes for im in m["images"]])
    out = Path(args.out)
    plot_stats(stats, lum, out)
    atomic_write_json(out.with_suffix(".json"), stats)
    print(json.dumps(stats, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
