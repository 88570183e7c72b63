"""End-to-end illumination benchmark: closed-loop grasp success and segmentation of every method across lighting.

    python -m bench.illumination --config configs/benchmark.yaml [--workers N] [--ray-address ADDR]

For every method of the config (a checkpoint and a grasp strategy), the trials of
``run_sim.py`` (``sim.run.run_trials``: the same world, schedule and judge) run round by
round as independent jobs, in local processes or on a Ray cluster (``graspall.parallel``);
each finished job is saved at once, so an interrupted benchmark resumes where it stopped.
Then, on a quiet machine, every checkpoint's mIoU per luminance bin on the dataset's test
split (generated first if missing), its parameters, FLOPs and CPU frame time; and a figure
of one scene at several luminances with each method's mask and grasp point. Writes the
Markdown report and JSON (``--out``), the plots, and with ``--readme`` the README's results
section between its benchmark markers.

Honesty: the trial seed must differ from the training dataset's seed (scene streams are
disjoint), every method walks the same seeded scenes with the same attempt budget, and an
attempt whose segmentation missed a garment still counts, as a failure.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bench.report import line_plot, save_plot
from graspall.config import ConfigError, check_seed, count_arg, load_config, project_path, require, to_dict
from graspall.dataset import DatasetError, atomic_write_bytes, atomic_write_json, check_writable
from graspall.grasp import STRATEGIES
from graspall.parallel import ParallelError, run_jobs
from graspall.protocol import bin_label
from graspall.trials import summarise

README_START, README_END = "<!-- benchmark:start -->", "<!-- benchmark:end -->"


@dataclass
class Method:
    name: str = ""
    checkpoint: str = ""
    strategy: str = "depth-optimal"
    closed_loop: bool = True  # false: segmentation and speed only (no grasp trials)


@dataclass
class BenchmarkConfig:
    trials_config: str = "configs/sim_trials.yaml"  # the world and protocol run_sim.py uses
    seed: int = 20_000  # trial seed: never used in development, disjoint from the dataset's
    trials: int = 15  # attempts per luminance bin and round
    rounds: int = 3
    methods: list[Method] = field(default_factory=list)
    dataset_config: str = "configs/dataset.yaml"  # the training data's config: its seed must differ
    data: str = "data/migg"  # segmentation is scored on this dataset's test split (generated if missing)
    split: str = "test"
    # A test set that is its own folder (the cell's: data/cell_test, seed 2, 200 scenes): generated if
    # missing from dataset_config with this seed and scene count, scored whole (split: all).
    test_seed: int | None = None
    test_scenes: int | None = None
    speed_runs: int = 100  # timed frames per model
    threads: int = 2  # torch threads for segmentation and timing (trial workers use 1 each)
    figure_luminance: list[float] = field(default_factory=lambda: [8.0, 25.0, 60.0, 105.0])


def load_benchmark(path: str) -> BenchmarkConfig:
    cfg = load_config(BenchmarkConfig, path)
    require(bool(cfg.methods), "methods", "list at least one method (name, checkpoint, strategy)")
    names = [m.name for m in cfg.methods]
    require(len(set(names)) == len(names) and all(names), "methods", f"every method needs a unique name, got {names}")
    for i, m in enumerate(cfg.methods):
        require(m.strategy in STRATEGIES, f"methods[{i}].strategy", f"'{m.strategy}' is not one of {list(STRATEGIES)}")
        m.checkpoint = str(project_path(m.checkpoint))
        require(Path(m.checkpoint).is_file(), f"methods[{i}].checkpoint",
                f"{m.checkpoint} does not exist (train it: README, 'The model')")
    require(cfg.trials > 0 and cfg.rounds > 0, "trials/rounds", "must be positive counts")
    require(cfg.threads > 0 and cfg.speed_runs > 0, "threads/speed_runs", "must be positive counts")
    check_seed(cfg.seed, "seed")
    if cfg.test_seed is not None:
        check_seed(cfg.test_seed, "test_seed")
    from sim.config import load_sim_config
    data_seed = load_sim_config(cfg.dataset_config).dataset.seed
    require(cfg.seed != data_seed, "seed", f"{cfg.seed} is the training dataset's seed ({cfg.dataset_config}); "
            "test scenes must come from another stream")
    if cfg.test_seed is not None:
        require(cfg.test_seed != data_seed, "test_seed", f"{cfg.test_seed} is the training dataset's seed "
                f"({cfg.dataset_config}); the test set must come from another stream")
        require(cfg.test_scenes is not None and cfg.test_scenes > 0, "test_scenes",
                "a positive scene count is needed with test_seed")
        require(cfg.split == "all", "split", f"'{cfg.split}': a test set of its own seed is scored whole ('all')")
    return cfg


def trial_config(cfg: BenchmarkConfig, method: Method):
    from sim.config import TrialConfig, validate_trials
    t = load_config(TrialConfig, cfg.trials_config)
    t.seed = cfg.seed
    t.protocol.trials, t.protocol.rounds, t.protocol.strategy = cfg.trials, cfg.rounds, method.strategy
    return validate_trials(t)


def file_digest(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


# --- closed-loop trials: one job per (method, round) -------------------------------------------------
def trial_jobs(cfg: BenchmarkConfig, out: Path) -> list[dict]:
    jobs = []
    for m in cfg.methods:
        if not m.closed_loop:
            continue
        tcfg = to_dict(trial_config(cfg, m))
        fp = hashlib.sha256(json.dumps({"trials": tcfg, "checkpoint": file_digest(m.checkpoint)},
                                       sort_keys=True).encode()).hexdigest()[:16]
        for r in range(cfg.rounds):
            jobs.append({"method": m.name, "checkpoint": m.checkpoint, "trials": tcfg, "round": r,
                         "fingerprint": fp, "path": str(out / "trials" / m.name / f"round_{r}.json")})
    return jobs


def finished(job: dict) -> bool:
    """Has this job's result been saved by an earlier run? A result made otherwise is refused, not mixed in."""
    path = Path(job["path"])
    if not path.is_file():
        return False
    try:
        saved = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{path}: unreadable trial result ({exc}); delete it to rerun that round") from None
    if saved.get("fingerprint") != job["fingerprint"]:
        raise DatasetError(f"{path} was made with another trial config or checkpoint; delete it (or use another "
                           "--out) to rerun that round")
    return True


