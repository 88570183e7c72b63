"""Generate a multi-illumination garment dataset: ``python -m sim.generate --config ... --out DIR``.

Each scene index gets its own random stream (from the dataset seed and the index), and
scenes are made in fixed runs, each in a fresh process (``SCENES_PER_PROCESS``), so a
scene's files are the same byte for byte whatever the number of workers, the order
scenes finish in, a split made first or an interruption; a resumed run writes exactly
the scenes that are missing.
"""
from __future__ import annotations

import argparse
import contextlib
import fcntl
import hashlib
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import yaml
from tqdm import tqdm

from graspall.config import ConfigError, config_differences, seed_arg, to_dict
from graspall.parallel import ParallelError, run_jobs
from graspall.dataset import (FORMAT_VERSION, DatasetError, atomic_write_bytes, atomic_write_json, check_writable,
                              complete_scenes, read_header, remove_stale_temporaries, split_of, write_manifest,
                              write_scene)
from sim.config import SimConfig, cell_config, load_sim_config, validate

# Keys that may differ between runs into the same folder without changing what a scene is.
_NOT_FINGERPRINTED = {("dataset", "scenes")}


def config_record(cfg: SimConfig) -> dict:
    """Everything that decides a scene, as saved beside the dataset: the config, and the cell it names resolved
    (rail, arm, pick area, tubs), so a later change to the trial config is a different dataset."""
    data = to_dict(cfg)
    if cfg.dataset.cell:
        cell = to_dict(cell_config(cfg))
        data["cell_resolved"] = {k: cell[k] for k in ("rail", "arm", "pick_area", "baskets")}
    return data


def config_fingerprint(cfg: SimConfig) -> str:
    """A short hash of everything that decides the content of a scene."""
    data = config_record(cfg)
    for section, key in _NOT_FINGERPRINTED:
        data[section].pop(key, None)
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:12]


def prepare_folder(out: Path, cfg: SimConfig, allow_mixed: bool) -> str:
    """Create or check the dataset folder; returns the config fingerprint. No scene work happens here."""
    fp = config_fingerprint(cfg)
    try:
        check_writable(out)
    except OSError as exc:
        raise DatasetError(f"output folder {out} is not writable: {exc}") from None
    config_text = yaml.safe_dump(config_record(cfg), sort_keys=False).encode()
    if (out / "dataset.json").exists():
        header = read_header(out)
        if fp not in header["configs"]:
            if not allow_mixed:
                old = yaml.safe_load((out / "configs" / f"{header['configs'][-1]}.yaml").read_text())
                diff = "; ".join([f"{k}: {va!r} -> {vb!r}" for k, va, vb in config_differences(old, config_record(cfg))
                                  if tuple(k.rsplit(".", 1)) not in _NOT_FINGERPRINTED][:6])
                raise DatasetError(f"{out} was made with a different config ({diff}); use another --out, "
                                   "or pass --allow-mixed-configs to add scenes made with this one")
            if list(cfg.scene.categories) != header["categories"]:
                raise DatasetError(f"{out}: scene.categories {cfg.scene.categories} differ from the dataset's "
                                   f"{header['categories']}; mask ids would disagree, so they cannot be mixed")
            header["configs"].append(fp)
            (out / "configs").mkdir(exist_ok=True)
            atomic_write_bytes(out / "configs" / f"{fp}.yaml", config_text)
            atomic_write_json(out / "dataset.json", header)
        return fp
    (out / "configs").mkdir(exist_ok=True)
    (out / "scenes").mkdir(exist_ok=True)
    atomic_write_bytes(out / "configs" / f"{fp}.yaml", config_text)
    atomic_write_json(out / "dataset.json", {"format": FORMAT_VERSION, "categories": list(cfg.scene.categories),
                                             "configs": [fp], "seed": cfg.dataset.seed})
    return fp


SCENE_ROUNDS = 3  # fresh random streams tried for one scene index before the run gives up


def scene_rng(seed: int, index: int, round_: int = 0) -> np.random.Generator:
    """The random stream of scene ``index``; a later ``round_`` when the earlier one's garments would not settle."""
    return np.random.default_rng(np.random.SeedSequence([seed, index] + ([round_] if round_ else [])))


# PyBullet keeps state across clients in one process: a scene's cloth settles differently after other scenes
# were settled in the same process (scene 2 of seed 1 differs made alone or after scenes 0 and 1; a new client
# per scene does not help; rendering and writing earlier scenes do not matter). So the scenes are cut into fixed
# runs of this many consecutive indices, and each run is made in a fresh process from its first scene on.
SCENES_PER_PROCESS = 8


