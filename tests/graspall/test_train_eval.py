"""Training lowers the loss, resumes exactly, refuses a mismatched run; evaluation scores known predictions right."""
from __future__ import annotations

import csv

import numpy as np
import pytest
import torch

from graspall.config import ConfigError
from graspall.data import load_groups
from graspall.evaluate import confusion, evaluate, iou_per_class, markdown, miou
from graspall.hal import Observation
from graspall.model import CheckpointError, load_model, read_checkpoint
from graspall.model.config import ExperimentConfig, ModelConfig, TrainConfig
from graspall.segmenter import ModelSegmenter
from graspall.train import train
from tests.conftest import small_experiment


def test_loading_keeps_groups_brightest_first_with_edges(arrays):
    assert arrays.rgb.shape[1:] == (4, 32, 32, 3) and arrays.depth.shape[1:] == (2, 32, 32)
    assert np.all(np.diff(arrays.luminance, axis=1) <= 0)
    assert arrays.canny.max() == 1 and set(np.unique(arrays.semantic)) >= {0}


def test_crops_and_turns_keep_images_and_labels_together(tiny_dataset):
    g = load_groups(tiny_dataset, "train", 32, 0.1, (50, 150), progress=False, keep_frames=True)
    # The whole frame as a crop is the whole-frame array: one path from frame to network input.
    frames, depth, sem = g.frames.crop(1, (2, 0), (0, 0, 64))
    assert np.array_equal(frames[0][0], g.rgb[1, 2]) and np.array_equal(depth, g.depth[1])
    assert np.array_equal(sem, g.semantic[1])
    # Paint each scene's garments a colour no background has, then check every augmented sample
    # still has its labels under that colour.
    for s in range(len(g)):
        garment = g.frames.semantic[s] > 0
        g.frames.rgb[s][:, garment] = (255, 0, 255)
        g.frames.rgb[s][:, ~garment] = (0, 255, 0)
    b = g.batch(np.random.default_rng(0), 24, flip=True, transpose=True, crop_min=0.4)
    assert b["rgb"].shape == (24, 3, 32, 32) and b["depth"].shape == (24, 2, 32, 32)
    magenta = (b["rgb"][:, 0] > 0.9) & (b["rgb"][:, 1] < 0.1)
    agree = (magenta == (b["semantic"] > 0)).float().mean()
    assert agree > 0.97, agree  # (resampling blurs the borders a little)
    assert b["semantic"].gt(0).any()
    plain = load_groups(tiny_dataset, "train", 32, 0.1, (50, 150), progress=False)
    with pytest.raises(ValueError, match="keep_frames"):
        plain.batch(np.random.default_rng(0), 4, flip=False, crop_min=0.5)
    with pytest.raises(ConfigError, match="crop_min"):
        ExperimentConfig(train=TrainConfig(crop_min=0.05)).validate()


def test_patches_cut_every_array_of_a_sample_at_one_place_and_scale(tiny_dataset):
    g = load_groups(tiny_dataset, "train", 32, 0.1, (50, 150), progress=False)
    for s in range(len(g)):  # a label-coded image: the red channel is the class, green the row, blue the column
        g.rgb[s][..., 0] = g.semantic[s] * 20
        g.rgb[s][..., 1], g.rgb[s][..., 2] = np.mgrid[0:32, 0:32] * 8
        g.depth[s][0] = np.mgrid[0:32, 0:32][0]
    b = g.batch(np.random.default_rng(3), 12, flip=False, patch=16)
    assert b["rgb"].shape == (12, 3, 16, 16) and b["depth"].shape == (12, 2, 16, 16)
    assert b["semantic"].shape == (12, 16, 16) and b["canny_max"].shape == (12, 1, 16, 16)
    rows = torch.round(b["rgb"][:, 1] * 255 / 8)
    cols = torch.round(b["rgb"][:, 2] * 255 / 8)
    assert torch.all(rows[:, 1:] - rows[:, :-1] == 1) and torch.all(cols[:, :, 1:] - cols[:, :, :-1] == 1)  # unscaled
    assert torch.equal(torch.round(b["rgb"][:, 0] * 255 / 20).long(), b["semantic"])  # labels cut with the image
    assert torch.equal(b["depth"][:, 0], rows)  # and the depth too
    assert len({int(r) for r in rows[:, 0, 0]}) > 1  # windows at different places
    with pytest.raises(ValueError, match="train.patch"):
        g.batch(np.random.default_rng(0), 2, flip=False, patch=48)
    with pytest.raises(ConfigError, match="train.patch"):
        ExperimentConfig(model=ModelConfig(input_size=128), train=TrainConfig(patch=200)).validate()
    with pytest.raises(ConfigError, match="exclude"):
        ExperimentConfig(model=ModelConfig(input_size=128), train=TrainConfig(patch=64, crop_min=0.5)).validate()


def test_a_short_training_run_lowers_the_loss(arrays, tmp_path):
    final = train(small_experiment(60), arrays, tmp_path / "run", progress=False)
    rows = list(csv.DictReader((tmp_path / "run" / "log.csv").open()))
    first, last = float(rows[0]["total"]), np.mean([float(r["total"]) for r in rows[-2:]])
    assert last < 0.8 * first, (first, last)
    assert {"ce", "align", "sc", "bce", "retinex"} <= set(rows[0])
    assert read_checkpoint(final)["step"] == 60


