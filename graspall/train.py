"""Train GraspALL, a baseline or an ablation on a generated dataset: ``python -m graspall.train``.

    python -m graspall.train --config configs/graspall.yaml --data data/migg --out runs/graspall

The run folder gets ``config.yaml`` (the full config, written first), ``log.csv`` (losses every
``log_every`` steps), ``last.pt`` (resumable: weights, optimiser, RNG states, every
``checkpoint_every`` steps) and ``model.pt`` at the end (weights and config only: what you ship).
Running the same command again resumes from ``last.pt``; the result is the same as an
uninterrupted run because the batch sampler's state is saved with the weights.
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from tqdm import tqdm

from graspall.config import ConfigError, config_differences, load_config, to_dict
from graspall.data import GroupArrays, load_groups
from graspall.imaging import class_map
from graspall.model import build_model, load_weights, read_checkpoint, save_checkpoint
from graspall.model.blocks import class_weights
from graspall.model.config import ExperimentConfig


def learning_rate(step: int, cfg: ExperimentConfig) -> float:
    """Linear warm-up over 5% of the steps, then cosine decay to 5% of the peak."""
    total, warm = cfg.train.steps, max(1, cfg.train.steps // 20)
    if step < warm:
        return cfg.train.lr * (step + 1) / warm
    progress = (step - warm) / max(1, total - warm)
    return cfg.train.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * progress)))


def prepare_run(out: Path, cfg: Any) -> None:
    """Write the run's config (a dataclass config or a plain mapping), or check that a resumed run has the same one."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "config.yaml"
    current = cfg if isinstance(cfg, dict) else to_dict(cfg)
    if path.exists():
        diff = [f"{k}: {va!r} in the run, {vb!r} now" for k, va, vb in config_differences(yaml.safe_load(path.read_text()), current)]
        if diff:
            raise ConfigError(f"{out} holds a run with another config ({'; '.join(diff[:3])}); "
                              "use a new --out or the run's own config")
    else:
        path.write_text(yaml.safe_dump(current, sort_keys=False))


class CsvLog:
    """Append-only loss log; on resume, rows past the checkpoint's step are dropped (they will be redone)."""

    def __init__(self, path: Path, resume_step: int):
        self.path = path
        rows = []
        if path.exists() and resume_step > 0:
            with path.open() as f:
                rows = [r for r in csv.DictReader(f) if int(r["step"]) <= resume_step]
        self.fields: list[str] | None = list(rows[0]) if rows else None
        with path.open("w", newline="") as f:
            if rows:
                w = csv.DictWriter(f, self.fields)
                w.writeheader()
                w.writerows(rows)

    def write(self, row: dict) -> None:
        new = self.fields is None
        self.fields = self.fields or list(row)
        with self.path.open("a", newline="") as f:
            w = csv.DictWriter(f, self.fields)
            if new:
                w.writeheader()
            w.writerow(row)


@torch.no_grad()
def validation_miou(model: torch.nn.Module, val: GroupArrays, batch: int = 32) -> float:
    """mIoU (%) over every image of ``val`` at the network's input size (the learning curve's measure;
    graspall.evaluate scores at frame size). Leaves the model in the mode it found it in."""
    from graspall.evaluate import confusion, miou
    from graspall.model.inputs import to_tensors
    was_training = model.training
    model.eval()
    k = int(model.ce_weight.numel())  # background + categories
    total = np.zeros((k, k), np.int64)
    pairs = [(s, l) for s in range(len(val)) for l in range(val.rgb.shape[1])]
    for i in range(0, len(pairs), batch):
        s, l = map(np.array, zip(*pairs[i:i + batch]))
        rgb, depth = to_tensors(val.rgb[s, l], val.depth[s])
        pred = class_map(model(rgb, depth), axis=1)
        for p, label in zip(pred, val.semantic[s]):
            total += confusion(p, label, k)
    model.train(was_training)
    return 100 * miou(total)


