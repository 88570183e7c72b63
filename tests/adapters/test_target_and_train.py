"""Target folders refuse bad files by name; the three-stage adaptation runs, reports and resumes exactly."""
from __future__ import annotations

import csv
import json

import cv2
import numpy as np
import pytest
import torch
import yaml

from adapters.config import AdaptConfig, AdaptTrainConfig
from adapters.export import export
from adapters.target import TargetFolderError, TargetFrame, read_folder, to_arrays, with_enhanced_depth
from adapters.train import Adaptation, main as adapt_main
from graspall.data import load_groups
from graspall.model import load_model, read_checkpoint
from graspall.model.config import ExperimentConfig, ModelConfig, TrainConfig
from graspall.train import train
from sim.generate import generate
from tests.conftest import tiny_real_like_config


@pytest.fixture(scope="module")
def source_arrays(tiny_dataset):
    return load_groups(tiny_dataset, "train", 32, 0.1, (50, 150), progress=False)


@pytest.fixture(scope="module")
def source_model(source_arrays, tmp_path_factory):
    m = ModelConfig(input_size=32, width=4, heads=2, library_size=2)
    cfg = ExperimentConfig(model=m, train=TrainConfig(steps=8, batch_size=8, lr=3e-3, checkpoint_every=8, threads=1))
    return train(cfg, source_arrays, tmp_path_factory.mktemp("src_run"), progress=False)


@pytest.fixture(scope="module")
def real_like(tmp_path_factory):
    """The real-like domain, generated and exported: (unlabelled target folder, labelled evaluation folder)."""
    root = tmp_path_factory.mktemp("real_like")
    # In worker processes: generating in this one leaves PyBullet state that shifts a later in-process
    # run_sim by a hundredth of a grey level (tests/real/test_run_real.py compares it bit for bit).
    generate(tiny_real_like_config(), root / "data", workers=2, quiet=True)
    n_target = export(root / "data", "train", root / "target", labels=False, progress=False)
    n_eval = export(root / "data", "test", root / "eval", labels=True, progress=False)
    assert n_target > 0 and n_eval > 0
    return root / "target", root / "eval"


def tiny_adapt(steps: int = 3) -> AdaptConfig:
    cfg = AdaptConfig(train=AdaptTrainConfig(batch_size=4, target_batch_size=4, checkpoint_every=2, log_every=2,
                                             threads=1))
    for stage in (cfg.stages.synthetic, cfg.stages.mixed, cfg.stages.real):
        stage.steps = steps
    return cfg.validate()


def _write(path, image) -> None:
    assert cv2.imwrite(str(path), image)


def test_a_target_folder_refuses_each_bad_file_by_name(tmp_path):
    with pytest.raises(TargetFolderError, match="does not exist"):
        read_folder(tmp_path / "nowhere")
    (tmp_path / "a_depth.png").write_bytes(b"")
    with pytest.raises(TargetFolderError, match="no RGB images"):
        read_folder(tmp_path)
    rgb, depth = np.full((20, 30, 3), 90, np.uint8), np.full((20, 30), 1500, np.uint16)
    _write(tmp_path / "a_rgb.png", rgb)
    with pytest.raises(TargetFolderError, match="a_depth.png.*unreadable"):
        read_folder(tmp_path)
    _write(tmp_path / "a_depth.png", depth[:10])
    with pytest.raises(TargetFolderError, match="a_depth.png: depth is 30 x 10, its RGB image is 30 x 20"):
        read_folder(tmp_path)
    _write(tmp_path / "a_depth.png", depth.astype(np.uint8))
    with pytest.raises(TargetFolderError, match="16-bit"):
        read_folder(tmp_path)
    _write(tmp_path / "a_depth.png", depth)
    assert len(read_folder(tmp_path)) == 1
    _write(tmp_path / "b.png", rgb[..., 0])  # a grey image among colour ones
    with pytest.raises(TargetFolderError, match="b.png: expected 3 colour channels, got 1"):
        read_folder(tmp_path)
    _write(tmp_path / "b.png", rgb)
    with pytest.raises(TargetFolderError, match="b_depth.png is missing"):
        read_folder(tmp_path)
    (tmp_path / "b.png").write_bytes(b"not a png")
    with pytest.raises(TargetFolderError, match="b.png: unreadable"):
        read_folder(tmp_path)
    (tmp_path / "b.png").unlink()
    with pytest.raises(TargetFolderError, match="a_label.png"):
        read_folder(tmp_path, classes=3)
    _write(tmp_path / "a_label.png", np.full((20, 30), 7, np.uint8))
    with pytest.raises(TargetFolderError, match=r"class ids \[7\] outside 0-2"):
        read_folder(tmp_path, classes=3)


