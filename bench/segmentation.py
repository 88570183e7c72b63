"""GraspALL against the baselines (and any ablations present) on one dataset split, in the paper's Table 1 layout.

``python -m bench.segmentation`` (default: the cell's test set, ``data/cell_test``, every scene of it)
evaluates every checkpoint it finds
(``checkpoints/graspall.pt`` (shipped), ``checkpoints/graspall_paper.pt`` (the paper's model as written),
``checkpoints/baselines/*.pt``, ``runs/ablation_*/model.pt``;
or ``--checkpoint NAME=PATH`` repeated) with ``graspall.evaluate``, prints the Markdown
table (each mIoU with its 95% interval from resampling scenes), and saves
bench/results/segmentation.json and docs/img/miou_vs_luminance.png (with another ``--out``, the figure
goes beside that file instead).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bench.report import figure_path, line_plot, named_path, report, save_plot
from graspall.config import ConfigError, count_arg, project_path
from graspall.dataset import DatasetError, check_writable
from graspall.evaluate import evaluate, interval_text
from graspall.model import CheckpointError

DEFAULT_OUT = "bench/results/segmentation.json"
DEFAULT_PLOT = "docs/img/miou_vs_luminance.png"


def default_checkpoints() -> dict[str, Path]:
    found = {"graspall": project_path("checkpoints/graspall.pt"), "graspall-paper": project_path("checkpoints/graspall_paper.pt")}
    for name in ("rgb", "early_fusion", "two_stream"):
        found[name.replace("_", "-")] = project_path(f"checkpoints/baselines/{name}.pt")
    for path in sorted(Path("runs").glob("ablation_*/model.pt")):
        found[path.parent.name.replace("_", "-")] = path
    return {k: v for k, v in found.items() if v.is_file()}


def _with_interval(value: float | None, ci: list[float] | None) -> str:
    if value is None:
        return "-"
    return f"{value:.1f}" if ci is None else f"{value:.1f} ({interval_text(ci)})"


def table(results: dict[str, dict]) -> str:
    bins = list(next(iter(results.values()))["miou_by_luminance"])
    lines = ["| method | params | GFLOPs | ms / frame | " + " | ".join(f"mIoU {b}" for b in bins) + " | mIoU all |",
             "|---" * (len(bins) + 5) + "|"]
    for name, r in results.items():
        cis = r.get("miou_by_luminance_ci95", {})
        cells = [_with_interval(r["miou_by_luminance"][b], cis.get(b)) for b in bins]
        gflops = "-" if r["flops"] is None else f"{r['flops'] / 1e9:.2f}"  # an ONNX model has no FLOP count
        lines.append(f"| {name} | {r['parameters'] / 1e6:.2f} M | {gflops} | {r['cpu']['median_ms']:.1f} | "
                     + " | ".join(cells) + f" | {_with_interval(r['miou'], r.get('miou_ci95'))} |")
    cats = [c for c in next(iter(results.values()))["iou_by_category"]]
    lines += ["", "| method | " + " | ".join(cats) + " |", "|---" * (len(cats) + 1) + "|"]
    for name, r in results.items():
        lines.append(f"| {name} | " + " | ".join("-" if r["iou_by_category"][c] is None else f"{r['iou_by_category'][c]:.1f}"
                                                 for c in cats) + " |")
    if all("corruption" in r for r in results.values()):
        kinds = list(next(iter(results.values()))["corruption"])
        lines += ["", "| method (luminance 30-120) | " + " | ".join(kinds) + " |", "|---" * (len(kinds) + 1) + "|"]
        for name, r in results.items():
            lines.append(f"| {name} | " + " | ".join(f"{r['corruption'][k]:.1f}" for k in kinds) + " |")
    return "\n".join(lines)


def plot(results: dict[str, dict], path: Path) -> None:
    fig, ax = line_plot((6, 3.6))
    for name, r in results.items():
        bins = [b for b, v in r["miou_by_luminance"].items() if v is not None]
        ax.plot(bins, [r["miou_by_luminance"][b] for b in bins], marker="o", label=name,
                linewidth=2.5 if name == "graspall" else 1.2)
    save_plot(fig, ax, path, "luminance of the input (mean grey level)", "mIoU (%)",
              "Segmentation across illumination (test split)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.segmentation", description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data/cell_test", help="dataset folder (default: the cell's test set, seed 2)")
    ap.add_argument("--split", default="all", help="split of --data (default: all; the cell's test set is one folder)")
    ap.add_argument("--no-corruptions", action="store_true", help="skip the corruption robustness runs")
    ap.add_argument("--checkpoint", action="append", type=named_path, metavar="NAME=PATH", help="evaluate these instead of the defaults")
    ap.add_argument("--fps-runs", type=count_arg, default=100)
    ap.add_argument("--out", default=DEFAULT_OUT)
    ap.add_argument("--plot", help=f"the mIoU-against-luminance figure (default: {DEFAULT_PLOT} with the default "
                                   "--out, else beside --out)")
    args = ap.parse_args(argv)
    checkpoints = dict(args.checkpoint) if args.checkpoint else default_checkpoints()
    if not checkpoints:
        ap.error("no checkpoints found; train them first (README, 'The model')")
    missing = [f"{name}={path}" for name, path in checkpoints.items() if not Path(path).is_file()]
    if missing:  # before any checkpoint is scored
        print(f"error: --checkpoint: no such file: {', '.join(missing)}", file=sys.stderr)
        return 2
    try:
        check_writable(Path(args.out).parent, "--out")
        results = {name: evaluate(path, args.data, args.split, not args.no_corruptions, fps_runs=args.fps_runs)[0]
                   for name, path in checkpoints.items()}
    except (CheckpointError, DatasetError, ConfigError, OSError) as exc:  # before any figure or JSON is written
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(table(results))
    plot(results, figure_path(args.plot, args.out, DEFAULT_OUT, DEFAULT_PLOT))
    report({"benchmark": "segmentation", "data": args.data, "split": args.split, "results": results}, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
