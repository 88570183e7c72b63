"""Evaluate a checkpoint on a dataset split: ``python -m graspall.evaluate``.

    python -m graspall.evaluate --checkpoint checkpoints/graspall.pt --data data/migg --split test

Reports mIoU per luminance bin (the paper's Table 1 bins 0-30 ... 90-120, plus >120), per
category and overall; parameters, FLOPs and CPU frames per second on a 256 x 256 frame;
mIoU under exposure, motion-blur and noise corruption (mild and severe). Writes
``eval.json`` and ``eval.md`` beside figures of the learnt luminance curves and of predicted
masks across illuminations, in ``--out`` (default: ``runs/eval/<checkpoint name>_<split>``).

mIoU is the mean IoU over the classes, background included, that occur (in the label or the
prediction) among the images being scored; a class absent from both is not counted.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import cv2
import numpy as np
import torch

from graspall.config import ConfigError, count_arg
from graspall.dataset import DatasetError, MiggDataset, atomic_write_json, check_writable
from graspall.depth import enhance_depth
from graspall.export import OnnxModel, load_predictor
from graspall.imaging import class_map
from graspall.model import CheckpointError, count_parameters
from graspall.segmenter import predict_logits

LUMINANCE_BINS = ((0, 30), (30, 60), (60, 90), (90, 120), (120, 256))
CORRUPTIONS = ("exposure", "motion-blur", "noise")
SEVERITIES = ("mild", "severe")


# --- metrics -------------------------------------------------------------------------------------
def confusion(pred: np.ndarray, label: np.ndarray, classes: int) -> np.ndarray:
    """(classes, classes) counts, rows = label, columns = prediction; label 255 is ignored."""
    keep = label != 255
    idx = label[keep].astype(np.int64) * classes + pred[keep].astype(np.int64)
    return np.bincount(idx, minlength=classes * classes).reshape(classes, classes)


def iou_per_class(conf: np.ndarray) -> np.ndarray:
    """IoU of each class; NaN where the class is in neither label nor prediction."""
    tp = np.diag(conf).astype(np.float64)
    union = conf.sum(0) + conf.sum(1) - tp
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(union > 0, tp / union, np.nan)


def miou(conf: np.ndarray) -> float:
    ious = iou_per_class(conf)
    return float(np.nanmean(ious)) if np.isfinite(ious).any() else float("nan")


def scenes_with_pixels(per_scene: np.ndarray) -> np.ndarray:
    """Indices of the scenes of (S, K, K) confusions with any scored pixel (a scene may have no frame in a bin)."""
    return np.flatnonzero(per_scene.reshape(len(per_scene), -1).sum(axis=1) > 0)


def scene_interval(per_scene: np.ndarray, resamples: int = 1000, seed: int = 0) -> list[float] | None:
    """95% interval of the mIoU (%) from resampling scenes with replacement; ``per_scene`` is (S, K, K).

    Scenes, not images, are the unit: a scene's illuminations share its garments, so resampling
    images would count one scene's luck eight times. None when no scene has pixels."""
    per_scene = per_scene[scenes_with_pixels(per_scene)]
    if len(per_scene) == 0:
        return None
    return _percent_interval([miou(per_scene[p].sum(axis=0)) for p in _scene_resamples(len(per_scene), resamples, seed)])


def _scene_resamples(scenes: int, resamples: int, seed: int) -> np.ndarray:
    """(resamples, scenes) indices drawn with replacement: the resampled splits behind every interval here."""
    return np.random.default_rng(seed).integers(0, scenes, size=(resamples, scenes))


def _percent_interval(values) -> list[float]:
    """The central 95% of ``values`` (fractions) as [low, high] in percent."""
    lo, hi = np.percentile(values, [2.5, 97.5])
    return [round(100 * float(lo), 2), round(100 * float(hi), 2)]


def paired_difference(new: np.ndarray, old: np.ndarray, resamples: int = 1000, seed: int = 0) -> dict | None:
    """mIoU of ``new`` minus ``old`` (points) on the same scenes, with a 95% interval from resampling the
    scenes together; both are (S, K, K) per-scene confusions of two models on one split.

    Pairing removes what the scenes share (a hard scene is hard for both), so the difference's interval is
    far narrower than the two models' intervals side by side. None when no scene has pixels."""
    if new.shape != old.shape:
        raise ValueError(f"paired scores need the same scenes and classes: {new.shape} against {old.shape}")
    keep = scenes_with_pixels(new + old)
    new, old = new[keep], old[keep]
    if len(new) == 0:
        return None
    diffs = np.array([miou(new[p].sum(axis=0)) - miou(old[p].sum(axis=0))
                      for p in _scene_resamples(len(new), resamples, seed)])
    return {"difference": round(100 * (miou(new.sum(axis=0)) - miou(old.sum(axis=0))), 2),
            "difference_ci95": _percent_interval(diffs),
            "resamples_new_ahead": round(float(np.mean(diffs > 0)), 3), "scenes": int(len(new))}


