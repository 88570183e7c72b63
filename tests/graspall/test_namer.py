"""The garment namer: its crop, its training (resumable, the epoch chosen on validation) and its place in the loop."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from graspall.config import ConfigError
from graspall.grasp import plan_grasp
from graspall.hal import Observation
from graspall.model import CheckpointError
from graspall.namer import Namer, NamerConfig, crop_inputs, namer_from_spec, train


def _scene(brightness: float = 1.0, depth_m: float = 1.0):
    """A 120 x 120 frame: a textured garment (rows 40-80, cols 30-60) on a grey floor, the camera ``depth_m`` above."""
    rng = np.random.default_rng(0)
    rgb = np.full((120, 120, 3), 90, np.float64)
    rgb[40:80, 30:60] = rng.uniform(60, 220, (40, 30, 3))
    rgb = np.clip(rgb * brightness, 0, 255).astype(np.uint8)
    depth = np.full((120, 120), depth_m, np.float32)
    depth[40:80, 30:60] -= 0.03
    mask = np.zeros((120, 120), np.uint8)
    mask[40:80, 30:60] = 3
    return rgb, depth, mask


def test_the_crop_frames_the_garment_marks_the_grasp_and_states_its_metric_size():
    cfg = NamerConfig(input_size=32)
    rgb, depth, mask = _scene()
    image, scalars = crop_inputs(rgb, depth, mask > 0, 45, 50, fx=100.0, cfg=cfg)
    assert image.shape == (7, 32, 32) and scalars.shape == (2,)
    region, spot = image[5], image[6]
    assert 0.3 < region.mean() < 0.9  # the garment fills the crop but for its margin
    r, c = np.unravel_index(np.argmax(spot), spot.shape)
    assert region[r, c] > 0.5  # the grasp spot lies on the garment
    # the same garment seen from twice as far covers half the pixels: the crop's metric side stays the same
    far_rgb, far_depth, far_mask = _scene(depth_m=2.0)
    small = np.zeros_like(far_mask)
    small[40:60, 30:45] = 3
    _, far_scalars = crop_inputs(far_rgb, far_depth, small > 0, 37, 50, fx=100.0, cfg=cfg)
    assert abs(far_scalars[0] - scalars[0]) < 0.1


def test_a_darker_frame_gives_the_same_picture_but_a_lower_brightness_input():
    cfg = NamerConfig(input_size=32)
    rgb, depth, mask = _scene()
    dark, _, _ = _scene(brightness=0.25)
    bright_in, bright_s = crop_inputs(rgb, depth, mask > 0, 45, 50, 100.0, cfg)
    dark_in, dark_s = crop_inputs(dark, depth, mask > 0, 45, 50, 100.0, cfg)
    assert np.abs(bright_in[:3] - dark_in[:3]).mean() < 0.03  # gain-normalised: alike but for rounding
    assert np.allclose(bright_in[3:], dark_in[3:])
    assert dark_s[1] < bright_s[1]


def test_training_resumes_to_the_same_weights_and_the_loop_uses_the_namer(tiny_dataset, tmp_path, monkeypatch):
    import graspall.namer as namer_module
    cfg = NamerConfig(input_size=32, width=4, epochs=2, batch=16, min_side_m=0.1, min_pixels=5)
    best = train(cfg, str(tiny_dataset), str(tiny_dataset), tmp_path / "whole", quiet=True)
    assert 1 <= best["epoch"] <= 2 and (tmp_path / "whole" / "log.csv").read_text().count("\n") == 3
    # the same run stopped while scoring its second epoch, then run again: it continues from last.pt
    score, calls = namer_module.accuracy_per_bin, []

    def stop_at_the_second_epoch(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return score(*args, **kwargs)
    monkeypatch.setattr(namer_module, "accuracy_per_bin", stop_at_the_second_epoch)
    with pytest.raises(KeyboardInterrupt):
        train(cfg, str(tiny_dataset), str(tiny_dataset), tmp_path / "stopped", quiet=True)
    monkeypatch.setattr(namer_module, "accuracy_per_bin", score)
    train(cfg, str(tiny_dataset), str(tiny_dataset), tmp_path / "stopped", quiet=True)
    a = torch.load(tmp_path / "whole" / "last.pt", weights_only=True)["model"]
    b = torch.load(tmp_path / "stopped" / "last.pt", weights_only=True)["model"]
    assert all(torch.equal(a[k], b[k]) for k in a)

    namer = Namer(tmp_path / "whole" / "model.pt")
    rgb, depth, mask = _scene()
    obs = Observation(rgb, depth, np.array([[100.0, 0, 59.5], [0, 100.0, 59.5], [0, 0, 1]]), np.eye(4), 0.0)
    probs = namer.probabilities(obs, mask, 45, 50, turns=8)
    assert probs.shape == (len(namer.categories),) and abs(probs.sum() - 1) < 1e-5
    assert namer.probabilities(obs, mask, 5, 5) is None  # off every garment
    # the namer, not the segmentation's vote, names the grasped garment's basket
    g = plan_grasp(mask, mask, depth, 100.0, "depth-optimal", 50, 0.0, 0.06,
                   name=lambda seen, u, v: namer.name(obs, seen, u, v))
    assert g.class_id == namer.name(obs, mask, g.u, g.v) and g.region_class_id == 3
    assert plan_grasp(mask, mask, depth, 100.0, "depth-optimal", 50, 0.0, 0.06, name=lambda *a: 7).class_id == 7
    assert plan_grasp(mask, mask, depth, 100.0, "depth-optimal", 50, 0.0, 0.06, name=lambda *a: None).class_id == 3


def test_a_missing_or_foreign_namer_is_refused_before_any_trial(tmp_path):
    with pytest.raises(ConfigError, match="--namer: checkpoint .* does not exist"):
        namer_from_spec(str(tmp_path / "nope.pt"), ["top"])
    assert namer_from_spec("none", ["top"]) is None
    with pytest.raises(ConfigError, match="--namer: .*format 'graspall-checkpoint/1' is not 'graspall-namer/1'"):
        namer_from_spec("checkpoints/graspall.pt", ["top"])
    with pytest.raises(ConfigError, match="namer.input_size"):
        NamerConfig(input_size=40).validate()
    with pytest.raises(CheckpointError, match="not found"):
        Namer(tmp_path / "nope.pt")


def test_the_loop_places_by_the_namers_call_and_tells_it_the_protocols_turns():
    from graspall.hal import PickResult, PlaceResult, Robot
    from graspall.loop import GraspLoop
    from graspall.protocol import TrialProtocol

    rgb, depth, mask = _scene()

    class Cell(Robot):
        """A camera above a table with one garment; every pick holds it, every place releases it."""
        baskets = property(lambda self: ["top", "sock", "hat"])
        def observe(self):
            return Observation(rgb, depth, np.array([[100.0, 0, 59.5], [0, 100.0, 59.5], [0, 0, 1]]), np.eye(4), 0.0)
        def pick(self, point_base, approach_height_m=0.12):
            return PickResult(True, "")
        def place(self, basket):
            return PlaceResult(True, basket)
        def set_down(self): pass
        def home(self): pass
        def stop(self): pass

    class Seg:
        def segment(self, obs, window=None, turns=1):
            return mask  # class 3: "hat"

    class Namer:
        def __init__(self):
            self.calls = []
        def name(self, observation, seen, u, v, turns=1):
            self.calls.append(turns)
            return 2  # "sock"

    namer = Namer()
    voted = GraspLoop(Cell(), Seg(), ["top", "sock", "hat"], TrialProtocol(segmentation_turns=4), 1).run()
    named = GraspLoop(Cell(), Seg(), ["top", "sock", "hat"], TrialProtocol(segmentation_turns=4), 1, namer).run()
    assert voted[0].basket == "hat" and named[0].basket == "sock" and namer.calls == [4]


def test_the_training_command_names_a_missing_dataset_and_writes_nothing(tmp_path, capsys):
    from graspall.namer import main
    out = tmp_path / "run"  # made first, so an unwritable --out fails before the crops are cut
    assert main(["--data", str(tmp_path / "nowhere"), "--val", str(tmp_path / "nowhere"), "--out", str(out)]) == 2
    assert "nowhere is not a dataset folder" in capsys.readouterr().err and not list(out.iterdir())