def test_the_exported_real_like_domain_reads_back_as_a_target_folder(real_like):
    target, evaluation = real_like
    frames = read_folder(target)
    assert all(f.depth.dtype == np.float32 and f.label is None for f in frames)
    labelled = read_folder(evaluation, classes=10)
    assert all(f.label is not None for f in labelled)
    assert not {f.name for f in frames} & {f.name for f in labelled}
    before = sorted(p.name for p in target.iterdir())
    export(target.parent / "data", "train", target, labels=False, progress=False)  # a rerun adds nothing
    assert sorted(p.name for p in target.iterdir()) == before


def test_a_tiny_three_stage_run_completes_and_reports_every_stage(tiny_dataset, source_model, real_like, tmp_path):
    target, evaluation = real_like
    config = tmp_path / "adapt.yaml"
    config.write_text(yaml.safe_dump({"stages": {"synthetic": {"steps": 3}, "mixed": {"steps": 3}, "real": {"steps": 3}},
                                      "train": {"batch_size": 4, "target_batch_size": 4, "log_every": 1, "threads": 1}}))
    out = tmp_path / "run"
    code = adapt_main(["--config", str(config), "--source", str(tiny_dataset), "--target", str(target),
                       "--target-labels", str(evaluation), "--init", str(source_model), "--out", str(out), "--quiet"])
    assert code == 0
    report = json.loads((out / "report.json").read_text())
    assert list(report) == ["source_only", "depth", "synthetic", "mixed", "real"]  # depth: TSD-En, on by default
    assert all(0 <= r["miou"] <= 100 and "0-30" in r["miou_by_luminance"] for r in report.values())
    rows = list(csv.DictReader((out / "log.csv").open()))
    assert [r["stage"] for r in rows] == ["synthetic"] * 3 + ["mixed"] * 3 + ["real"] * 3
    assert all(r["entropy"] == "" for r in rows[:3]) and all(r["entropy"] for r in rows[3:])
    assert all(r["pseudo"] for r in rows[6:]) and all(r["pseudo"] == "" for r in rows[:6])
    labels = np.load(out / "pseudo_labels.npz")
    assert set(np.unique(labels["labels"])) <= set(range(10)) | {255}
    model, adapted_exp, payload = load_model(out / "model.pt")
    assert payload["adapted"]["stage"] == "real" and payload["step"] == 9
    assert adapted_exp.train.depth_enhance  # whoever loads the adapted model reads depth through TSD-En
    # Evaluation frames that are also adaptation frames are refused: labels must stay held out.
    code = adapt_main(["--config", str(config), "--source", str(tiny_dataset), "--target", str(evaluation),
                       "--target-labels", str(evaluation), "--init", str(source_model), "--out", str(tmp_path / "x"),
                       "--quiet"])
    assert code == 2


def test_an_interrupted_adaptation_resumes_to_the_same_weights(source_arrays, source_model, real_like, tmp_path):
    target_frames = read_folder(real_like[0])
    _, exp, _ = load_model(source_model)
    target = to_arrays(target_frames, exp.model.input_size, exp.model.depth_scale_m, False)

    def run(out, stop_after=None):
        return Adaptation(tiny_adapt(), source_model, source_arrays, target, None, out, {"run": "test"},
                          progress=False).run(stop_after)

    straight = read_checkpoint(run(tmp_path / "a"))
    assert run(tmp_path / "b", stop_after=4) is None  # stops inside stage 'mixed'
    assert run(tmp_path / "b", stop_after=3) is None  # and again inside 'real', after its pseudo-labels
    resumed = read_checkpoint(run(tmp_path / "b"))
    for key, value in straight["model"].items():
        assert torch.allclose(value.float(), resumed["model"][key].float(), atol=1e-6), key


def test_depth_holes_are_filled_once_per_distinct_depth_frame(monkeypatch):
    import adapters.target as target_module
    depth = np.full((32, 32), 1.2, np.float32)
    holed = depth.copy()
    holed[10:14, 10:14] = 0.0  # a hole inside a flat surface
    rgb = np.zeros((32, 32, 3), np.uint8)
    frames = [TargetFrame(f"f{i}", rgb, holed if i < 3 else depth, None, 0.0) for i in range(5)]
    calls = []
    real = target_module.enhance_depth
    monkeypatch.setattr(target_module, "enhance_depth", lambda d: calls.append(1) or real(d))
    out = with_enhanced_depth(frames)
    assert len(calls) == 2  # one holed and one whole depth frame, however many illuminations share them
    assert (out[0].depth > 0).all() and np.allclose(out[0].depth[10:14, 10:14], 1.2, atol=1e-3)
    assert (frames[0].depth == 0).any()  # the caller's frames are left as they were
