"""GraspALL's parts behave as the paper describes: PLC routing, EMA slots, gradients through L_sc, and bad input."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from graspall.model import CheckpointError, ModelConfig, build_model, load_model, read_checkpoint, save_checkpoint
from graspall.model.config import ExperimentConfig
from graspall.model.inputs import InputError, check_frame, prepare
from graspall.model.plc import CurveBank, ResponseLibrary, grey_histogram, spectral_consistency
from graspall.imaging import grey_histogram as grey_histogram_np


def toy_batch(b: int = 4, s: int = 32, classes: int = 4) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    brightness = torch.linspace(0.05, 1.0, b).view(b, 1, 1, 1)  # images from dark to bright: several slots
    return {"rgb": torch.rand(b, 3, s, s, generator=g) * brightness, "depth": torch.randn(b, 2, s, s, generator=g),
            "rgb_max": torch.rand(b, 3, s, s, generator=g), "canny_max": (torch.rand(b, 1, s, s, generator=g) > 0.9).float(),
            "semantic": torch.randint(0, classes, (b, s, s), generator=g)}


def tiny_cfg(**kw) -> ModelConfig:
    return ModelConfig(**{"input_size": 32, "width": 4, "num_classes": 4, "heads": 2, "library_size": 2, **kw})


def test_torch_histogram_matches_the_numpy_definition():
    rgb = np.random.default_rng(0).integers(0, 256, (20, 30, 3), dtype=np.uint8)
    t = torch.from_numpy(rgb).permute(2, 0, 1)[None].float() / 255
    assert np.allclose(grey_histogram(t, 64)[0].numpy(), grey_histogram_np(rgb, 64), atol=1e-6)


def test_plc_learns_to_route_dark_and_bright_images_to_their_own_curves():
    # Two identical curves: at the start both images pick curve 0 (a tie). Slot 0 holds the
    # dark images' features, slot 1 the bright ones'; L_sc alone must pull the curves apart.
    torch.manual_seed(0)
    bank = CurveBank(curves=2, points=64, temperature=0.02)
    x = torch.arange(64.0) + 0.5
    with torch.no_grad():
        bank.raw[:] = -0.5 * ((x - 32) / 6) ** 2
    library = ResponseLibrary(2, 4, 2, alpha=0.05)
    dark, bright = torch.rand(8, 3, 16, 16) * 0.15, 0.6 + torch.rand(8, 3, 16, 16) * 0.35
    images = torch.cat([dark, bright])
    features = torch.cat([torch.zeros(8, 4, 2, 2), torch.ones(8, 4, 2, 2)])
    library.update(torch.zeros(8, dtype=torch.long), features[:8])
    library.update(torch.ones(8, dtype=torch.long), features[8:])
    assert bank.distances(images).argmin(1).tolist() == [0] * 16
    opt = torch.optim.Adam(bank.parameters(), lr=0.05)
    for _ in range(20):
        d = bank.distances(images)
        library.update(d.argmin(1), features)
        loss = spectral_consistency(features, library.read_soft(bank.weights(d)))
        opt.zero_grad()
        loss.backward()
        opt.step()
    ids = bank.distances(images).argmin(1).tolist()
    assert ids == [0] * 8 + [1] * 8


def test_ema_moves_only_the_selected_slot_by_alpha():
    library = ResponseLibrary(3, 2, 1, alpha=0.05)
    library.update(torch.tensor([0, 1, 2]), torch.tensor([1.0, 2.0, 3.0]).view(3, 1, 1, 1).expand(3, 2, 1, 1))
    before = library.slots.clone()
    library.update(torch.tensor([1, 1]), torch.tensor([10.0, 20.0]).view(2, 1, 1, 1).expand(2, 2, 1, 1))
    assert torch.equal(library.slots[0], before[0]) and torch.equal(library.slots[2], before[2])
    assert torch.allclose(library.slots[1], 0.95 * before[1] + 0.05 * 15.0)


def test_first_write_fills_a_slot_and_reads_follow_ids():
    library = ResponseLibrary(4, 3, 2)
    assert not library.filled.any()
    f = torch.randn(1, 3, 8, 8)
    library.update(torch.tensor([2]), f)
    assert library.filled.tolist() == [False, False, True, False]
    assert torch.allclose(library.read(torch.tensor([2]))[0], torch.nn.functional.adaptive_avg_pool2d(f, 2)[0])


def test_l_sc_gradient_reaches_the_curve_parameters():
    model = build_model(tiny_cfg())
    model.train()
    model.losses(toy_batch())  # fill the slots the batch selects
    out = model.losses(toy_batch())
    model.zero_grad()
    out["sc"].backward()
    grad = model.index.raw.grad
    assert grad is not None and grad.abs().sum() > 0


def test_without_l_sc_the_curves_get_no_gradient():
    model = build_model(tiny_cfg(w_sc=0.0))
    model.train()
    model.losses(toy_batch())
    model.zero_grad()
    model.losses(toy_batch())["total"].backward()
    assert model.index.raw.grad is None or model.index.raw.grad.abs().sum() == 0


@pytest.mark.parametrize("overrides", [
    {}, {"plc": "none"}, {"plc": "histogram-mean"}, {"use_lrl": False}, {"use_srl": False},
    {"structure_source": "library"}, {"use_srl": False, "structure_source": "library"},
    {"architecture": "rgb"}, {"architecture": "early-fusion"}, {"architecture": "two-stream"}, {"depth_skips": True},
])
def test_every_variant_trains_and_predicts_at_its_size(overrides):
    model = build_model(tiny_cfg(**overrides))
    model.train()
    losses = model.losses(toy_batch())
    losses["total"].backward()
    assert torch.isfinite(losses["total"])
    model.eval()
    with torch.no_grad():
        logits = model(torch.rand(2, 3, 32, 32), torch.zeros(2, 2, 32, 32))
    assert logits.shape == (2, 4, 32, 32)


def test_inference_skips_slots_never_written():
    model = build_model(tiny_cfg())
    model.train()
    batch = toy_batch()
    batch["rgb"] = batch["rgb"] * 0.1  # dark toy images: only the darkest slots get written
    model.losses(batch)
    model.eval()
    ids, _ = model.luminance_index(torch.ones(1, 3, 32, 32))  # a white image: nearest curve is unwritten
    assert bool(model.lrl.filled[ids].all())


def test_libraries_travel_in_the_checkpoint(tmp_path):
    cfg = ExperimentConfig(model=tiny_cfg())
    model = build_model(cfg.model)
    model.train()
    model.losses(toy_batch())
    save_checkpoint(tmp_path / "m.pt", model, cfg, ["a", "b", "c"], step=1)
    loaded, _, payload = load_model(tmp_path / "m.pt")
    assert torch.equal(loaded.lrl.slots, model.lrl.slots) and torch.equal(loaded.srl.filled, model.srl.filled)
    assert payload["categories"] == ["a", "b", "c"]


def test_a_checkpoint_with_another_config_is_refused(tmp_path):
    cfg = ExperimentConfig(model=tiny_cfg())
    save_checkpoint(tmp_path / "m.pt", build_model(cfg.model), cfg, ["a", "b", "c"], step=1)
    payload = read_checkpoint(tmp_path / "m.pt")
    payload["config"]["model"]["width"] = 8  # weights for width 4 under a width-8 config
    torch.save(payload, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="do not match the config"):
        load_model(tmp_path / "other.pt")


class Arbitrary:
    """Stands for any class a malicious checkpoint could make pickle instantiate."""


def test_a_pickled_object_or_foreign_file_is_refused(tmp_path):
    torch.save({"format": "graspall-checkpoint/1", "x": Arbitrary()}, tmp_path / "evil.pt")
    with pytest.raises(CheckpointError, match="not a loadable checkpoint"):
        read_checkpoint(tmp_path / "evil.pt")
    torch.save({"weights": torch.zeros(1)}, tmp_path / "foreign.pt")
    with pytest.raises(CheckpointError, match="format"):
        read_checkpoint(tmp_path / "foreign.pt")
    with pytest.raises(CheckpointError, match="not found"):
        read_checkpoint(tmp_path / "missing.pt")


@pytest.mark.parametrize("rgb, depth, message", [
    (np.zeros((8, 8, 4), np.uint8), np.ones((8, 8), np.float32), r"expected \(H, W, 3\)"),
    (np.zeros((8, 8, 3), np.float32), np.ones((8, 8), np.float32), "uint8"),
    (np.zeros((8, 8, 3), np.uint8), np.ones((8, 9), np.float32), "differ in size"),
    (np.zeros((8, 8, 3), np.uint8), np.full((8, 8), 1800, np.uint16), "millimetres"),
    (np.zeros((8, 8, 3), np.uint8), np.full((8, 8), 1800.0, np.float32), "millimetres"),
    (np.zeros((8, 8, 3), np.uint8), np.zeros((8, 8), np.float32), "no valid pixel"),
])
def test_bad_frames_are_refused_with_the_reason(rgb, depth, message):
    with pytest.raises(InputError, match=message):
        check_frame(rgb, depth)


def test_prepare_resizes_and_encodes_height_above_the_median():
    depth = np.full((64, 64), 2.0, np.float32)
    depth[10:20, 10:20] = 1.9  # a 10 cm bump
    depth[0, 0] = 0.0
    rgb, enc = prepare(np.zeros((64, 64, 3), np.uint8), depth, 32, 0.1)
    assert rgb.shape == (32, 32, 3) and enc.shape == (2, 32, 32)
    assert np.isclose(enc[0].max(), 1.0) and enc[1, 0, 0] == 0.0 and enc[0, 0, 0] == 0.0


@pytest.mark.parametrize("shape,size,enhance", [((256, 256), 128, False), ((240, 320), 128, True), ((97, 131), 64, False)])
def test_prepare_picks_the_depths_it_encodes_as_resizing_the_encoding_would(shape, size, enhance):
    """The encoding at frame size, then its channels resized by nearest neighbour: what ``prepare`` must give
    (it picks the depths first, for a quarter of the work), holes, NaN and the whole frame's median included."""
    import cv2
    from graspall.depth import enhance_depth
    from graspall.model.inputs import encode_depth
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (*shape, 3), dtype=np.uint8)
    depth = (0.8 + rng.random(shape)).astype(np.float32)
    depth[rng.random(shape) < 0.05] = 0.0
    depth[rng.random(shape) < 0.01] = np.nan
    full = encode_depth(enhance_depth(depth) if enhance else depth, 0.1)
    expected = np.stack([cv2.resize(ch, (size, size), interpolation=cv2.INTER_NEAREST) for ch in full])
    _, encoded = prepare(rgb, depth, size, 0.1, enhance)
    assert encoded.dtype == np.float32 and np.array_equal(encoded, expected)


def test_depth_skips_carry_fine_depth_to_the_mask():
    plain, skipped = build_model(tiny_cfg()), build_model(tiny_cfg(depth_skips=True))
    assert plain.depth_skips is None
    skipped.losses(toy_batch())["ce"].backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in skipped.depth_skips.parameters())
    skipped.eval()
    rgb = torch.rand(1, 3, 32, 32)
    flat, step = torch.zeros(1, 2, 32, 32), torch.zeros(1, 2, 32, 32)
    step[:, 0, :, 16:] = 1.0  # a depth edge only the fine stages resolve
    with torch.no_grad():
        assert not torch.allclose(skipped(rgb, flat), skipped(rgb, step))