def scene_runs(pending: list[int]) -> list[list[int]]:
    """The pending scene indices grouped by their run (index // SCENES_PER_PROCESS), in order."""
    runs: dict[int, list[int]] = {}
    for i in sorted(pending):
        runs.setdefault(i // SCENES_PER_PROCESS, []).append(i)
    return [runs[k] for k in sorted(runs)]


# --- worker side: one World per process, for one run of scenes --------------------------------------
_WORLD = None
_JOB: dict = {}


def _init_worker(cfg: SimConfig, out: Path, fingerprint: str, parent_pid: int | None) -> None:
    global _WORLD
    # pybullet loads in the worker, not in the parent
    if cfg.dataset.cell:
        from sim.trials import TrialWorld
        _WORLD = TrialWorld(cell_config(cfg))
    else:
        from sim.world import World
        _WORLD = World(cfg)
    _JOB.update(cfg=cfg, out=out, fingerprint=fingerprint, parent_pid=parent_pid)


def generate_run(wanted: list[int]) -> list[dict]:
    """Make one run's ``wanted`` scenes in this (fresh) process; returns their timing summaries.

    The run's earlier scenes that are not wanted (already on disk, or of the other split) are settled
    again but not rendered or written: that brings PyBullet's process state to where an uninterrupted
    run has it, so every wanted scene comes out as it would in one pass.
    """
    global _WORLD
    start = wanted[0] - wanted[0] % SCENES_PER_PROCESS
    if wanted[-1] >= start + SCENES_PER_PROCESS:
        raise ValueError(f"scenes {wanted} span more than one run of {SCENES_PER_PROCESS}")
    results = []
    try:
        for i in range(start, wanted[-1] + 1):
            if i in wanted:
                results.append(generate_scene(i))
            else:
                _settle(i)
        return results
    finally:
        _WORLD.close()
        _WORLD = None


def _settle(index: int):
    """Build and settle scene ``index`` (falling back to later random streams as the run does); its state,
    random stream and round."""
    from sim.world import SceneSetupError
    cfg: SimConfig = _JOB["cfg"]
    for round_ in range(SCENE_ROUNDS):
        # Deterministic fallback: a resumed run walks the same rounds and gets the same scene.
        rng = scene_rng(cfg.dataset.seed, index, round_)
        try:
            state = _WORLD.new_scene(rng) if cfg.dataset.cell else _WORLD.build_scene(rng)
            return state, rng, round_
        except SceneSetupError as exc:
            failure = exc
    raise SceneSetupError(f"scene {index}: {failure}") from None


def generate_scene(index: int) -> dict:
    """Build, settle, render and write scene ``index``; returns its timing summary."""
    if _JOB["parent_pid"] is not None and os.getppid() != _JOB["parent_pid"]:
        os._exit(1)  # the run that owned this worker is gone (killed): writing on would race its successor
    cfg: SimConfig = _JOB["cfg"]
    t0 = time.perf_counter()
    state, rng, round_ = _settle(index)
    t1 = time.perf_counter()
    cap = (_WORLD.world if cfg.dataset.cell else _WORLD).capture(state, rng)
    t2 = time.perf_counter()
    meta = {
        "index": index, "seed": cfg.dataset.seed, "config": _JOB["fingerprint"],
        "split": split_of(cfg.dataset.seed, index, cfg.dataset.test_fraction),
        "scene_type": state.layout.scene_type, "layout": state.layout.metadata,
        "garments": [{"instance_id": g.instance_id, "category_id": g.category_id, **g.sample.metadata(),
                      "visible_px": int((cap.instance == g.instance_id).sum())} for g in state.garments],
        "camera": state.camera.metadata(),
        "images": [{"file": f"rgb_{k:02d}.png", "luminance": round(cap.luminance[k], 3), "gain": round(cap.gain[k], 4),
                    "light": cap.settings[k].metadata()} for k in range(len(cap.rgb))],
        "settle": {"simulated_s": round(state.settle_s, 3), "layouts_tried": state.attempts, "round": round_},
    }
    write_scene(_JOB["out"], index, cap.rgb, cap.depth, cap.semantic, cap.instance, meta)
    t3 = time.perf_counter()
    return {"index": index, "settle_s": state.settle_wall_s, "build_s": t1 - t0 - state.settle_wall_s,
            "render_s": t2 - t1, "write_s": t3 - t2, "images": len(cap.rgb)}


def generate(cfg: SimConfig, out: Path, workers: int = 1, allow_mixed: bool = False, quiet: bool = False,
             ray_address: str | None = None, split: str | None = None) -> dict:
    """Generate every missing scene of ``cfg`` (or only those of ``split``) into ``out``; returns a run summary.

    ``workers`` local processes, or Ray actors on the cluster at ``ray_address`` (``graspall.parallel``).
    """
    validate(cfg)
    if split not in (None, "train", "test"):
        raise ConfigError(f"split: expected 'train', 'test' or none, got {split!r}")
    out = Path(out)
    fp = prepare_folder(out, cfg, allow_mixed)
    with _exclusive(out):
        return _generate_locked(cfg, out, fp, workers, quiet, ray_address, split)


@contextlib.contextmanager
def _exclusive(out: Path):
    """Hold the folder's lock for the whole run: two generators in one folder would race."""
    lock = open(out / ".lock", "a+")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        lock.close()
        raise DatasetError(f"another generator is writing to {out}; wait for it to finish or stop it") from None
    try:
        yield
    finally:
        fcntl.flock(lock, fcntl.LOCK_UN)
        lock.close()


def _generate_locked(cfg: SimConfig, out: Path, fp: str, workers: int, quiet: bool, ray_address: str | None,
                     split: str | None) -> dict:
    stale = remove_stale_temporaries(out)
    done = set(complete_scenes(out))
    pending = [i for i in range(cfg.dataset.scenes) if i not in done
               and (split is None or split_of(cfg.dataset.seed, i, cfg.dataset.test_fraction) == split)]
    t0 = time.perf_counter()
    progress = tqdm(total=len(pending), desc="scenes", unit="scene", disable=quiet)
    # A local worker exits if the run that spawned it dies; a Ray task's parent is Ray's, not ours.
    owner = None if ray_address is not None else os.getpid()
    results = []
    try:
        for run in run_jobs(generate_run, scene_runs(pending), workers, _init_worker, (cfg, out, fp, owner),
                            ray_address, fresh=True):
            results.extend(run)
            progress.update(len(run))
    finally:
        progress.close()
    wall = time.perf_counter() - t0
    manifest = write_manifest(out)
    return {"generated": len(results), "already_complete": len(done), "stale_removed": stale,
            "wall_s": wall, "scenes_total": len(manifest["scenes"]), "images_total": manifest["images"],
            "split": manifest["counts"], "timings": results}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.generate", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/dataset.yaml", help="YAML config (default: %(default)s)")
    ap.add_argument("--out", required=True, help="dataset folder to create or resume")
    ap.add_argument("--scenes", type=int, help="override dataset.scenes")
    ap.add_argument("--seed", type=seed_arg, help="override dataset.seed")
    ap.add_argument("--workers", type=int, default=max(1, (os.cpu_count() or 1)), help="processes (default: cores)")
    ap.add_argument("--ray-address", metavar="ADDR",
                    help="generate on a Ray cluster ('local' starts one here; needs the ray extra and a shared --out)")
    ap.add_argument("--split", choices=("train", "test"), help="generate only this split's scenes (the rest later resumes)")
    ap.add_argument("--allow-mixed-configs", action="store_true",
                    help="add scenes made with this config to a folder made with another")
    ap.add_argument("--preview", metavar="PNG", help="also write a contact sheet of the first scene")
    args = ap.parse_args(argv)
    try:
        cfg = load_sim_config(args.config)
        if args.scenes is not None:
            cfg.dataset.scenes = args.scenes
        if args.seed is not None:
            cfg.dataset.seed = args.seed
        validate(cfg)
        if args.workers < 1:
            raise ConfigError(f"--workers must be a positive count, got {args.workers}")
        summary = generate(cfg, Path(args.out), args.workers, args.allow_mixed_configs,
                           ray_address=args.ray_address, split=args.split)
    except (ConfigError, DatasetError, ParallelError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{summary['generated']} scenes generated ({summary['already_complete']} already complete) in "
          f"{summary['wall_s']:.1f} s; dataset now {summary['scenes_total']} scenes, {summary['images_total']} images, "
          f"split {summary['split']}")
    if args.preview:
        from sim.preview import write_contact_sheet
        path = write_contact_sheet(Path(args.out), Path(args.preview))
        print(f"preview: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
