"""The garment namer (ours): a small classifier that names the grasped garment from a crop of the frame.

The loop's basket is the category of the garment under the grasp pixel. Voting the segmentation's
pixel labels over that garment names it rightly in about four looks of five on the cell's
validation set (``bench.category_decision``), and the misses are whole garments (a folded top
taken for trousers, a sock for a glove), not borders: each pixel's label comes from a network
that sees the frame at 128 x 128, where a sock is ten pixels across. The namer looks once at the
one garment: the connected garment region under the grasp pixel (from the segmentation), cut
from the frame at the camera's own resolution, scaled to fill its input, with the garment's
metric size and the frame's brightness beside the image, and decides for the whole garment.

Inputs (7 channels at ``input_size``): RGB divided by the garment's mean brightness (so a dark
frame and a bright one look alike but for noise), height above the garment's median depth, depth
validity, the garment region, and a spot at the grasp pixel (which garment, where two touch).
Scalars: the crop's side in metres, the garment's raw brightness.

Train: ``python -m graspall.namer --config configs/namer.yaml --data data/cell --val data/cell_val
--out runs/namer`` (crops from the true masks, the region jittered as a segmentation would draw
it; resumable from ``last.pt`` per epoch; ``model.pt`` is the epoch with the best validation
accuracy). The loop uses it through ``Namer`` (``run_sim.py --namer``).
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn
from torch.nn import functional as F
from tqdm import tqdm

from graspall.config import ConfigError, check_seed, count_arg, from_dict, load_config, project_path, require
from graspall.dataset import DatasetError, MiggDataset, check_writable
from graspall.grasp import garment_region
from graspall.hal import Observation
from graspall.model import CheckpointError, load_weights, read_checkpoint, save_checkpoint
from graspall.protocol import TrialProtocol, bin_label, bin_of
from graspall.segmenter import TURNS, turn_batch

NAMER_FORMAT = "graspall-namer/1"
CHANNELS = 7  # rgb (3), height, validity, garment region, grasp spot


@dataclass
class NamerConfig:
    input_size: int = 64  # the crop's square size in pixels at the network
    width: int = 16  # channels of the first stage; four stride-2 stages of 1x, 2x, 4x, 8x
    margin: float = 0.15  # the crop's side is the garment region's longer box side times (1 + margin)
    min_side_m: float = 0.3  # ... but never less (a sock keeps some surroundings) ...
    max_side_m: float = 1.4  # ... nor more (a region merged with its neighbours is cut around the grasp pixel)
    spot_sigma_m: float = 0.03  # the grasp spot's Gaussian width
    depth_scale_m: float = 0.1  # height above the garment's median depth, in this unit
    # training crops: the region grown or shrunk by up to this many pixels (a segmentation's border is
    # never exact) and the box moved and scaled by up to this fraction of its side
    mask_jitter_px: int = 2
    box_jitter: float = 0.1
    min_pixels: int = 20  # garments showing fewer pixels are not training crops (mostly hidden)
    epochs: int = 10
    batch: int = 128
    lr: float = 2e-3
    weight_decay: float = 1e-4
    label_smoothing: float = 0.05
    dropout: float = 0.2
    seed: int = 0

    def validate(self) -> "NamerConfig":
        require(self.input_size >= 32 and self.input_size % 16 == 0, "namer.input_size",
                f"must be a multiple of 16, at least 32, got {self.input_size}")
        require(self.width >= 4, "namer.width", f"must be at least 4, got {self.width}")
        require(0 <= self.margin <= 1, "namer.margin", f"must be in [0, 1], got {self.margin}")
        require(0.05 <= self.min_side_m < self.max_side_m <= 4, "namer.min_side_m / max_side_m",
                f"need 0.05 <= min < max <= 4 m, got {self.min_side_m} and {self.max_side_m}")
        require(self.spot_sigma_m > 0 and self.depth_scale_m > 0, "namer.spot_sigma_m / depth_scale_m",
                "must be positive metres")
        require(0 <= self.mask_jitter_px <= 8 and 0 <= self.box_jitter < 0.5, "namer.mask_jitter_px / box_jitter",
                f"need 0-8 px and [0, 0.5), got {self.mask_jitter_px} and {self.box_jitter}")
        for key in ("epochs", "batch", "min_pixels"):
            require(getattr(self, key) >= 1, f"namer.{key}", f"must be a positive count, got {getattr(self, key)}")
        require(self.lr > 0 and self.weight_decay >= 0, "namer.lr / weight_decay", "lr > 0, weight_decay >= 0")
        check_seed(self.seed, "namer.seed")
        require(0 <= self.label_smoothing < 1 and 0 <= self.dropout < 1, "namer.label_smoothing / dropout",
                "must be in [0, 1)")
        return self


def crop_box(region: np.ndarray, u: int, v: int, px_per_m: float, cfg: NamerConfig,
             rng: np.random.Generator | None = None) -> tuple[int, int, int]:
    """(row0, col0, side) of the square the namer reads: the region's box with a margin, within the
    metric limits, holding the grasp pixel; ``rng`` jitters it (training)."""
    rows, cols = np.nonzero(region)
    r0, r1, c0, c1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    side = max(r1 - r0, c1 - c0) * (1 + cfg.margin)
    side = float(np.clip(side, cfg.min_side_m * px_per_m, cfg.max_side_m * px_per_m))
    cr, cc = (r0 + r1) / 2, (c0 + c1) / 2
    if rng is not None:
        side *= 1 + rng.uniform(-cfg.box_jitter, cfg.box_jitter)
        cr, cc = cr + rng.uniform(-1, 1) * cfg.box_jitter * side, cc + rng.uniform(-1, 1) * cfg.box_jitter * side
    # keep the grasp pixel inside, a quarter side from the edge at least
    cr = float(np.clip(cr, v - side / 4, v + side / 4))
    cc = float(np.clip(cc, u - side / 4, u + side / 4))
    side_i = max(8, int(round(side)))
    return int(round(cr - side_i / 2)), int(round(cc - side_i / 2)), side_i


def _cut(a: np.ndarray, r0: int, c0: int, side: int) -> np.ndarray:
    """The square of ``a`` at (r0, c0), zeros where it runs past the frame."""
    h, w = a.shape[:2]
    out = np.zeros((side, side) + a.shape[2:], a.dtype)
    rs, cs, re, ce = max(r0, 0), max(c0, 0), min(r0 + side, h), min(c0 + side, w)
    if rs < re and cs < ce:
        out[rs - r0:re - r0, cs - c0:ce - c0] = a[rs:re, cs:ce]
    return out


def crop_inputs(rgb: np.ndarray, depth: np.ndarray, region: np.ndarray, u: int, v: int, fx: float,
                cfg: NamerConfig, rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The namer's inputs for the garment ``region`` grasped at (u, v): image (7, S, S) and scalars (2,), float32."""
    valid = depth > 0
    on = region & valid
    # the grasp pixel's depth; the garment's where the pixel has none (a real sensor's holes)
    d_grasp = float(depth[v, u]) if valid[v, u] else float(np.median(depth[on])) if on.any() else 1.0
    px_per_m = fx / d_grasp
    r0, c0, side = crop_box(region, u, v, px_per_m, cfg, rng)
    s = cfg.input_size
    shown = rgb[region] if region.any() else rgb
    brightness = float((shown.astype(np.float32) / 255.0).mean())
    gain = 0.35 / max(brightness, 1.0 / 255.0)
    median = float(np.median(depth[on])) if on.any() else d_grasp
    # the planes over the crop only (zeros where it runs past the frame), not over the whole frame
    rgb_c, depth_c, region_c = (_cut(a, r0, c0, side) for a in (rgb, depth, region))
    x = rgb_c.astype(np.float32) / 255.0
    valid_c = depth_c > 0
    height = np.where(valid_c, (median - depth_c) / cfg.depth_scale_m, 0.0).astype(np.float32)
    rr, cc = np.ogrid[r0:r0 + side, c0:c0 + side]
    sigma = cfg.spot_sigma_m * px_per_m
    spot = np.exp(-((rr - v) ** 2 + (cc - u) ** 2) / (2 * sigma ** 2)).astype(np.float32)
    inside = (rr >= 0) & (rr < rgb.shape[0]) & (cc >= 0) & (cc < rgb.shape[1])
    cut = np.concatenate([np.minimum(x * gain, 3.0), height[..., None], valid_c[..., None].astype(np.float32),
                          region_c[..., None].astype(np.float32), np.where(inside, spot, 0.0)[..., None]],
                         axis=2).astype(np.float32)
    interp = cv2.INTER_AREA if side > s else cv2.INTER_LINEAR
    # OpenCV resizes at most 4 channels at a time
    image = np.concatenate([cv2.resize(cut[..., :3], (s, s), interpolation=interp),
                            cv2.resize(cut[..., 3:], (s, s), interpolation=interp)], axis=2).transpose(2, 0, 1)
    scalars = np.array([math.log(side / px_per_m / 0.5), math.log(max(brightness, 1.0 / 255.0)) / 5.0], np.float32)
    return np.ascontiguousarray(image, dtype=np.float32), scalars


