"""How every benchmark reports: print the result as JSON and save it atomically, with the machine it ran on;
and its line plots, labelled and saved one way."""
from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path

from graspall.dataset import atomic_write_json


def report(result: dict, out: str | Path) -> dict:
    result = {**result, "machine": {"processor": platform.processor() or platform.machine(),
                                    "python": platform.python_version()}}
    print(json.dumps(result, indent=1))
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(Path(out), result)
    return result


def named_path(text: str) -> tuple[str, str]:
    """An argparse type for the benchmarks' NAME=PATH arguments (a label and a checkpoint or run folder)."""
    name, sep, path = text.partition("=")
    if not sep or not name or not path:
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=PATH (e.g. graspall=checkpoints/graspall.pt)")
    return name, path


def figure_path(figure: str | None, out: str, default_out: str, default_figure: str) -> Path:
    """Where a benchmark's figure goes: ``figure`` when given; the README's picture (``default_figure``) only
    when the JSON goes to its default place too; else beside the JSON, with its stem. So a check run with
    its own ``--out`` never redraws a picture the README shows."""
    if figure is not None:
        return Path(figure)
    if Path(out) == Path(default_out):
        return Path(default_figure)
    beside = Path(out).with_suffix(".png")
    # A JSON sent to a ``.png`` name must not be overwritten by its own figure.
    return beside if beside != Path(out) else Path(out).with_name(f"{Path(out).stem}_figure.png")


def line_plot(figsize: tuple[float, float] = (6.0, 3.6)):
    """A matplotlib figure and axes on the file-only backend (benchmarks run headless)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt.subplots(figsize=figsize)


def save_plot(fig, ax, path: Path, xlabel: str, ylabel: str, title: str, legend_size: int = 8, dpi: int = 120) -> None:
    """Label, grid and legend the axes, write the figure to ``path`` (its folder made) and free it."""
    import matplotlib.pyplot as plt
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=legend_size)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