def bin_name(lo: float, hi: float) -> str:
    return f">{lo:g}" if hi >= 256 else f"{lo:g}-{hi:g}"


# --- corruptions (Suppl. Sec. 11: exposure, noise and motion blur, mild and severe) --------------
def corrupt(rgb: np.ndarray, kind: str, severity: str, rng: np.random.Generator) -> np.ndarray:
    """A corrupted copy of a uint8 RGB frame."""
    img = rgb.astype(np.float32)
    if kind == "exposure":  # a wrong exposure: gain 1.5 / 2.5, clipped as a sensor would
        img = img * (1.5 if severity == "mild" else 2.5)
    elif kind == "motion-blur":  # a horizontal streak of 5 / 11 pixels
        n = 5 if severity == "mild" else 11
        img = cv2.filter2D(img, -1, np.full((1, n), 1.0 / n, np.float32))
    elif kind == "noise":  # additive Gaussian read noise, sigma 4 / 12 grey levels
        img = img + rng.normal(0.0, 4.0 if severity == "mild" else 12.0, img.shape)
    else:
        raise ValueError(f"unknown corruption '{kind}'; allowed: {list(CORRUPTIONS)}")
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


# --- complexity ------------------------------------------------------------------------------------
def flops(model: torch.nn.Module, size: int) -> int:
    """Floating-point operations of one forward pass at the network's input size (torch's counter)."""
    from torch.utils.flop_counter import FlopCounterMode
    rgb = torch.rand(1, 3, size, size)
    depth = torch.zeros(1, 2, size, size)
    with torch.inference_mode(), FlopCounterMode(display=False) as counter:
        model(rgb, depth)
    return int(counter.get_total_flops())


def frame_timer(model: torch.nn.Module, cfg, frame: int = 256, turns: int = 1) -> Callable[[], float]:
    """A function that runs one whole ``frame`` x ``frame`` RGB-D frame through ``model`` (resize, depth encoding,
    network, mask upsampling; ``turns`` test-time turns averaged, as the loop's ``protocol.segmentation_turns``)
    and returns its seconds; the class ids the loop takes from the logits (``graspall.imaging.class_map``)
    cost about 2.5 ms more."""
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (frame, frame, 3), dtype=np.uint8)
    depth = np.full((frame, frame), 1.8, np.float32)

    def one_frame() -> float:
        t = time.perf_counter()
        predict_logits(model, [rgb], [depth], cfg.model.input_size, cfg.model.depth_scale_m, turns=turns)
        return time.perf_counter() - t
    return one_frame


def frame_times_summary(times: Sequence[float], frame: int = 256) -> dict:
    """Median, 90th percentile (ms) and frames per second of per-frame ``times`` (s)."""
    ms = statistics.median(times) * 1000
    return {"frame": frame, "threads": torch.get_num_threads(), "median_ms": round(ms, 2),
            "p90_ms": round(float(np.percentile(times, 90)) * 1000, 2), "fps": round(1000 / ms, 1)}


WARM_UP_FRAMES = 5  # timed frames left out before a speed figure's: the first runs allocate and tune


def frames_per_second(model: torch.nn.Module, cfg, frame: int = 256, runs: int = 50, turns: int = 1) -> dict:
    """``frame_times_summary`` of ``runs`` frames timed by ``frame_timer``, after ``WARM_UP_FRAMES`` left out."""
    one_frame = frame_timer(model, cfg, frame, turns)
    times = [one_frame() for _ in range(runs + WARM_UP_FRAMES)][WARM_UP_FRAMES:]
    return frame_times_summary(times, frame)