def test_an_interrupted_run_resumes_to_the_same_weights(arrays, tmp_path):
    straight = read_checkpoint(train(small_experiment(10), arrays, tmp_path / "a", progress=False))
    assert train(small_experiment(10), arrays, tmp_path / "b", progress=False, stop_after=6) is None
    resumed = read_checkpoint(train(small_experiment(10), arrays, tmp_path / "b", progress=False))
    for key, value in straight["model"].items():
        assert torch.allclose(value.float(), resumed["model"][key].float(), atol=1e-6), key
    steps = [int(r["step"]) for r in csv.DictReader((tmp_path / "b" / "log.csv").open())]
    assert steps == [5, 6, 10] or steps == [5, 10], steps


def test_a_validation_set_gives_a_learning_curve_without_changing_the_training(arrays, tmp_path):
    plain = read_checkpoint(train(small_experiment(10), arrays, tmp_path / "a", progress=False))
    curved = read_checkpoint(train(small_experiment(10), arrays, tmp_path / "b", progress=False, val=arrays))
    for key, value in plain["model"].items():
        assert torch.equal(value, curved["model"][key]), key
    rows = list(csv.DictReader((tmp_path / "b" / "log.csv").open()))
    scores = [float(r["val_miou"]) for r in rows if r["val_miou"]]
    assert len(scores) == 2 and all(0 <= v <= 100 for v in scores)
    best = read_checkpoint(tmp_path / "b" / "best.pt")  # the best-scoring checkpoint is kept
    assert best["val_miou"] == pytest.approx(max(scores), abs=0.01)
    assert best["step"] == [5, 10][scores.index(max(scores))]


def test_batch_norm_recalibration_changes_the_statistics_alone(arrays, tmp_path):
    from graspall.recalibrate import main as recalibrate_main, recalibrate_batch_norm
    final = train(small_experiment(10), arrays, tmp_path / "run", progress=False)
    model, _, _ = load_model(final)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    assert recalibrate_batch_norm(model, arrays, 3, 4, seed=0) > 0
    after = model.state_dict()
    stats = [k for k in before if k.endswith(("running_mean", "running_var", "num_batches_tracked"))]
    assert stats and any(not torch.equal(before[k], after[k]) for k in stats)
    assert all(torch.equal(before[k], after[k]) for k in before if k not in stats), "a weight or library changed"
    again, _, _ = load_model(final)
    recalibrate_batch_norm(again, arrays, 3, 4, seed=0)
    assert all(torch.equal(after[k], v) for k, v in again.state_dict().items())  # deterministic
    assert recalibrate_main(["--checkpoint", str(final), "--data", "x", "--out", str(final)]) == 2  # never over it


def test_resuming_with_another_config_is_refused(arrays, tmp_path):
    train(small_experiment(5), arrays, tmp_path / "run", progress=False)
    with pytest.raises(ConfigError, match="width"):
        train(small_experiment(5, width=8), arrays, tmp_path / "run", progress=False)


def test_miou_of_a_known_prediction():
    label = np.array([[0, 0, 1, 1], [0, 0, 1, 1], [2, 2, 255, 255]], np.uint8)
    pred = np.array([[0, 1, 1, 1], [0, 0, 1, 1], [2, 0, 2, 2]], np.uint8)
    conf = confusion(pred, label, 4)
    # class 0: tp 3, union 5 -> 0.6; class 1: tp 4, union 5 -> 0.8; class 2: tp 1, union 2 -> 0.5; class 3 absent
    assert np.allclose(iou_per_class(conf)[:3], [0.6, 0.8, 0.5]) and np.isnan(iou_per_class(conf)[3])
    assert miou(conf) == pytest.approx((0.6 + 0.8 + 0.5) / 3)


def test_evaluate_reports_bins_categories_complexity_and_corruptions(arrays, tiny_dataset, tmp_path):
    final = train(small_experiment(5), arrays, tmp_path / "run", progress=False)
    result, extra = evaluate(final, tiny_dataset, "all", corruptions=True, fps_runs=2)
    assert 0 <= result["miou"] <= 100 and result["images"] == 24
    assert sum(result["images_by_luminance"].values()) == 24
    assert set(result["corruption"]) == {"clean", "exposure/mild", "exposure/severe", "motion-blur/mild",
                                         "motion-blur/severe", "noise/mild", "noise/severe"}
    assert result["parameters"] < result["parameters_with_training_parts"] and result["flops"] > 0
    assert "| mIoU (%) |" in markdown(result) and extra["figure"] is not None
    lo, hi = result["miou_ci95"]
    assert lo <= result["miou"] <= hi and "95% interval" in markdown(result)