def run_trial_job(job: dict) -> dict:
    """Worker side: one round of one method, exactly as run_sim.py runs it; saved before returning."""
    import torch
    torch.set_num_threads(1)  # one core per worker: workers, not threads, share the machine
    from graspall.config import from_dict
    from sim.config import TrialConfig
    from sim.run import make_perception, run_trials
    from sim.trials import schedule_parts
    t0 = time.time()
    tcfg = from_dict(TrialConfig, job["trials"])
    rows = run_trials(tcfg, quiet=True, perception=make_perception(job["checkpoint"], list(tcfg.world.scene.categories)),
                      parts=[p for p in schedule_parts(tcfg.protocol) if p[0] == job["round"]])
    result = {"method": job["method"], "round": job["round"], "fingerprint": job["fingerprint"],
              "wall_s": round(time.time() - t0, 1), "host": platform.node(), "rows": rows}
    Path(job["path"]).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(Path(job["path"]), result)
    return {k: v for k, v in result.items() if k != "rows"}


def run_all_trials(cfg: BenchmarkConfig, out: Path, workers: int, ray_address: str | None) -> None:
    jobs = trial_jobs(cfg, out)
    pending = [j for j in jobs if not finished(j)]
    print(f"trials: {len(jobs) - len(pending)} of {len(jobs)} (method, round) jobs already done; "
          f"running {len(pending)} on {'Ray at ' + ray_address if ray_address else f'{workers} local processes'}",
          flush=True)
    with tqdm(total=len(pending), desc="rounds", unit="round") as progress:
        # A fresh process per round: a round's trials must not depend on what its worker ran before.
        for r in run_jobs(run_trial_job, pending, workers, ray_address=ray_address, fresh=True):
            progress.set_postfix_str(f"{r['method']} round {r['round']} in {r['wall_s']:.0f} s")
            progress.update(1)


