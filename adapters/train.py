"""Adapt a sim-trained model to target-domain images in three stages: ``python -m adapters.train``.

    python -m adapters.train --config configs/adapt.yaml --source data/cell --target data/real_like_target \
        --target-labels data/real_like_val_frames --init checkpoints/graspall.pt --out runs/adapt

Stages (Supplementary Sec. 4; weights and steps from the config):

0. ``depth`` (no training): with ``depth.enhance`` the adapted model reads every depth frame through
   TSD-En (``graspall.depth``: the paper's depth enhancement, Suppl. Sec. 5), source and target alike,
   and its checkpoints say so, so every later user of them does the same.
1. ``synthetic``: the model's own training losses on source groups restyled by FDA with
   target frames (source labels only).
2. ``mixed``: the same, plus entropy minimisation on unlabelled target frames.
3. ``real``: pseudo-labels are made once from the stage-2 model (or the average of
   ``pseudo.band_models``), then: FDA source losses + cross-entropy on the target's
   confident pixels + entropy.

``--target`` is a folder of plain RGB + depth images (``adapters.target``); their labels are
never read. ``--target-labels`` is a separate labelled folder of the same kind, used only to
report target mIoU per luminance bin before adaptation and after each stage (``report.json``,
``report.md``). The run folder gets ``config.yaml``, ``log.csv``, ``last.pt`` (resumable),
``pseudo_labels.npz``, one checkpoint per stage and ``model.pt`` (the last stage's).
Running the same command again resumes where it stopped, with the same result.
"""
from __future__ import annotations

import argparse
import io
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from adapters.config import STAGES, AdaptConfig, StageConfig
from adapters.entropy import entropy_loss
from adapters.fda import fda
from adapters.pseudo import IGNORE, apply_thresholds, average, class_thresholds
from adapters.target import TargetArrays, TargetFolderError, TargetFrame, read_folder, to_arrays, with_enhanced_depth
from graspall.config import ConfigError, load_config, to_dict
from graspall.data import GroupArrays, load_groups
from graspall.dataset import DatasetError, atomic_write_bytes, atomic_write_json
from graspall.evaluate import LUMINANCE_BINS, bin_name, confusion, miou
from graspall.imaging import class_map
from graspall.model import CheckpointError, load_model, load_weights, read_checkpoint, save_checkpoint
from graspall.model.config import ExperimentConfig
from graspall.model.inputs import to_tensors
from graspall.model.plc import histogram_mean
from graspall.segmenter import predict_logits
from graspall.train import CsvLog, prepare_run

LOSSES = ("source", "entropy", "pseudo", "total")  # log.csv columns, the same in every stage
REPORT_ROWS = {"source_only": "source only", "depth": "+ TSD-En depth", "synthetic": "+ FDA", "mixed": "+ entropy",
               "real": "+ pseudo-labels"}


def adapted_depth_enhance(init: ExperimentConfig, cfg: AdaptConfig) -> bool:
    """Whether the adapted model reads depth through TSD-En: if its init did, or the adaptation asks."""
    return init.train.depth_enhance or cfg.depth.enhance


def poly_lr(step: int, stage: StageConfig) -> float:
    """The reference's poly decay (power 0.9) from the stage's peak."""
    return stage.lr * (1.0 - step / max(1, stage.steps)) ** 0.9