class NamerNet(nn.Module):
    """Four stride-2 stages of two 3 x 3 convolutions, global pooling, the scalars, a two-layer head."""

    def __init__(self, cfg: NamerConfig, num_categories: int):
        super().__init__()
        w = cfg.width
        chans = [CHANNELS, w, 2 * w, 4 * w, 8 * w]
        layers: list[nn.Module] = []
        for cin, cout in zip(chans, chans[1:]):
            layers += [nn.Conv2d(cin, cout, 3, 2, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True),
                       nn.Conv2d(cout, cout, 3, 1, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)]
        self.features = nn.Sequential(*layers)
        self.head = nn.Sequential(nn.Linear(8 * w + 2, 128), nn.ReLU(inplace=True), nn.Dropout(cfg.dropout),
                                  nn.Linear(128, num_categories))

    def forward(self, image: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        pooled = self.features(image).mean((2, 3))
        return self.head(torch.cat([pooled, scalars], 1))


def predict(net: NamerNet, image: np.ndarray, scalars: np.ndarray, turns: int = 1) -> np.ndarray:
    """(N, K) class probabilities for (N, 7, S, S) images, averaged over the first ``turns`` of ``TURNS``."""
    if not 1 <= turns <= len(TURNS):
        raise ValueError(f"turns: {turns} must be from 1 to {len(TURNS)}")
    x, s = torch.from_numpy(image), torch.from_numpy(scalars)
    with torch.inference_mode():  # the turns as one batch
        out = net(torch.cat([turn_batch(x, *t) for t in TURNS[:turns]]), s.repeat(turns, 1)).softmax(1)
    return out.view(turns, len(x), -1).mean(0).numpy()


class Namer:
    """The loop's namer: a trained checkpoint that names the garment under a grasp pixel with a loop class id."""

    def __init__(self, checkpoint: str | Path, class_names: list[str] | None = None, threads: int | None = None):
        if threads:
            torch.set_num_threads(threads)
        self.net, self.cfg, payload = load_namer(checkpoint)
        self.categories: list[str] = payload["categories"]
        self.path = Path(checkpoint)
        names = self.categories if class_names is None else list(class_names)
        unknown = [c for c in self.categories if c not in names]
        if unknown:
            raise CheckpointError(f"{checkpoint}: the namer names {unknown}, which the loop has no basket for "
                                  f"(loop classes: {names})")
        self.to_loop = np.array([names.index(c) + 1 for c in self.categories])  # model index 0..K-1 -> loop id

    def probabilities(self, observation: Observation, seen: np.ndarray, u: int, v: int,
                      turns: int = 1) -> np.ndarray | None:
        """(K,) probabilities over the checkpoint's categories of the garment region of ``seen`` under (u, v);
        None when the pixel is off every garment."""
        region = garment_region(seen, u, v)
        if region is None:
            return None
        image, scalars = crop_inputs(observation.rgb, observation.depth, region, u, v,
                                     float(observation.intrinsics[0, 0]), self.cfg)
        return predict(self.net, image[None], scalars[None], turns)[0]

    def name(self, observation: Observation, seen: np.ndarray, u: int, v: int, turns: int = 1) -> int | None:
        """The loop class id of the garment under (u, v), or None off garments (the loop then keeps its own)."""
        probs = self.probabilities(observation, seen, u, v, turns)
        return None if probs is None else int(self.to_loop[int(np.argmax(probs))])


def namer_from_spec(spec: str | None, categories: list[str] | None, option: str = "--namer") -> Namer | None:
    """The namer of a checkpoint path, or None for None / 'none' (the segmentation's vote names the garment);
    a missing or unusable checkpoint is a ``ConfigError`` naming ``option``, raised before any trial."""
    if spec is None or spec == "none":
        return None
    path = project_path(spec)
    if not path.is_file():
        raise ConfigError(f"{option}: checkpoint {path} does not exist "
                          "(use 'none' or a checkpoint written by python -m graspall.namer)")
    try:
        return Namer(path, class_names=categories)
    except CheckpointError as exc:
        raise ConfigError(f"{option}: {exc}") from exc


def load_namer(path: str | Path) -> tuple[NamerNet, NamerConfig, dict]:
    """The namer a checkpoint describes, in eval mode."""
    payload = read_checkpoint(path, NAMER_FORMAT)
    cfg = from_dict(NamerConfig, payload["config"], "namer").validate()
    net = NamerNet(cfg, len(payload["categories"]))
    load_weights(net, payload["model"], str(path))
    net.eval()
    return net, cfg, payload


# --- training ---------------------------------------------------------------------------------------------

@dataclass
class Crops:
    """A split's namer crops in memory."""
    image: np.ndarray  # (N, 7, S, S) float16
    scalars: np.ndarray  # (N, 2) float32
    label: np.ndarray  # (N,) int64, 0..K-1
    luminance: np.ndarray  # (N,) of the frame the crop comes from


def _grasp_pixel(instance: np.ndarray, depth: np.ndarray, rng: np.random.Generator) -> tuple[int, int]:
    """A pixel of the garment as the loop would choose it: half the time among its 50 nearest the camera
    (the depth-optimal search's candidates), else anywhere on it."""
    rows, cols = np.nonzero(instance & (depth > 0))
    if rng.random() < 0.5:
        near = np.argsort(depth[rows, cols], kind="stable")[:50]
        i = int(near[rng.integers(len(near))])
    else:
        i = int(rng.integers(len(rows)))
    return int(cols[i]), int(rows[i])


def _jittered_region(garment: np.ndarray, u: int, v: int, jitter_px: int, rng: np.random.Generator) -> np.ndarray:
    """The connected garment region under (u, v) of the true garment mask grown or shrunk by a few pixels."""
    k = int(rng.integers(-jitter_px, jitter_px + 1)) if jitter_px else 0
    mask = garment.astype(np.uint8)
    if k:
        kernel = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
        mask = (cv2.dilate if k > 0 else cv2.erode)(mask, kernel, iterations=abs(k))
    region = garment_region(mask, u, v)
    return region if region is not None else garment_region(garment.astype(np.uint8), u, v)


def extract_crops(data: str | Path, cfg: NamerConfig, jitter: bool, quiet: bool = False) -> tuple[Crops, list[str]]:
    """One crop per visible garment and illumination of every scene of ``data`` (true masks; the region
    and box jittered when ``jitter``), reproducible from ``cfg.seed`` and each scene's index."""
    ds = MiggDataset(data, "all")
    images, scalars, labels, lums = [], [], [], []
    for group in tqdm(ds.groups(), total=len(ds.scenes), desc=f"crops {Path(data).name}", unit="scene", disable=quiet):
        rng = np.random.default_rng([cfg.seed, int(group.meta["index"])])
        fx = float(np.array(group.meta["camera"]["intrinsics"])[0][0])
        depth = group.depth.astype(np.float32)
        garment = group.semantic > 0
        for inst in np.unique(group.instance[group.instance > 0]):
            pixels = (group.instance == inst) & (depth > 0)
            if pixels.sum() < cfg.min_pixels:
                continue
            category = int(np.bincount(group.semantic[pixels]).argmax())
            if category == 0:
                continue
            for rgb, lum in zip(group.rgb, group.luminance):
                u, v = _grasp_pixel(pixels, depth, rng)
                region = (_jittered_region(garment, u, v, cfg.mask_jitter_px, rng) if jitter
                          else garment_region(garment.astype(np.uint8), u, v))
                img, sc = crop_inputs(rgb, depth, region, u, v, fx, cfg, rng if jitter else None)
                images.append(img.astype(np.float16))
                scalars.append(sc)
                labels.append(category - 1)
                lums.append(lum)
    if not labels:
        raise ConfigError(f"{data}: no garment with {cfg.min_pixels} or more visible pixels; nothing to train on")
    return Crops(np.stack(images), np.stack(scalars), np.array(labels, np.int64), np.array(lums)), ds.categories


def _augment(x: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """Each sample in one of its eight right-angle turns and mirrors (the camera looks straight down)."""
    choice = torch.randint(len(TURNS), (x.shape[0],), generator=gen)
    out = x.clone()
    for t, (transpose, flips) in enumerate(TURNS[1:], start=1):
        idx = (choice == t).nonzero().flatten()
        if len(idx):
            out[idx] = turn_batch(x[idx], transpose, flips)
    return out


def accuracy_per_bin(probs: np.ndarray, crops: Crops, bins: list[list[float]]) -> dict[str, dict]:
    """Right / looks per luminance bin and over all."""
    right = probs.argmax(1) == crops.label
    out = {}
    for i in range(len(bins)):
        sel = np.array([bin_of(x, bins) == i for x in crops.luminance])
        out[bin_label(bins, i)] = {"correct": int(right[sel].sum()), "looks": int(sel.sum())}
    out["all"] = {"correct": int(right.sum()), "looks": int(len(right))}
    for v in out.values():
        v["accuracy"] = round(v["correct"] / v["looks"], 4) if v["looks"] else None
    return out


def evaluate_crops(net: NamerNet, crops: Crops, turns: int = 1, batch: int = 512) -> np.ndarray:
    net.eval()
    return np.concatenate([predict(net, crops.image[i:i + batch].astype(np.float32), crops.scalars[i:i + batch], turns)
                           for i in range(0, len(crops.label), batch)])


def train(cfg: NamerConfig, data: str, val: str, out: Path, quiet: bool = False) -> dict:
    """Train (or resume) a namer; returns the best epoch's validation report. Writes log.csv, last.pt, model.pt."""
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    t0 = time.time()
    crops, categories = extract_crops(data, cfg, jitter=True, quiet=quiet)
    val_crops, val_categories = extract_crops(val, cfg, jitter=False, quiet=quiet)
    if val_categories != categories:
        raise ConfigError(f"--val {val}: categories {val_categories} differ from --data {data}'s {categories}")
    print(f"{len(crops.label)} training crops, {len(val_crops.label)} validation crops "
          f"({time.time() - t0:.0f} s)", file=sys.stderr)
    net = NamerNet(cfg, len(categories))
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps_per_epoch = math.ceil(len(crops.label) / cfg.batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, cfg.lr, total_steps=cfg.epochs * steps_per_epoch, pct_start=0.1)
    gen = torch.Generator().manual_seed(cfg.seed)
    start, best = 0, {"accuracy": -1.0}
    last = out / "last.pt"
    if last.is_file():
        state = read_checkpoint(last, NAMER_FORMAT)
        load_weights(net, state["model"], str(last))
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        gen.set_state(state["generator"])
        torch.set_rng_state(state["torch_rng"])  # dropout draws from the global generator
        start, best = int(state["step"]), state["best"]
        print(f"resuming {last} after epoch {start}", file=sys.stderr)
    protocol_bins = TrialProtocol().bins
    log_path = out / "log.csv"
    for epoch in range(start, cfg.epochs):
        net.train()
        order = torch.randperm(len(crops.label), generator=gen)
        total = 0.0
        for i in tqdm(range(steps_per_epoch), desc=f"epoch {epoch + 1}/{cfg.epochs}", disable=quiet, unit="step"):
            idx = order[i * cfg.batch:(i + 1) * cfg.batch].numpy()
            x = _augment(torch.from_numpy(crops.image[idx].astype(np.float32)), gen)
            loss = F.cross_entropy(net(x, torch.from_numpy(crops.scalars[idx])), torch.from_numpy(crops.label[idx]),
                                   label_smoothing=cfg.label_smoothing)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item()
        report = accuracy_per_bin(evaluate_crops(net, val_crops), val_crops, protocol_bins)
        acc = report["all"]["accuracy"]
        new_log = not log_path.is_file()
        with log_path.open("a", newline="") as f:
            w = csv.writer(f)
            if new_log:
                w.writerow(["epoch", "loss", "val_accuracy"] + [f"val_{b}" for b in report if b != "all"])
            w.writerow([epoch + 1, round(total / steps_per_epoch, 4), acc]
                       + [report[b]["accuracy"] for b in report if b != "all"])
        print(f"epoch {epoch + 1}: loss {total / steps_per_epoch:.3f}, validation accuracy {acc}", file=sys.stderr)
        if acc > best["accuracy"]:
            best = {"accuracy": acc, "epoch": epoch + 1, "per_bin": report}
            save_checkpoint(out / "model.pt", net, cfg, categories, epoch + 1, {"validation": best}, NAMER_FORMAT)
        save_checkpoint(last, net, cfg, categories, epoch + 1,
                        {"optimizer": opt.state_dict(), "scheduler": sched.state_dict(),
                         "generator": gen.get_state(), "torch_rng": torch.get_rng_state(), "best": best},
                        NAMER_FORMAT)
    return best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m graspall.namer", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/namer.yaml")
    ap.add_argument("--data", default="data/cell", help="training dataset folder")
    ap.add_argument("--val", default="data/cell_val", help="validation dataset folder (chooses the epoch)")
    ap.add_argument("--out", default="runs/namer")
    ap.add_argument("--epochs", type=int, help="override the config's epochs")
    ap.add_argument("--threads", type=count_arg, default=2)
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    try:
        cfg = load_config(NamerConfig, args.config)
        if args.epochs is not None:
            cfg.epochs = args.epochs
        cfg.validate()
        check_writable(Path(args.out), "--out")  # before the datasets are read and the epochs run
        best = train(cfg, args.data, args.val, Path(args.out), args.quiet)
    except (ConfigError, CheckpointError, DatasetError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"best epoch {best['epoch']}: validation accuracy {best['accuracy']} -> {Path(args.out) / 'model.pt'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