def train(cfg: ExperimentConfig, data: GroupArrays, out: Path, progress: bool = True,
          stop_after: int | None = None, val: GroupArrays | None = None) -> Path | None:
    """Run (or resume) training; returns the path of the final ``model.pt``.

    ``stop_after`` ends this call after that many steps with a resumable ``last.pt`` (time-sliced
    training on a shared machine) and returns None; the next call carries on exactly. ``val``
    (a validation set) is scored at every checkpoint into log.csv's ``val_miou``: the learning
    curve choices are made on; it does not change the training. The checkpoint that scored
    highest is kept as ``best.pt`` (its ``val_miou`` inside): late in a run the score still
    swings by several points between checkpoints, and the last one need not be the best.
    """
    torch.set_num_threads(cfg.train.threads)
    torch.manual_seed(cfg.train.seed)
    cfg.model.num_classes = len(data.categories) + 1
    prepare_run(out, cfg)
    model = build_model(cfg.model).to(memory_format=torch.channels_last)
    model.ce_weight.copy_(class_weights(data.semantic, cfg.model.num_classes, cfg.model.class_balance))
    decay = [p for n, p in model.named_parameters() if p.ndim > 1]
    no_decay = [p for n, p in model.named_parameters() if p.ndim <= 1]
    opt = torch.optim.AdamW([{"params": decay, "weight_decay": cfg.train.weight_decay},
                             {"params": no_decay, "weight_decay": 0.0}], lr=cfg.train.lr)
    rng = np.random.default_rng(cfg.train.seed)
    step = 0
    last = out / "last.pt"
    if last.exists():
        state = read_checkpoint(last)
        load_weights(model, state["model"], str(last))
        opt.load_state_dict(state["optimizer"])
        rng.bit_generator.state = state["sampler"]
        torch.set_rng_state(state["torch_rng"])
        step = state["step"]
    log = CsvLog(out / "log.csv", step)
    best_path = out / "best.pt"  # with a validation set: the checkpoint with the highest val_miou so far
    best = read_checkpoint(best_path)["val_miou"] if val is not None and best_path.exists() and step > 0 else -1.0
    model.train()
    bar = tqdm(total=cfg.train.steps, initial=step, desc=f"train {cfg.model.architecture}", disable=not progress)
    running: dict[str, float] = {}
    counted = 0
    started = time.perf_counter()
    stop_at = cfg.train.steps if stop_after is None else min(cfg.train.steps, step + stop_after)
    while step < stop_at:
        for group in opt.param_groups:
            group["lr"] = learning_rate(step, cfg)
        batch = {k: (v.contiguous(memory_format=torch.channels_last) if v.ndim == 4 else v)
                 for k, v in data.batch(rng, cfg.train.batch_size, cfg.train.flip,
                                            cfg.train.transpose, cfg.train.crop_min,
                                            cfg.train.patch).items()}
        losses = model.losses(batch)
        if not torch.isfinite(losses["total"]):
            raise FloatingPointError(f"step {step}: loss is {float(losses['total'])}; lower train.lr")
        opt.zero_grad(set_to_none=True)
        losses["total"].backward()
        opt.step()
        step += 1
        for k, v in losses.items():
            running[k] = running.get(k, 0.0) + float(v.detach())
        counted += 1
        if step % cfg.train.log_every == 0 or step == stop_at:
            n, counted = counted, 0
            row = {"step": step, "lr": f"{learning_rate(step - 1, cfg):.3g}",
                   **{k: f"{v / n:.5f}" for k, v in running.items()},
                   "seconds": f"{time.perf_counter() - started:.1f}"}
            if val is not None:
                due = step % cfg.train.checkpoint_every == 0 or step == stop_at  # (on log rows)
                score = validation_miou(model, val) if due else None
                row["val_miou"] = "" if score is None else f"{score:.2f}"
                if score is not None and score > best:
                    best = score
                    save_checkpoint(best_path, model, cfg, data.categories, step, {"val_miou": round(score, 4)})
            log.write(row)
            bar.set_postfix(total=row["total"], ce=row["ce"])
            running = {}
        if step % cfg.train.checkpoint_every == 0 or step == stop_at:
            save_checkpoint(last, model, cfg, data.categories, step,
                            {"optimizer": opt.state_dict(), "sampler": rng.bit_generator.state,
                             "torch_rng": torch.get_rng_state()})
        bar.update(1)
    bar.close()
    if step < cfg.train.steps:
        return None
    final = out / "model.pt"
    model.eval()
    save_checkpoint(final, model.to(memory_format=torch.contiguous_format), cfg, data.categories, step,
                    {"trained_on": {"scenes": int(len(data)), "images": int(data.rgb.shape[0] * data.rgb.shape[1])}})
    return final


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", default="configs/graspall.yaml", help="experiment YAML (model + train)")
    p.add_argument("--data", required=True, help="dataset folder written by python -m sim.generate")
    p.add_argument("--out", help="run folder (default runs/<config name>)")
    p.add_argument("--steps", type=int, help="override train.steps")
    p.add_argument("--val", metavar="DIR", help="a validation dataset folder: its mIoU at every checkpoint goes "
                                                "into log.csv (val_miou), the learning curve")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    try:
        cfg = load_config(ExperimentConfig, args.config)
        if args.steps is not None:
            cfg.train.steps = args.steps
        cfg.validate()
        out = Path(args.out or Path("runs") / Path(args.config).stem)
        data = load_groups(args.data, "train", cfg.model.input_size, cfg.model.depth_scale_m,
                           (cfg.model.canny_low, cfg.model.canny_high), cfg.train.depth_enhance, not args.quiet,
                           keep_frames=cfg.train.crop_min < 1.0)
        val = (load_groups(args.val, "all", cfg.model.input_size, cfg.model.depth_scale_m,
                           (cfg.model.canny_low, cfg.model.canny_high), cfg.train.depth_enhance, not args.quiet)
               if args.val else None)
        final = train(cfg, data, out, progress=not args.quiet, val=val)
    except (ConfigError, ValueError, RuntimeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {final}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