# --- FDA with luminance-matched target frames --------------------------------------------------
class TargetSampler:
    """Target frames for restyling: random, or among the ``window`` nearest in luminance to each source frame."""

    def __init__(self, target: TargetArrays, match_luminance: bool, window: int):
        self.target, self.match, self.window = target, match_luminance, min(window, len(target))
        self.order = np.argsort(target.luminance, kind="stable")
        self.sorted_lum = target.luminance[self.order]

    def pick(self, luminance: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        n = len(self.target)
        if not self.match:
            return rng.integers(n, size=len(luminance))
        centre = np.searchsorted(self.sorted_lum, luminance)
        start = np.clip(centre - self.window // 2, 0, n - self.window)
        return self.order[start + rng.integers(self.window, size=len(luminance))]

    def images(self, idx: np.ndarray) -> torch.Tensor:
        return to_tensors(self.target.rgb[idx], self.target.depth[idx])[0]


def restyle(batch: dict[str, torch.Tensor], sampler: TargetSampler, L: float, rng: np.random.Generator) -> dict:
    """The source batch with its input and its brightest-image target restyled by FDA."""
    out = dict(batch)
    for key in ("rgb", "rgb_max"):
        picks = sampler.pick(histogram_mean(batch[key]).numpy(), rng)
        out[key] = fda(batch[key], sampler.images(picks), L)
    return out


def target_batch(target: TargetArrays, labels: np.ndarray | None, rng: np.random.Generator, size: int,
                 flip: bool) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
    idx = rng.integers(len(target), size=size)
    rgb, depth = target.rgb[idx].copy(), target.depth[idx].copy()
    lab = labels[idx].copy() if labels is not None else None
    if flip:
        for i in np.flatnonzero(rng.random(size) < 0.5):
            rgb[i], depth[i] = rgb[i][:, ::-1], depth[i][:, :, ::-1]
            if lab is not None:
                lab[i] = lab[i][:, ::-1]
    rgb_t, depth_t = to_tensors(rgb, depth)
    return rgb_t, depth_t, (torch.from_numpy(lab.astype(np.int64)) if lab is not None else None)


# --- pseudo-labels -------------------------------------------------------------------------------
@torch.inference_mode()
def _probabilities(model: torch.nn.Module, target: TargetArrays, batch: int = 32):
    for i in range(0, len(target), batch):
        rgb_t, depth_t = to_tensors(target.rgb[i:i + batch], target.depth[i:i + batch])
        yield F.softmax(model(rgb_t, depth_t), dim=1)


def make_pseudo_labels(models: list[torch.nn.Module], target: TargetArrays, classes: int, percentile: float,
                       cap: float) -> tuple[np.ndarray, np.ndarray]:
    """(N, s, s) uint8 labels (255 = unsure) and the per-class thresholds, from the models' mean softmax."""
    for m in models:
        m.eval()
    confidence, predicted = [], []
    for probs in zip(*(_probabilities(m, target) for m in models)):
        p = average(list(probs))
        c, k = p.max(1)
        confidence.append(c.numpy())
        predicted.append(k.numpy())
    conf, pred = np.concatenate(confidence), np.concatenate(predicted)
    thresholds = class_thresholds(conf, pred, classes, percentile, cap)
    return apply_thresholds(conf, pred, thresholds), thresholds


def _save_npz(path: Path, **arrays) -> None:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


# --- evaluation on the labelled target folder ----------------------------------------------------
def evaluate_target(model: torch.nn.Module, cfg: ExperimentConfig, frames: list[TargetFrame],
                    depth_enhance: bool | None = None) -> dict:
    """mIoU (percent) overall and per luminance bin of the model on labelled target frames.

    ``depth_enhance``: TSD-En on the frames' depth (None: as the model's config says); frames whose
    depth is already enhanced (``adapters.target.with_enhanced_depth``) pass False."""
    if depth_enhance is None:
        depth_enhance = cfg.train.depth_enhance
    was_training = model.training
    model.eval()
    k = cfg.model.num_classes
    total = np.zeros((k, k), np.int64)
    per_bin = {bin_name(*b): np.zeros((k, k), np.int64) for b in LUMINANCE_BINS}
    counts = {name: 0 for name in per_bin}
    for i in range(0, len(frames), 16):
        chunk = frames[i:i + 16]
        sizes = {f.rgb.shape for f in chunk}
        groups = [chunk] if len(sizes) == 1 else [[f] for f in chunk]  # predict_logits wants one frame size
        for g in groups:
            logits = predict_logits(model, [f.rgb for f in g], [f.depth for f in g], cfg.model.input_size,
                                    cfg.model.depth_scale_m, depth_enhance)
            for f, pred in zip(g, class_map(logits, axis=1)):
                valid = f.label != IGNORE
                c = confusion(pred[valid], f.label[valid], k)
                total += c
                for b in LUMINANCE_BINS:
                    if b[0] <= f.luminance < b[1]:
                        per_bin[bin_name(*b)] += c
                        counts[bin_name(*b)] += 1
    model.train(was_training)
    return {"miou": round(100 * miou(total), 2),
            "miou_by_luminance": {n: (round(100 * miou(c), 2) if c.sum() else None) for n, c in per_bin.items()},
            "images_by_luminance": counts, "images": len(frames)}


def report_markdown(report: dict) -> str:
    bins = [bin_name(*b) for b in LUMINANCE_BINS]
    lines = ["| stage | " + " | ".join(bins) + " | all |", "|---" * (len(bins) + 2) + "|"]
    for key, label in REPORT_ROWS.items():
        if key in report:
            r = report[key]
            cells = [("-" if r["miou_by_luminance"][b] is None else f"{r['miou_by_luminance'][b]:.1f}") for b in bins]
            lines.append(f"| {label} | " + " | ".join(cells) + f" | {r['miou']:.1f} |")
    return "\n".join(lines) + "\n"


# --- the three stages ------------------------------------------------------------------------------
class Adaptation:
    """One adaptation run: its model, data, books and resumable state."""

    def __init__(self, cfg: AdaptConfig, init: str | Path, source: GroupArrays, target: TargetArrays,
                 evaluation: list[TargetFrame] | None, out: Path, run_record: dict, progress: bool = True):
        self.cfg, self.source, self.target, self.evaluation, self.out = cfg, source, target, evaluation, out
        self.progress = progress
        torch.set_num_threads(cfg.train.threads)
        torch.manual_seed(cfg.train.seed)
        self.model, self.exp, payload = load_model(init)
        # The init's own depth path scores the "source only" row; the adapted model reads depth
        # through TSD-En if the config asks, and its checkpoints say so to every later user.
        self.init_enhances = self.exp.train.depth_enhance
        self.exp.train.depth_enhance = adapted_depth_enhance(self.exp, cfg)
        self.evaluation_enhanced = (with_enhanced_depth(evaluation) if evaluation is not None
                                    and self.exp.train.depth_enhance else evaluation)
        if payload["categories"] != source.categories:
            raise CheckpointError(f"{init} predicts {payload['categories']}, the source data has {source.categories}")
        self.categories = payload["categories"]
        prepare_run(out, run_record)
        self.sampler = TargetSampler(target, cfg.fda.match_luminance, cfg.fda.match_window)
        self.rng = np.random.default_rng(cfg.train.seed)
        self.stage_index, self.step = 0, 0
        self.optimizer_state = None
        self.report_path = out / "report.json"
        self.report: dict = {}
        last = out / "last.pt"
        if last.exists():
            state = read_checkpoint(last)
            load_weights(self.model, state["model"], str(last))
            self.rng.bit_generator.state = state["sampler"]
            torch.set_rng_state(state["torch_rng"])
            self.stage_index, self.step, self.optimizer_state = state["stage_index"], state["stage_step"], state["optimizer"]
            if self.report_path.exists():
                self.report = json.loads(self.report_path.read_text())
        self.model = self.model.to(memory_format=torch.channels_last)

    # books
    def global_step(self) -> int:
        return sum(self.cfg.stage(n).steps for n in STAGES[:self.stage_index]) + self.step

    def _save_last(self, optimizer: torch.optim.Optimizer | None) -> None:
        save_checkpoint(self.out / "last.pt", self.model, self.exp, self.categories, self.global_step(),
                        {"stage_index": self.stage_index, "stage_step": self.step,
                         "optimizer": optimizer.state_dict() if optimizer is not None else None,
                         "sampler": self.rng.bit_generator.state, "torch_rng": torch.get_rng_state()})

    def _record(self, key: str, depth_enhance: bool | None = None) -> None:
        """Score the model on the labelled target frames, as the adapted model reads them unless
        ``depth_enhance`` says otherwise (the "source only" row: as the init reads them)."""
        if self.evaluation is None or key in self.report:
            return
        if depth_enhance is None or depth_enhance == self.exp.train.depth_enhance:
            scored = evaluate_target(self.model, self.exp, self.evaluation_enhanced, depth_enhance=False)
        else:
            scored = evaluate_target(self.model, self.exp, self.evaluation, depth_enhance=depth_enhance)
        self.report[key] = scored
        atomic_write_json(self.report_path, self.report)
        atomic_write_bytes(self.out / "report.md", report_markdown(self.report).encode())

    def _pseudo_labels(self) -> np.ndarray:
        path = self.out / "pseudo_labels.npz"
        if path.exists():
            saved = np.load(path)
            if list(saved["names"]) != self.target.names:
                raise DatasetError(f"{path} labels other target frames than {len(self.target)} in --target")
            return saved["labels"]
        models = [self.model]
        if self.cfg.pseudo.band_models:
            models = [load_model(p)[0] for p in self.cfg.pseudo.band_models]
        labels, thresholds = make_pseudo_labels(models, self.target, self.exp.model.num_classes,
                                                 self.cfg.pseudo.percentile, self.cfg.pseudo.cap)
        self.model.train()
        _save_npz(path, labels=labels, thresholds=thresholds, names=np.array(self.target.names))
        return labels

    # training
    def run(self, stop_after: int | None = None) -> Path | None:
        """Run (or resume) the stages; returns ``model.pt``, or None when ``stop_after`` steps ended the call."""
        self._record("source_only", depth_enhance=self.init_enhances)
        if self.exp.train.depth_enhance != self.init_enhances:
            self._record("depth")  # the sim-trained weights, reading TSD-En depth
        trained = [n for n in STAGES if self.cfg.stage(n).steps]
        if not trained:
            raise ConfigError("stages: every stage has 0 steps; nothing to adapt")
        log = CsvLog(self.out / "log.csv", self.global_step())
        budget = stop_after
        while self.stage_index < len(STAGES):
            name = STAGES[self.stage_index]
            stage = self.cfg.stage(name)
            if self.step < stage.steps:
                ran = self._run_stage(name, stage, log, budget)
                budget = None if budget is None else budget - ran
                if self.step < stage.steps:
                    return None  # this call's budget is spent; last.pt resumes mid-stage
            if stage.steps:
                save_checkpoint(self.out / f"{name}.pt", self.model.to(memory_format=torch.contiguous_format),
                                self.exp, self.categories, self.global_step(),
                                {"adapted": {"stage": name, "fda_L": self.cfg.fda.L}})
                self.model = self.model.to(memory_format=torch.channels_last)
                self._record(name)
            self.stage_index, self.step, self.optimizer_state = self.stage_index + 1, 0, None
            self._save_last(None)
        final = self.out / "model.pt"
        atomic_write_bytes(final, (self.out / f"{trained[-1]}.pt").read_bytes())
        return final

    def _run_stage(self, name: str, stage: StageConfig, log: CsvLog, budget: int | None) -> int:
        """Run a stage up to its end or ``budget`` steps; returns how many steps ran."""
        labels = self._pseudo_labels() if stage.pseudo_weight > 0 else None
        self.model.train()
        decay = [p for p in self.model.parameters() if p.ndim > 1]
        no_decay = [p for p in self.model.parameters() if p.ndim <= 1]
        opt = torch.optim.AdamW([{"params": decay, "weight_decay": self.cfg.train.weight_decay},
                                 {"params": no_decay, "weight_decay": 0.0}], lr=stage.lr)
        if self.optimizer_state is not None:
            opt.load_state_dict(self.optimizer_state)
        t = self.cfg.train
        stop_at = stage.steps if budget is None else min(stage.steps, self.step + budget)
        bar = tqdm(total=stage.steps, initial=self.step, desc=f"adapt {name}", disable=not self.progress)
        running: dict[str, float] = {}
        counted, started, ran = 0, time.perf_counter(), 0
        while self.step < stop_at:
            for group in opt.param_groups:
                group["lr"] = poly_lr(self.step, stage)
            losses = self._losses(stage, labels)
            if not torch.isfinite(losses["total"]):
                raise FloatingPointError(f"stage {name} step {self.step}: loss is {float(losses['total'])}; "
                                         f"lower stages.{name}.lr")
            opt.zero_grad(set_to_none=True)
            losses["total"].backward()
            opt.step()
            self.step += 1
            ran += 1
            for k, v in losses.items():
                running[k] = running.get(k, 0.0) + float(v.detach())
            counted += 1
            if self.step % t.log_every == 0 or self.step == stop_at:
                row = {"stage": name, "step": self.global_step(), "lr": f"{poly_lr(self.step - 1, stage):.3g}",
                       **{k: (f"{running[k] / counted:.5f}" if k in running else "") for k in LOSSES},
                       "seconds": f"{time.perf_counter() - started:.1f}"}
                log.write(row)
                bar.set_postfix(total=row["total"])
                running, counted = {}, 0
            if self.step % t.checkpoint_every == 0 or self.step == stop_at:
                self.optimizer_state = opt.state_dict()
                self._save_last(opt)
            bar.update(1)
        bar.close()
        return ran

    def _losses(self, stage: StageConfig, labels: np.ndarray | None) -> dict[str, torch.Tensor]:
        t, out = self.cfg.train, {}
        total = torch.zeros(())
        if stage.source_weight > 0:
            batch = restyle(self.source.batch(self.rng, t.batch_size, t.flip), self.sampler, self.cfg.fda.L, self.rng)
            batch = {k: (v.contiguous(memory_format=torch.channels_last) if v.ndim == 4 else v) for k, v in batch.items()}
            source = self.model.losses(batch)
            out["source"] = source["total"]
            total = total + stage.source_weight * source["total"]
        if stage.entropy_weight > 0 or stage.pseudo_weight > 0:
            rgb, depth, lab = target_batch(self.target, labels, self.rng, t.target_batch_size, t.flip)
            logits = self.model(rgb.contiguous(memory_format=torch.channels_last), depth)
            if stage.entropy_weight > 0:
                out["entropy"] = entropy_loss(logits, self.cfg.entropy.ita)
                total = total + stage.entropy_weight * out["entropy"]
            if stage.pseudo_weight > 0:
                out["pseudo"] = F.cross_entropy(logits, lab, ignore_index=IGNORE)
                if torch.isnan(out["pseudo"]):  # a batch with every pixel unsure
                    out["pseudo"] = logits.sum() * 0.0
                total = total + stage.pseudo_weight * out["pseudo"]
        out["total"] = total
        return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m adapters.train", description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default="configs/adapt.yaml")
    ap.add_argument("--source", required=True, help="labelled source dataset (python -m sim.generate)")
    ap.add_argument("--target", required=True, help="folder of plain target RGB + depth images (never their labels)")
    ap.add_argument("--target-labels", help="labelled target folder for the per-stage report only")
    ap.add_argument("--init", required=True, help="the sim-trained checkpoint to adapt")
    ap.add_argument("--out", default="runs/adapt")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    try:
        cfg = load_config(AdaptConfig, args.config).validate()
        _, exp, _ = load_model(args.init)
        target_frames = read_folder(args.target)
        evaluation = read_folder(args.target_labels, exp.model.num_classes) if args.target_labels else None
        if evaluation is not None:
            shared = sorted({f.name for f in evaluation} & {f.name for f in target_frames})
            if shared:
                raise TargetFolderError(f"{args.target_labels} shares frames with --target ({shared[:3]}): "
                                        "evaluation frames must be held out from adaptation")
        enhance = adapted_depth_enhance(exp, cfg)
        target = to_arrays(target_frames, exp.model.input_size, exp.model.depth_scale_m, enhance)
        source = load_groups(args.source, "train", exp.model.input_size, exp.model.depth_scale_m,
                             (exp.model.canny_low, exp.model.canny_high), enhance, not args.quiet)
        record = {"adapt": to_dict(cfg), "init": str(args.init), "source": str(args.source),
                  "target": str(args.target), "target_labels": args.target_labels}
        run = Adaptation(cfg, args.init, source, target, evaluation, Path(args.out), record, not args.quiet)
        final = run.run()
    except (ConfigError, TargetFolderError, DatasetError, CheckpointError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if run.report:
        print(report_markdown(run.report))
    print(f"wrote {final}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