def load_rows(cfg: BenchmarkConfig, out: Path) -> tuple[dict[str, list[dict]], float]:
    """Every closed-loop method's attempt rows, rounds in order, and the rounds' summed wall seconds."""
    rows: dict[str, list[dict]] = {}
    wall = 0.0
    for job in trial_jobs(cfg, out):
        if not finished(job):
            raise DatasetError(f"{job['path']} is missing: the trials did not finish")
        saved = json.loads(Path(job["path"]).read_text())
        rows.setdefault(job["method"], []).extend(saved["rows"])
        wall += saved["wall_s"]
    return rows, wall


# --- the summaries ------------------------------------------------------------------------------------
def per_category(rows: list[dict], categories: list[str]) -> dict[str, dict]:
    """Success by the true category under the chosen grasp pixel (attempts on background or none: 'none')."""
    out = {}
    for c in [*categories, None]:
        sel = [r for r in rows if r.get("target") == c]
        out[c or "none"] = {"attempts": len(sel), "successes": sum(r["success"] for r in sel)}
    return out


def segmentation(cfg: BenchmarkConfig, out: Path) -> dict[str, dict]:
    """mIoU per trial bin on the test split, parameters, FLOPs and CPU time of every checkpoint (cached)."""
    import torch
    from graspall.evaluate import evaluate
    torch.set_num_threads(cfg.threads)
    ensure_test_split(cfg)
    bins = [tuple(b) for b in trial_config(cfg, cfg.methods[0]).protocol.bins]
    results = {}
    for m in cfg.methods:
        if m.checkpoint in [x.checkpoint for x in cfg.methods[:cfg.methods.index(m)]]:
            continue  # one checkpoint, one evaluation (graspall-centre shares graspall's)
        path = out / "segmentation" / f"{m.name}.json"
        fp = file_digest(m.checkpoint)
        cached = json.loads(path.read_text()) if path.is_file() else {}
        if cached.get("fingerprint") == fp:
            results[m.checkpoint] = cached
            continue
        print(f"segmentation: {m.name} on {cfg.data} ({cfg.split})", flush=True)
        r, _ = evaluate(m.checkpoint, cfg.data, cfg.split, corruptions=False, fps_runs=cfg.speed_runs, bins=bins)
        r["fingerprint"] = fp
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(path, r)
        results[m.checkpoint] = r
    return {m.name: results[m.checkpoint] for m in cfg.methods}


def ensure_test_split(cfg: BenchmarkConfig) -> None:
    """Generate the test split if it is not there: the dataset's test split with its own config (the train
    split is not needed), or with ``test_seed`` the whole test set of that seed. A test folder of another
    seed is refused: it could be the training data."""
    from graspall.dataset import MiggDataset, read_header
    from sim.config import load_sim_config
    from sim.generate import generate
    root = Path(cfg.data)
    own_seed = cfg.test_seed is not None
    if own_seed and (root / "dataset.json").is_file():
        seed = read_header(root).get("seed")
        if seed != cfg.test_seed:
            raise DatasetError(f"{root / 'dataset.json'}: seed {seed}, but the benchmark's test_seed is "
                               f"{cfg.test_seed}; point data at the test set of that seed")
    try:
        have = len(MiggDataset(root, cfg.split).scenes)
    except DatasetError:
        have = 0
    if have and (not own_seed or have >= cfg.test_scenes):
        return
    sim_cfg = load_sim_config(cfg.dataset_config)
    if own_seed:
        sim_cfg.dataset.seed, sim_cfg.dataset.scenes = cfg.test_seed, cfg.test_scenes
    print(f"segmentation: completing {cfg.data} ({cfg.split}) from {cfg.dataset_config}", flush=True)
    generate(sim_cfg, root, workers=max(1, os.cpu_count() or 1), split=None if own_seed else cfg.split)