# --- evaluation ------------------------------------------------------------------------------------
def evaluate(checkpoint: str | Path, data: str | Path, split: str = "test", corruptions: bool = True,
             fps_runs: int = 50, batch: int = 16, bins=LUMINANCE_BINS,
             depth_enhance: bool | None = None, turns: int = 1, every: int = 1) -> tuple[dict, dict]:
    """Scores for the report, and the raw material of the figures (one group's predictions) and of
    paired comparisons (``scene_confusions``: per bin name and "all", each scene's (K, K) confusion).

    ``bins``: (low, high) luminance ranges for ``miou_by_luminance`` (default: the paper's Table 1 bins).
    ``depth_enhance``: TSD-En on the depth frames, overriding the checkpoint's own setting (None: as it says).
    ``turns``: test-time turns of each frame averaged (``graspall.segmenter.predict_logits``; 1: the model alone).
    ``every``: score only every ``every``-th scene of the split (``MiggDataset``)."""
    model, cfg, payload = load_predictor(checkpoint)
    enhance = cfg.train.depth_enhance if depth_enhance is None else depth_enhance
    ds = MiggDataset(data, split, every=every)
    if not ds.scenes:
        raise DatasetError(f"{data}: split '{split}' has no scenes")
    if ds.categories != payload["categories"]:
        raise CheckpointError(f"{checkpoint} predicts {payload['categories']}, the dataset has {ds.categories}")
    k = ds.num_classes
    names_of_bins = [bin_name(*b) for b in bins]
    images_in_bin = {name: 0 for name in names_of_bins}
    corrupted = {f"{c}/{s}": np.zeros((k, k), np.int64) for c in CORRUPTIONS for s in SEVERITIES} if corruptions else {}
    clean_on_corrupted = np.zeros((k, k), np.int64)
    rng = np.random.default_rng(0)
    figure = None
    n_images = 0

    def run(rgbs, depths):
        logits = predict_logits(model, rgbs, depths, cfg.model.input_size, cfg.model.depth_scale_m, turns=turns)
        return class_map(logits, axis=1)

    scene_total, scene_bins = [], []  # per scene: its confusion, overall and in each bin (for the intervals)
    for gi, group in enumerate(ds.groups()):
        depth = enhance_depth(group.depth) if enhance else group.depth  # once: the group's levels share it
        preds = run(group.rgb, [depth] * len(group.rgb))
        scene_total.append(np.zeros((k, k), np.int64))
        scene_bins.append({name: np.zeros((k, k), np.int64) for name in names_of_bins})
        for lum, pred in zip(group.luminance, preds):
            c = confusion(pred, group.semantic, k)
            scene_total[-1] += c
            n_images += 1
            for b in bins:
                if b[0] <= lum < b[1]:
                    scene_bins[-1][bin_name(*b)] += c
                    images_in_bin[bin_name(*b)] += 1
        if figure is None and len(np.unique(group.semantic)) >= 3:
            figure = {"rgb": group.rgb, "semantic": group.semantic, "pred": preds, "luminance": group.luminance,
                      "scene": group.meta["index"]}
        if corruptions:
            # Corruptions are scored on the group's middle-brightness images (luminance 30-120),
            # where they neither vanish in the dark nor saturate everything.
            picks = [i for i, lum in enumerate(group.luminance) if 30 <= lum < 120]
            if picks:
                clean_on_corrupted += sum(confusion(preds[i], group.semantic, k) for i in picks)
                for name in corrupted:
                    kind, severity = name.split("/")
                    images = [corrupt(group.rgb[i], kind, severity, rng) for i in picks]
                    for pred in run(images, [depth] * len(images)):
                        corrupted[name] += confusion(pred, group.semantic, k)
    # The pooled confusions are the scenes' summed (the scenes are also the intervals' unit).
    scenes = {"all": np.stack(scene_total), **{name: np.stack([sb[name] for sb in scene_bins]) for name in names_of_bins}}
    total = scenes["all"].sum(axis=0)
    per_bin = {name: scenes[name].sum(axis=0) for name in names_of_bins}
    names = ["background"] + ds.categories
    ious = iou_per_class(total)
    result = {
        "checkpoint": str(checkpoint), "architecture": cfg.model.architecture, "step": payload["step"],
        "depth_enhance": enhance, "turns": turns,
        "data": str(data), "split": split, "every": every, "images": n_images, "scenes": len(ds.scenes),
        "miou": round(100 * miou(total), 2),
        "miou_by_luminance": {name: (round(100 * miou(c), 2) if c.sum() else None) for name, c in per_bin.items()},
        "miou_ci95": scene_interval(scenes["all"]),
        "miou_by_luminance_ci95": {name: scene_interval(scenes[name]) for name in per_bin},
        "images_by_luminance": images_in_bin,
        "iou_by_category": {n: (None if np.isnan(v) else round(100 * float(v), 2)) for n, v in zip(names, ious)},
        "iou_by_luminance_and_category": {
            b: {n: (None if np.isnan(v) else round(100 * float(v), 2)) for n, v in zip(names, iou_per_class(c))}
            for b, c in per_bin.items() if c.sum()},
        **_size_of(model, cfg.model.input_size), "input_size": cfg.model.input_size,
        "cpu": frames_per_second(model, cfg, runs=fps_runs),
    }
    if corruptions:
        result["corruption"] = {"clean": round(100 * miou(clean_on_corrupted), 2),
                                **{n: round(100 * miou(c), 2) for n, c in corrupted.items()}}
    return result, {"figure": figure, "model": model, "names": names, "scene_confusions": scenes}


