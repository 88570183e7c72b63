"""Learning curves of training runs side by side: ``python -m bench.learning_curves NAME=RUN ...``.

Each RUN is a folder written by ``python -m graspall.train ... --val DIR`` (or its ``log.csv``). From its
``log.csv`` this keeps the validation mIoU at every checkpoint (``val_miou``: at the network's input
size, with the batch-norm statistics as training left them, so single points swing by several points;
the shipped figures are scored after ``graspall.recalibrate``) and the median seconds a training step
(from the cumulative ``seconds`` column, which restarts when a run is resumed). Saves the curves as
JSON (default bench/results/learning_curves.json) and a plot (default docs/img/learning_curves.png, or beside
another ``--out``).
"""
from __future__ import annotations

import argparse
import csv
import statistics
from pathlib import Path

from bench.report import figure_path, line_plot, named_path, report, save_plot

DEFAULT_OUT = "bench/results/learning_curves.json"
DEFAULT_PLOT = "docs/img/learning_curves.png"


def read_curve(path: str | Path) -> dict:
    """The validation curve and step time of one run; ``path`` is the run folder or its log.csv.

    Raises ValueError naming the file, row and field when the log is not a training log with a
    validation set."""
    path = Path(path)
    log = path / "log.csv" if path.is_dir() else path
    if not log.is_file():
        raise ValueError(f"{log}: not found (a run folder of python -m graspall.train, or its log.csv)")
    with log.open(newline="") as f:
        reader = csv.DictReader(f)
        fields = reader.fieldnames or []
        for field in ("step", "seconds", "val_miou"):
            if field not in fields:
                raise ValueError(f"{log}: no '{field}' column (a curve needs a run trained with --val)")
        rows = list(reader)
    steps, scores, step_seconds = [], [], []
    previous: tuple[int, float] | None = None
    for number, row in enumerate(rows, start=2):  # line 1 is the header
        step, seconds = _number(log, number, row, "step", int), _number(log, number, row, "seconds", float)
        if previous is not None and step <= previous[0]:
            raise ValueError(f"{log}, line {number}: step {step} does not follow step {previous[0]}")
        if previous is not None and seconds > previous[1]:  # a resumed call restarts its clock
            step_seconds.append((seconds - previous[1]) / (step - previous[0]))
        previous = (step, seconds)
        if row["val_miou"].strip():
            score = _number(log, number, row, "val_miou", float)
            if not 0.0 <= score <= 100.0:
                raise ValueError(f"{log}, line {number}: val_miou {score}: expected a percentage in [0, 100]")
            steps.append(step)
            scores.append(score)
    if not steps:
        raise ValueError(f"{log}: no row has a val_miou (was the run given --val, and did it reach a checkpoint?)")
    return {"log": str(log), "steps": steps, "val_miou": scores, "last_step": previous[0],
            "seconds_per_step": round(statistics.median(step_seconds), 3) if step_seconds else None}


def _number(log: Path, line: int, row: dict, field: str, kind: type) -> int | float:
    text = (row.get(field) or "").strip()
    try:
        return kind(text)
    except ValueError:
        raise ValueError(f"{log}, line {line}: {field} {text!r}: expected {'a whole number' if kind is int else 'a number'}") from None


def plot(curves: dict[str, dict], path: Path) -> None:
    fig, ax = line_plot((6.4, 3.6))
    for name, curve in curves.items():
        ax.plot(curve["steps"], curve["val_miou"], marker="o", markersize=2.5, linewidth=1.2, label=name)
    save_plot(fig, ax, path, "training step (batches of the run's batch size)", "validation mIoU (%)",
              "Learning curves (before recalibration)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.learning_curves", description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=named_path, metavar="NAME=RUN", help="a name and a run folder (or its log.csv)")
    ap.add_argument("--out", default=DEFAULT_OUT)
    ap.add_argument("--plot", help=f"the figure (default: {DEFAULT_PLOT} with the default --out, else beside --out)")
    args = ap.parse_args(argv)
    names = [name for name, _ in args.runs]
    if len(set(names)) != len(names):
        ap.error(f"each run needs its own name; given {names}")
    try:
        curves = {name: read_curve(path) for name, path in args.runs}
        plot(curves, figure_path(args.plot, args.out, DEFAULT_OUT, DEFAULT_PLOT))
        report({"benchmark": "learning_curves", "runs": curves}, args.out)
    except (ValueError, OSError) as exc:  # a bad log, or an unwritable --plot / --out
        ap.exit(2, f"error: {exc}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