def summarise_all(cfg: BenchmarkConfig, rows: dict[str, list[dict]], seg: dict[str, dict]) -> dict:
    tcfg = trial_config(cfg, cfg.methods[0])
    categories = list(tcfg.world.scene.categories)
    methods = {}
    for m in cfg.methods:
        entry = {"checkpoint": m.checkpoint, "strategy": m.strategy}
        if m.name in rows:
            s = summarise(rows[m.name], tcfg.protocol.bins, cfg.rounds)
            entry["trials"] = {"attempts": s["attempts"], "success_rate": s["success_rate"], "per_bin": s["per_bin"],
                               "per_category": per_category(rows[m.name], categories),
                               "failure_reasons": s["failure_reasons"],
                               "seconds_per_attempt_median": s["seconds_per_attempt_median"]}
        r = seg[m.name]
        entry["segmentation"] = {"miou_by_luminance": r["miou_by_luminance"], "miou": r["miou"],
                                 "images_by_luminance": r["images_by_luminance"], "images": r["images"],
                                 "scenes": r["scenes"]}
        entry["cost"] = {"parameters": r["parameters"], "gflops": round(r["flops"] / 1e9, 3),
                         "cpu_ms": r["cpu"]["median_ms"], "fps": r["cpu"]["fps"], "threads": r["cpu"]["threads"]}
        methods[m.name] = entry
    bins = tcfg.protocol.bins
    return {"bins": [bin_label(bins, i) for i in range(len(bins))], "categories": categories,
            "seed": cfg.seed, "trials_per_bin": cfg.trials, "rounds": cfg.rounds,
            "segmentation_turns": tcfg.protocol.segmentation_turns, "methods": methods,
            "findings": findings(methods, [bin_label(bins, i) for i in range(len(bins))])}


def findings(methods: dict, bins: list[str]) -> list[str]:
    """Plain statements of where GraspALL (the first method) wins and loses, by how much, against the spread."""
    lines = []
    ours_name = next(iter(methods))
    ours = methods[ours_name]
    others = {n: m for n, m in methods.items() if n != ours_name and m["checkpoint"] != ours["checkpoint"]}
    if "trials" in ours:
        for b in bins:
            o = ours["trials"]["per_bin"][b]
            rivals = {n: m["trials"]["per_bin"][b] for n, m in others.items() if "trials" in m}
            if not rivals or o["success_rate_mean"] is None:
                continue
            best = max(rivals, key=lambda n: rivals[n]["success_rate_mean"] or 0)
            diff = 100 * (o["success_rate_mean"] - rivals[best]["success_rate_mean"])
            spread = 100 * max(o["success_rate_std"], rivals[best]["success_rate_std"])
            verdict = "wins" if diff > 0 else ("ties" if diff == 0 else "loses")
            size = "beyond" if abs(diff) > spread else "within"
            lines.append(f"grasp success, luminance {b}: {ours_name} {verdict} against the best baseline ({best}) by "
                         f"{diff:+.1f} points, {size} the spread over rounds ({spread:.1f})")
    closed = {n: m for n, m in others.items() if "trials" in m}
    if "trials" in ours and closed:
        o = ours["trials"]
        best = max(closed, key=lambda n: closed[n]["trials"]["success_rate"])
        r = closed[best]["trials"]
        p1, n1, p2, n2 = o["success_rate"], o["attempts"], r["success_rate"], r["attempts"]
        half = 196 * np.sqrt(p1 * (1 - p1) / n1 + p2 * (1 - p2) / n2)  # normal approximation, in points
        lines.append(f"grasp success, all bins: {ours_name} {100 * p1:.1f}% against the best baseline ({best}) "
                     f"{100 * p2:.1f}%: {100 * (p1 - p2):+.1f} points, 95% interval of the difference "
                     f"{100 * (p1 - p2) - half:+.1f} to {100 * (p1 - p2) + half:+.1f}")
    for b in bins:
        o = ours["segmentation"]["miou_by_luminance"].get(b)
        rivals = {n: m["segmentation"]["miou_by_luminance"].get(b) for n, m in others.items()}
        rivals = {n: v for n, v in rivals.items() if v is not None}
        if o is None or not rivals:
            continue
        best = max(rivals, key=rivals.get)
        diff = o - rivals[best]
        lines.append(f"segmentation, luminance {b}: {ours_name} {'leads' if diff > 0 else 'trails'} the best other "
                     f"model ({best}) by {diff:+.1f} mIoU")
    return lines