def _size_of(model, size: int) -> dict:
    """Parameters and FLOPs of a torch model; an ONNX one has only its graph's weights (its training parts were
    never exported, and torch cannot count its operations)."""
    if isinstance(model, OnnxModel):
        n = model.parameters_count()
        return {"parameters": n, "parameters_with_training_parts": None, "flops": None, "runtime": "onnxruntime"}
    return {"parameters": count_parameters(model), "parameters_with_training_parts": count_parameters(model, False),
            "flops": flops(model, size), "runtime": "torch"}


def interval_text(ci: list[float] | None) -> str:
    """A 95% interval as the reports print it ("39.7-44.4"; "-0.8 to 6.1" when a bound is negative, as a
    paired difference's may be), "-" where there is none."""
    if ci is None:
        return "-"
    return f"{ci[0]:.1f} to {ci[1]:.1f}" if min(ci) < 0 else f"{ci[0]:.1f}-{ci[1]:.1f}"


def _size_line(result: dict) -> str:
    if result.get("flops") is None:  # an ONNX model
        return f"Parameters {result['parameters']:,} in the exported graph; "
    return (f"Parameters {result['parameters']:,} at inference ({result['parameters_with_training_parts']:,} with "
            f"training-only parts); {result['flops'] / 1e9:.2f} GFLOPs at {result['input_size']} x {result['input_size']}; ")


def markdown(result: dict) -> str:
    bins = list(result["miou_by_luminance"])
    lines = [f"# {result['architecture']} ({Path(result['checkpoint']).name}, step {result['step']}) on "
             f"{result['data']} [{result['split']}]"
             + (f", one scene in {result['every']} ({result['scenes']} scenes)" if result.get("every", 1) > 1 else "")
             + (f", averaged over {result['turns']} test-time turns" if result.get("turns", 1) > 1 else ""), "",
             "| luminance | " + " | ".join(bins) + " | all |", "|---" * (len(bins) + 2) + "|",
             "| mIoU (%) | " + " | ".join("-" if result["miou_by_luminance"][b] is None else f"{result['miou_by_luminance'][b]:.1f}"
                                          for b in bins) + f" | {result['miou']:.1f} |",
             "| 95% interval (scenes resampled) | " + " | ".join(interval_text(result.get("miou_by_luminance_ci95", {}).get(b))
                                                              for b in bins) + f" | {interval_text(result.get('miou_ci95'))} |",
             "| images | " + " | ".join(str(result["images_by_luminance"][b]) for b in bins) + f" | {result['images']} |", "",
             "| category | " + " | ".join(result["iou_by_category"]) + " |", "|---" * (len(result["iou_by_category"]) + 1) + "|",
             "| IoU (%) | " + " | ".join("-" if v is None else f"{v:.1f}" for v in result["iou_by_category"].values()) + " |", "",
             _size_line(result) + f"{result['cpu']['median_ms']} ms per 256 x 256 frame ({result['cpu']['fps']} FPS, "
             f"{result['cpu']['threads']} CPU threads, {result.get('runtime', 'torch')})."]
    if "corruption" in result:
        cor = result["corruption"]
        lines += ["", "| corruption (luminance 30-120) | clean | " + " | ".join(k for k in cor if k != "clean") + " |",
                  "|---" * (len(cor) + 1) + "|",
                  "| mIoU (%) | " + " | ".join(f"{v:.1f}" for v in cor.values()) + " |"]
    return "\n".join(lines) + "\n"


# --- figures ---------------------------------------------------------------------------------------
PALETTE = np.array([[0, 0, 0], [230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200], [245, 130, 48],
                    [145, 30, 180], [70, 240, 240], [240, 50, 230], [210, 245, 60], [250, 190, 212],
                    [0, 128, 128]], np.uint8)