def test_scene_intervals_widen_with_disagreeing_scenes_and_vanish_with_agreeing_ones():
    from graspall.evaluate import scene_interval
    good, bad = np.diag([50, 50]).astype(np.int64), np.array([[25, 25], [25, 25]], np.int64)
    same = scene_interval(np.stack([good] * 6))
    assert same == [100.0, 100.0]
    lo, hi = scene_interval(np.stack([good, bad] * 3))
    assert lo < 100 * miou(good + bad) < hi
    assert scene_interval(np.zeros((3, 2, 2), np.int64)) is None


def test_a_paired_difference_sees_a_small_lead_that_the_two_models_intervals_side_by_side_hide():
    from graspall.evaluate import paired_difference, scene_interval
    # Scenes from easy to hard; on each the new model turns 3 of the old one's 100 wrong pixels right.
    old = np.stack([np.array([[100 + 20 * s, 100 - 10 * s], [100 - 10 * s, 100 + 20 * s]], np.int64) for s in range(8)])
    new = old + np.array([[3, -3], [-3, 3]], np.int64)
    lo, hi = paired_difference(new, old)["difference_ci95"]
    assert 0 < lo <= hi  # the lead is certain when the scenes are paired ...
    assert scene_interval(new)[0] < scene_interval(old)[1]  # ... though the side-by-side intervals overlap
    same = paired_difference(old, old)
    assert same["difference"] == 0 and same["difference_ci95"] == [0.0, 0.0] and same["resamples_new_ahead"] == 0
    assert paired_difference(np.zeros((3, 2, 2), np.int64), np.zeros((3, 2, 2), np.int64)) is None
    with pytest.raises(ValueError, match="same scenes"):
        paired_difference(new[:4], old)
    from graspall.evaluate import interval_text
    assert interval_text([1.1, 6.3]) == "1.1-6.3" and interval_text([-0.8, 6.1]) == "-0.8 to 6.1"  # no "-0.8-6.1"


def test_the_segmenter_maps_model_classes_onto_the_loops(arrays, tiny_dataset, tmp_path):
    final = train(small_experiment(5), arrays, tmp_path / "run", progress=False)
    cats = arrays.categories
    seg = ModelSegmenter(final, class_names=list(reversed(cats)))
    assert seg.to_loop[1] == len(cats) and seg.to_loop[0] == 0
    rgb = np.zeros((48, 64, 3), np.uint8)
    mask = seg.segment(Observation(rgb, np.full((48, 64), 1.8, np.float32), np.eye(3), np.eye(4), 0.0))
    assert mask.shape == (48, 64) and mask.dtype == np.uint8
    assert seg.segment(Observation(rgb, np.full((48, 64), 1.8, np.float32), np.eye(3), np.eye(4), 0.0),
                       window=(8, 20, 40)).shape == (40, 40)  # the closer look: the window alone
    # Its class probabilities are indexed by loop id too (a loop class the model lacks gets 0), sum to 1,
    # and their argmax is the mask.
    wider = ModelSegmenter(final, class_names=list(reversed(cats)) + ["apron"])
    frame = Observation(np.random.default_rng(2).integers(0, 255, (48, 64, 3), dtype=np.uint8),
                        np.full((48, 64), 1.8, np.float32), np.eye(3), np.eye(4), 0.0)
    probs = wider.probabilities(frame, turns=2)
    assert probs.shape == (len(cats) + 2, 48, 64) and np.all(probs[-1] == 0)
    assert np.allclose(probs.sum(0), 1.0, atol=1e-5)
    assert np.array_equal(probs.argmax(0), wider.segment(frame, turns=2))
    with pytest.raises(CheckpointError, match="no basket"):
        ModelSegmenter(final, class_names=cats[1:])


def test_test_time_turns_average_the_eight_turns_and_turn_each_back(arrays, tmp_path):
    from graspall.segmenter import TURNS, predict_logits
    model = load_model(train(small_experiment(5), arrays, tmp_path / "run", progress=False))[0]
    rng = np.random.default_rng(4)
    rgb = rng.integers(0, 255, (32, 32, 3), dtype=np.uint8)
    depth = rng.uniform(1.0, 1.3, (32, 32)).astype(np.float32)

    def probs(r, d, turns):
        return predict_logits(model, [r], [d], 32, 0.1, turns=turns)[0].softmax(0)
    one = probs(rgb, depth, 1)
    assert torch.allclose(one, predict_logits(model, [rgb], [depth], 32, 0.1)[0].softmax(0))  # 1 = as before
    every = probs(rgb, depth, len(TURNS))
    assert not torch.allclose(every, one, atol=1e-4)  # an untrained net is not symmetric: the turns do something
    # Averaged over all eight, the segmentation turns with the frame: a mirrored or transposed frame
    # gives the mirrored or transposed segmentation.
    assert torch.allclose(probs(rgb[:, ::-1].copy(), depth[:, ::-1].copy(), 8), every.flip(2), atol=1e-5)
    assert torch.allclose(probs(rgb.transpose(1, 0, 2).copy(), depth.T.copy(), 8), every.transpose(1, 2), atol=1e-5)
    assert torch.allclose(every.sum(0), torch.ones(32, 32), atol=1e-5)  # still probabilities
    with pytest.raises(ValueError, match="turns"):
        predict_logits(model, [rgb], [depth], 32, 0.1, turns=9)