# --- the Markdown report ------------------------------------------------------------------------------
def pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f}"


def markdown(summary: dict, command: str, machine: str, trial_s: float) -> str:
    bins, methods = summary["bins"], summary["methods"]
    closed = {n: m for n, m in methods.items() if "trials" in m}
    L = [f"Command: `{command}` (trial seed {summary['seed']}, {summary['trials_per_bin']} attempts per bin and round, "
         f"{summary['rounds']} rounds; the loop segments each look over {summary['segmentation_turns']} test-time "
         f"turns; {machine}; the trial jobs took {trial_s / 60:.0f} worker-minutes).", "",
         "**Closed-loop grasp success (%)**, mean ± std over rounds; pooled successes / attempts in the last column:", "",
         "| method | strategy | " + " | ".join(bins) + " | all |", "|---" * (len(bins) + 3) + "|"]
    for n, m in closed.items():
        t = m["trials"]
        cells = [f"{pct(t['per_bin'][b]['success_rate_mean'])} ± {pct(t['per_bin'][b]['success_rate_std'])}" for b in bins]
        succ = sum(v["successes"] for v in t["per_bin"].values())
        L.append(f"| {n} | {m['strategy']} | " + " | ".join(cells) + f" | {pct(t['success_rate'])} ({succ}/{t['attempts']}) |")
    cats = summary["categories"] + ["none"]
    L += ["", "**Success by garment category** (the true category under the chosen grasp pixel; *none*: the pixel was "
          "background or the model saw no garment), successes / attempts:", "",
          "| method | " + " | ".join(cats) + " |", "|---" * (len(cats) + 1) + "|"]
    for n, m in closed.items():
        pc = m["trials"]["per_category"]
        L.append(f"| {n} | " + " | ".join(f"{pc[c]['successes']}/{pc[c]['attempts']}" for c in cats) + " |")
    L += ["", "**Why attempts failed** (counts over all rounds):", ""]
    for n, m in closed.items():
        reasons = ", ".join(f"{k} {v}" for k, v in sorted(m["trials"]["failure_reasons"].items(), key=lambda kv: -kv[1]))
        L.append(f"- {n}: {reasons or 'none'}")
    seg_bins = list(next(iter(methods.values()))["segmentation"]["miou_by_luminance"])
    first = next(iter(methods.values()))["segmentation"]
    L += ["", f"**Segmentation mIoU (%)** on the test split ({first['scenes']} scenes, {first['images']} images; "
          "images per bin: " + ", ".join(f"{b} {first['images_by_luminance'][b]}" for b in seg_bins) + "), "
          "one look per frame (the model alone), and the cost of one 256 x 256 RGB-D frame on the CPU:", "",
          "| method | " + " | ".join(seg_bins) + " | all | params | GFLOPs | ms / frame | FPS |", "|---" * (len(seg_bins) + 6) + "|"]
    seen = set()
    for n, m in methods.items():
        if m["checkpoint"] in seen:
            continue
        seen.add(m["checkpoint"])
        s, c = m["segmentation"], m["cost"]
        cells = ["-" if s["miou_by_luminance"][b] is None else f"{s['miou_by_luminance'][b]:.1f}" for b in seg_bins]
        L.append(f"| {n} | " + " | ".join(cells) + f" | {s['miou']:.1f} | {c['parameters']:,} | {c['gflops']:.2f} | "
                 f"{c['cpu_ms']:.1f} | {c['fps']:.0f} |")
    L += ["", "**Where GraspALL wins and where it does not** (computed from the tables above):", ""]
    L += [f"- {line}" for line in summary["findings"]]
    L += ["", "![grasp success against luminance](docs/img/benchmark_success.png) "
          "![mIoU against luminance](docs/img/benchmark_miou.png)", "",
          "![one scene at several luminances: each method's mask and grasp point](docs/img/benchmark_scene.png)"]
    return "\n".join(L) + "\n"