def colour(mask: np.ndarray) -> np.ndarray:
    return PALETTE[np.asarray(mask) % len(PALETTE)]


def plot_curves(model: torch.nn.Module, path: Path) -> bool:
    """The learnt PLC curves C(P_n) (only for a learnt bank)."""
    from graspall.model.plc import CurveBank
    bank = getattr(model, "index", None)
    if not isinstance(bank, CurveBank):
        return False
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    curves = bank.curves().detach().numpy()
    x = (np.arange(curves.shape[1]) + 1) * 256 / curves.shape[1]
    fig, ax = plt.subplots(figsize=(6, 4))
    cmap = plt.get_cmap("viridis")
    for n, c in enumerate(curves):
        ax.plot(x, c, color=cmap(n / max(len(curves) - 1, 1)), label=f"C{n + 1}")
    ax.set_xlabel("grey level")
    ax.set_ylabel("cumulative share of pixels")
    ax.set_title("Learnt luminance curves (PLC bank)")
    ax.legend(ncol=3, fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def plot_masks(figure: dict, names: list[str], path: Path, columns: int = 4) -> None:
    """One test scene at several luminances: image, prediction, and the label once."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    order = np.argsort(figure["luminance"])[::-1]
    picks = [order[int(round(i))] for i in np.linspace(0, len(order) - 1, columns)]
    fig, axes = plt.subplots(2, columns + 1, figsize=(2.2 * (columns + 1), 4.6))
    for j, i in enumerate(picks):
        axes[0, j].imshow(figure["rgb"][i])
        axes[0, j].set_title(f"luminance {figure['luminance'][i]:.0f}", fontsize=9)
        axes[1, j].imshow(colour(figure["pred"][i]))
        axes[1, j].set_title("predicted", fontsize=9)
    axes[0, columns].imshow(colour(figure["semantic"]))
    axes[0, columns].set_title("label", fontsize=9)
    shown = np.concatenate([np.unique(figure["semantic"])] + [np.unique(figure["pred"][i]) for i in picks])
    present = [int(c) for c in np.unique(shown) if c]
    axes[1, columns].legend(handles=[plt.Rectangle((0, 0), 1, 1, color=PALETTE[c] / 255) for c in present],
                            labels=[names[c] for c in present], loc="center", fontsize=8)
    for ax in axes.ravel():
        ax.axis("off")
    fig.suptitle(f"test scene {figure['scene']}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--data", required=True, help="dataset folder written by python -m sim.generate")
    p.add_argument("--split", default="test", choices=["test", "train", "all"])
    p.add_argument("--out", help="output folder (default runs/eval/<checkpoint name>_<split>)")
    p.add_argument("--no-corruptions", action="store_true", help="skip the corruption robustness runs")
    p.add_argument("--fps-runs", type=count_arg, default=50, help="timed frames for the CPU speed figure")
    p.add_argument("--threads", type=count_arg, default=2, help="torch CPU threads (the speed figure depends on it)")
    p.add_argument("--turns", type=int, default=1, help="average each frame's segmentation over this many of its "
                                                        "eight right-angle turns and mirrors (the loop's "
                                                        "protocol.segmentation_turns; default 1: the model alone)")
    p.add_argument("--every", type=int, default=1, help="score only every k-th scene of the split, the first kept "
                                                         "(e.g. --data data/cell --split train --every 19: 100 of the "
                                                         "training scenes, to see how well a model fits them)")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    # Under runs/, never beside the checkpoint: checkpoints/ is committed and holds only models.
    out = Path(args.out or Path("runs") / "eval" / f"{Path(args.checkpoint).stem}_{args.split}")
    try:
        check_writable(out, "--out")  # before the scoring: an unwritable --out must not cost it
        result, extra = evaluate(args.checkpoint, args.data, args.split, not args.no_corruptions, args.fps_runs,
                                 turns=args.turns, every=args.every)
    except (CheckpointError, DatasetError, ConfigError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if plot_curves(extra["model"], out / "curves.png"):
        result["figures"] = [str(out / "curves.png")]
    if extra["figure"] is not None:
        plot_masks(extra["figure"], extra["names"], out / "masks.png")
        result.setdefault("figures", []).append(str(out / "masks.png"))
    atomic_write_json(out / "eval.json", result)
    (out / "eval.md").write_text(markdown(result))
    print(markdown(result))
    print(f"wrote {out / 'eval.json'} and {out / 'eval.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
