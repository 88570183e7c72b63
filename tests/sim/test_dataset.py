"""The dataset on disk: layout and reader, split by scene, atomic writes, resume, and refusing mixed configs."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from graspall.config import to_dict
from graspall.dataset import DatasetError, MiggDataset, complete_scenes, split_of, write_scene
from sim.generate import generate
from tests.conftest import tiny_config

REPO = Path(__file__).resolve().parents[2]


def _cfg(scenes: int, seed: int = 0):
    cfg = tiny_config()
    cfg.camera.size = 64
    cfg.dataset.scenes = scenes
    cfg.dataset.seed = seed
    cfg.dataset.test_fraction = 0.4
    return cfg


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds")
    summary = generate(_cfg(5), out, workers=1, quiet=True)
    return out, summary


def test_layout_and_reader(small_dataset):
    out, summary = small_dataset
    assert summary["generated"] == 5 and summary["images_total"] == 20
    data = MiggDataset(out, "all")
    assert len(data.scenes) == 5 and len(data) == 20 and data.num_classes == 10
    s = data[3]
    assert s.rgb.shape == (64, 64, 3) and s.rgb.dtype == np.uint8
    assert s.depth.dtype == np.float32 and s.depth.shape == (64, 64) and s.depth.max() < 4.0
    assert s.semantic.dtype == np.uint8 and s.semantic.max() <= 9
    g = data.group(0)
    assert g.brightest == 0 and len(g.rgb) == 4
    meta = g.meta
    assert {"seed", "scene_type", "garments", "camera", "images", "split"} <= set(meta)
    assert all({"luminance", "light", "gain"} <= set(im) for im in meta["images"])
    assert [gm["category_id"] for gm in meta["garments"]] == [
        data.categories.index(gm["category"]) + 1 for gm in meta["garments"]]
    ids_in_mask = set(np.unique(g.semantic)) - {0}
    assert ids_in_mask <= {gm["category_id"] for gm in meta["garments"]}
    # The stored luminance is the image's own.
    from graspall.imaging import luminance
    assert abs(luminance(g.rgb[2]) - meta["images"][2]["luminance"]) < 1e-3


def test_split_has_no_shared_scene(small_dataset):
    out, _ = small_dataset
    train, test = MiggDataset(out, "train"), MiggDataset(out, "test")
    train_ids = {m["index"] for m in train.scenes}
    test_ids = {m["index"] for m in test.scenes}
    assert not train_ids & test_ids
    assert train_ids | test_ids == set(range(5))


def test_split_is_reproducible_and_stable_under_extension():
    first = [split_of(0, i, 0.15) for i in range(200)]
    assert first == [split_of(0, i, 0.15) for i in range(200)]
    assert 0.05 < first.count("test") / 200 < 0.3
    assert [split_of(1, i, 0.15) for i in range(200)] != first  # the seed matters


def test_every_kth_scene_keeps_the_first_and_a_bad_stride_is_refused(small_dataset):
    out, _ = small_dataset
    every = MiggDataset(out, "all").scenes
    assert [m["index"] for m in MiggDataset(out, "all", every=2).scenes] == [m["index"] for m in every[::2]]
    assert len(MiggDataset(out, "all", every=2)) == sum(len(m["images"]) for m in every[::2])
    for bad in (0, -1, 1.5, True):
        with pytest.raises(DatasetError, match="every: expected a whole number >= 1"):
            MiggDataset(out, "all", every=bad)


def test_unknown_split_and_missing_folder(tmp_path, small_dataset):
    with pytest.raises(DatasetError, match="unknown split 'val'"):
        MiggDataset(small_dataset[0], "val")
    with pytest.raises(DatasetError, match="not a dataset folder"):
        MiggDataset(tmp_path)


def test_rerun_generates_nothing_twice(small_dataset):
    out, _ = small_dataset
    again = generate(_cfg(5), out, workers=1, quiet=True)
    assert again["generated"] == 0 and again["already_complete"] == 5


def test_refuses_a_different_config_unless_asked(tmp_path):
    out = tmp_path / "ds"
    generate(_cfg(1), out, workers=1, quiet=True)
    other = _cfg(2)
    other.lighting.levels = 3
    with pytest.raises(DatasetError, match=r"different config.*levels: 4 -> 3"):
        generate(other, out, workers=1, quiet=True)
    assert complete_scenes(out) == [0]
    mixed = generate(other, out, workers=1, allow_mixed=True, quiet=True)
    assert mixed["generated"] == 1
    header = json.loads((out / "dataset.json").read_text())
    assert len(header["configs"]) == 2
    metas = MiggDataset(out).scenes
    assert metas[0]["config"] != metas[1]["config"] and len(metas[1]["images"]) == 3


def test_scene_write_is_all_or_nothing(tmp_path):
    (tmp_path / "scenes").mkdir()
    good = np.zeros((8, 8, 3), np.uint8)
    bad_depth = np.full((8, 8), 1e6, np.float32)  # beyond uint16 millimetres: refused, not clipped
    with pytest.raises(ValueError, match="exceeds the uint16"):
        write_scene(tmp_path, 0, [good], bad_depth, np.zeros((8, 8), np.uint8), np.zeros((8, 8), np.uint8), {})
    assert list((tmp_path / "scenes").iterdir()) == []


def test_interrupted_generation_resumes_with_nothing_lost(tmp_path):
    cfg = _cfg(4, seed=3)
    cfg_path = tmp_path / "cfg.yaml"
    cfg_path.write_text(yaml.safe_dump(to_dict(cfg)))
    out = tmp_path / "ds"
    cmd = [sys.executable, "-m", "sim.generate", "--config", str(cfg_path), "--out", str(out), "--workers", "1"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(complete_scenes(out)) < 1:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # as hard as a power cut for the process: no cleanup runs
    proc.wait()
    done_before = complete_scenes(out)
    assert 1 <= len(done_before) < 4, "the run should be interrupted part-way"
    assert not (out / "manifest.json").exists() or len(MiggDataset(out).scenes) < 4

    resumed = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert complete_scenes(out) == [0, 1, 2, 3]
    assert not list((out / "scenes").glob(".tmp-*")), "half-written scene folders left behind"
    data = MiggDataset(out)
    assert sorted(m["index"] for m in data.scenes) == [0, 1, 2, 3]  # nothing duplicated
    for m in data.scenes:
        for name in [im["file"] for im in m["images"]] + ["depth.png", "semantic.png", "instance.png"]:
            assert (out / "scenes" / f"{m['index']:06d}" / name).stat().st_size > 0

    # Each scene's content depends only on (seed, index): the resumed dataset equals a clean run byte for byte.
    clean = tmp_path / "clean"
    generate(cfg, clean, workers=1, quiet=True)
    assert _scene_bytes(out) == _scene_bytes(clean)


def test_stats_and_preview(small_dataset, tmp_path):
    from sim.preview import write_contact_sheet
    from sim.stats import dataset_stats
    import cv2
    out, _ = small_dataset
    stats = dataset_stats(out)
    assert stats["scenes"] == 5 and stats["images"] == 20 and sum(stats["luminance"]["images_per_bin"]) == 20
    assert stats["monotonic_groups"] == 5
    sheet = write_contact_sheet(out, tmp_path / "sheet.png", scene=2, tile=64)
    img = cv2.imread(str(sheet))
    assert img.shape == (128, 64 * 5, 3)  # 4 illuminations on top; depth, masks, overlay, legend below
    with pytest.raises(DatasetError, match="scene 99 is not in"):
        write_contact_sheet(out, tmp_path / "x.png", scene=99)


def test_a_scene_that_will_not_settle_falls_back_to_a_fresh_stream(tmp_path, monkeypatch):
    import sim.world
    from sim import generate as gen
    real = sim.world.World.build_scene
    calls = []

    def flaky(self, rng, *a, **k):
        calls.append(1)
        if len(calls) == 1:
            raise sim.world.SceneSetupError("cloth blew up")
        return real(self, rng, *a, **k)

    monkeypatch.setattr(sim.world.World, "build_scene", flaky)
    cfg, out = _cfg(1), tmp_path / "ds"
    gen._init_worker(cfg, out, gen.prepare_folder(out, cfg, False), None)  # a worker's run, in this process
    gen.generate_run([0])
    assert json.loads((out / "scenes" / "000000" / "meta.json").read_text())["settle"]["round"] == 1
    assert len(calls) == 2


def test_a_second_generator_on_the_same_folder_is_refused(tmp_path):
    import fcntl
    out = tmp_path / "ds"
    generate(_cfg(1), out, workers=1, quiet=True)
    with open(out / ".lock", "a+") as held:
        fcntl.flock(held, fcntl.LOCK_EX)  # as a running generator holds it
        with pytest.raises(DatasetError, match="another generator is writing"):
            generate(_cfg(2), out, workers=1, quiet=True)
    assert complete_scenes(out) == [0]


def _scene_bytes(out: Path) -> dict[str, bytes]:
    files = {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.glob("scenes/*/*"))}
    assert files, f"no scene files under {out}"
    return files


def test_one_split_first_then_the_rest_and_on_ray_give_the_same_dataset(small_dataset, tmp_path):
    """The benchmark generates only the test split it scores on; a later full run completes the same dataset,
    and the same scenes come out of Ray actors as out of this process."""
    full, _ = small_dataset
    part = tmp_path / "part"
    first = generate(_cfg(5), part, workers=1, quiet=True, split="test")
    want = [i for i in range(5) if split_of(0, i, 0.4) == "test"]
    assert sorted(complete_scenes(part)) == want and first["generated"] == len(want)
    rest = generate(_cfg(5), part, workers=1, quiet=True, ray_address="local")
    assert rest["generated"] == 5 - len(want) and rest["already_complete"] == len(want)
    assert _scene_bytes(part) == _scene_bytes(full)