# --- the plots ----------------------------------------------------------------------------------------
def plot_lines(summary: dict, path: Path, what: str) -> None:
    fig, ax = line_plot((5.6, 3.6))
    centres = [np.mean([float(x) for x in b.split("-")]) for b in summary["bins"]]
    for n, m in summary["methods"].items():
        style = {"marker": "o", "linewidth": 2.5 if n == next(iter(summary["methods"])) else 1.2, "label": n}
        if what == "success" and "trials" in m:
            pb = m["trials"]["per_bin"]
            ax.errorbar(centres, [100 * (pb[b]["success_rate_mean"] or 0) for b in summary["bins"]],
                        yerr=[100 * (pb[b]["success_rate_std"] or 0) for b in summary["bins"]], capsize=3, **style)
        elif what == "miou" and m["strategy"] == "depth-optimal":
            v = m["segmentation"]["miou_by_luminance"]
            ax.plot(centres, [v.get(b) if v.get(b) is not None else np.nan for b in summary["bins"]], **style)
    save_plot(fig, ax, path, "luminance of the input (bin centre, mean grey level)",
              "grasp success (%)" if what == "success" else "mIoU (%)",
              "Closed-loop grasp success across lighting" if what == "success" else "Segmentation across lighting",
              legend_size=7, dpi=110)


def scene_figure(cfg: BenchmarkConfig, path: Path) -> list[float]:
    """One trial-world scene (seeded apart from the trials) at several luminances: the input, the truth, and
    each method's mask with its chosen grasp point. Returns the luminances shown."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import torch
    from graspall.evaluate import colour
    from graspall.loop import GraspLoop
    from graspall.segmenter import ModelSegmenter
    from sim.backend import SimRobot
    from sim.trials import TrialWorld, light_for_bin
    from sim.world import SceneSetupError
    torch.set_num_threads(cfg.threads)
    tcfg = trial_config(cfg, cfg.methods[0])
    categories = list(tcfg.world.scene.categories)
    tw = TrialWorld(tcfg)
    try:
        for k in range(20):  # the first scene (of a stream no trial round uses) with two garments to tell apart
            rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 10_000, k]))
            try:
                if len(tw.new_scene(rng).garments) >= 2:
                    break
            except SceneSetupError:
                continue
        robot = SimRobot(tw, rng)
        segmenters = {m.name: ModelSegmenter(m.checkpoint, class_names=categories) for m in cfg.methods}
        rows, shown = [], []
        for target in cfg.figure_luminance:
            setting, _ = light_for_bin(tw, max(0.0, target - 4), target + 4, rng, tries=8)
            robot.set_light(setting)
            obs = robot.observe()
            truth = robot.oracle_mask()
            shown.append(float(obs.rgb.mean()))
            panels = [("input", obs.rgb, None), ("ground truth", colour(truth), None)]
            for m in cfg.methods:
                loop = GraspLoop(robot, segmenters[m.name], categories, replace(tcfg.protocol, strategy=m.strategy))
                mask, g = loop.plan(obs)
                panels.append((m.name, (0.55 * colour(mask) + 0.45 * obs.rgb).astype(np.uint8), g))
            rows.append(panels)
        fig, axes = plt.subplots(len(rows), len(rows[0]), figsize=(1.9 * len(rows[0]), 2.0 * len(rows)), squeeze=False)
        for i, panels in enumerate(rows):
            for j, (title, img, g) in enumerate(panels):
                ax = axes[i, j]
                ax.imshow(img)
                if g is not None:
                    ax.plot([g.u], [g.v], marker="x", color="white", markersize=9, mew=2.5)
                    ax.plot([g.u], [g.v], marker="x", color="red", markersize=7, mew=1.5)
                ax.set_xticks([])
                ax.set_yticks([])
                if i == 0:
                    ax.set_title(title, fontsize=8)
            axes[i, 0].set_ylabel(f"luminance {shown[i]:.0f}", fontsize=8)
        fig.tight_layout()
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=100)
        plt.close(fig)
        return shown
    finally:
        tw.close()


def readme_text(readme: Path) -> str:
    """The README's text, checked to hold the benchmark markers the report goes between (ConfigError if not)."""
    try:
        text = readme.read_text()
    except OSError as exc:
        raise ConfigError(f"--readme {readme}: cannot read it: {exc.strerror or exc}") from None
    if README_START not in text or README_END not in text:
        raise ConfigError(f"{readme}: no '{README_START}' ... '{README_END}' markers to put the report between")
    return text


