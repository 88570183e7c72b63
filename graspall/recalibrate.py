"""Batch-norm statistics recomputed over the training data: ``python -m graspall.recalibrate``.

Training keeps each batch-norm layer's running mean and variance as an exponential average
with momentum 0.1 over batches of 16, so the statistics a checkpoint ships with are those of
its last few dozen batches, which mix the eight illumination levels differently each time.
The validation score then swings by up to 9 points between checkpoints 250 steps apart even
at the lowest learning rate. This command resets the statistics and averages them evenly
(cumulative, not exponential) over ``--batches`` training batches drawn with ``--seed``, in
the model's forward pass alone: no weight, and none of GraspALL's response libraries (written
only by the training losses), changes. Deterministic for a given checkpoint, data and seed.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch
from torch import nn

from graspall.config import count_arg, seed_arg
from graspall.data import GroupArrays, load_groups
from graspall.dataset import check_writable
from graspall.model import CheckpointError, load_model, save_checkpoint


@torch.no_grad()
def recalibrate_batch_norm(model: nn.Module, data: GroupArrays, batches: int, batch_size: int, seed: int) -> int:
    """Recompute every BatchNorm2d's statistics over ``batches`` random batches; returns the layer count."""
    layers = [m for m in model.modules() if isinstance(m, nn.BatchNorm2d)]
    for bn in layers:
        bn.reset_running_stats()
        bn.momentum = None  # a cumulative average: every batch weighs the same
    rng = np.random.default_rng(seed)
    model.eval()  # the inference path (GraspALL: the curve choice over written library slots) ...
    for bn in layers:
        bn.train()  # ... with only the batch-norm layers gathering statistics
    for _ in range(batches):
        b = data.batch(rng, batch_size, flip=True)
        model(b["rgb"], b["depth"])
    for bn in layers:
        bn.momentum = 0.1
        bn.eval()
    return len(layers)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m graspall.recalibrate", description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--data", required=True, help="the dataset the checkpoint was trained on (its train split)")
    ap.add_argument("--batches", type=int, default=150)
    ap.add_argument("--seed", type=seed_arg, default=0)
    ap.add_argument("--threads", type=count_arg, default=2)
    ap.add_argument("--out", required=True, help="the recalibrated checkpoint to write (never over the input)")
    args = ap.parse_args(argv)
    if Path(args.out).resolve() == Path(args.checkpoint).resolve():
        print("error: --out must differ from --checkpoint (the original is kept)", file=sys.stderr)
        return 2
    if args.batches < 1:
        print(f"error: --batches: must be a positive count, got {args.batches}", file=sys.stderr)
        return 2
    torch.set_num_threads(args.threads)
    try:
        check_writable(Path(args.out).parent, "--out")  # before the recalibration's work
        model, cfg, payload = load_model(args.checkpoint)
        m = cfg.model
        data = load_groups(args.data, "train", m.input_size, m.depth_scale_m, (m.canny_low, m.canny_high),
                           cfg.train.depth_enhance)
        if data.categories != payload["categories"]:
            raise CheckpointError(f"{args.checkpoint} predicts {payload['categories']}, {args.data} has {data.categories}")
    except (CheckpointError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    layers = recalibrate_batch_norm(model, data, args.batches, cfg.train.batch_size, args.seed)
    extra = {k: v for k, v in payload.items() if k not in ("format", "config", "categories", "step", "model")}
    extra["batch_norm_recalibrated"] = {"data": str(args.data), "batches": args.batches, "seed": args.seed,
                                        "from": str(args.checkpoint)}
    save_checkpoint(args.out, model, cfg, payload["categories"], payload["step"], extra)
    print(f"wrote {args.out} ({layers} batch-norm layers over {args.batches} batches of {cfg.train.batch_size})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