def update_readme(readme: Path, section: str) -> None:
    """Replace the text between the benchmark markers (the README's results section) with ``section``."""
    text = readme_text(readme)
    head, rest = text.split(README_START, 1)
    _, tail = rest.split(README_END, 1)
    atomic_write_bytes(readme, (head + README_START + "\n" + section + README_END + tail).encode())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.illumination", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/benchmark.yaml")
    ap.add_argument("--out", default="runs/benchmark", help="trial results (resumable), report.md, report.json")
    ap.add_argument("--workers", type=count_arg, default=max(1, os.cpu_count() or 1), help="local processes (default: cores)")
    ap.add_argument("--ray-address", metavar="ADDR", help="run the trials on a Ray cluster ('local' starts one here)")
    ap.add_argument("--json", default="bench/results/illumination.json", help="the JSON report's copy for the README")
    ap.add_argument("--img", default="docs/img", help="where the plots and the scene figure go")
    ap.add_argument("--readme", metavar="README", help="also write the report into this README's benchmark section")
    args = ap.parse_args(argv)
    out, img = Path(args.out), Path(args.img)
    t0 = time.time()
    try:
        # Before the trials: the hour's results, figures and report must all have somewhere to go.
        for folder, option in ((out, "--out"), (img, "--img"), (Path(args.json).parent, "--json")):
            check_writable(folder, option)
        if args.readme:
            readme_text(Path(args.readme))
            check_writable(Path(args.readme).parent, "--readme")
        cfg = load_benchmark(args.config)
        run_all_trials(cfg, out, args.workers, args.ray_address)
        rows, trial_wall = load_rows(cfg, out)
        seg = segmentation(cfg, out)
        summary = summarise_all(cfg, rows, seg)
        summary["figure_luminance"] = scene_figure(cfg, img / "benchmark_scene.png")
    except (ConfigError, DatasetError, ParallelError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    plot_lines(summary, img / "benchmark_success.png", "success")
    plot_lines(summary, img / "benchmark_miou.png", "miou")
    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    command = f"python -m bench.illumination --config {args.config}"
    md = markdown(summary, command, machine, trial_wall)
    summary.update(config=to_dict(cfg), trial_job_seconds=round(trial_wall, 1), wall_s=round(time.time() - t0, 1))
    atomic_write_json(out / "report.json", summary)
    atomic_write_bytes(out / "report.md", md.encode())
    from bench.report import report
    report(summary, args.json)
    print(md)
    if args.readme:
        update_readme(Path(args.readme), md)
    print(f"wrote {out}/report.md, report.json, {args.json} and the figures in {img}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
