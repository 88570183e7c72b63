"""bench.adaptation's arithmetic: the share of the drop won back, with scene-resampled intervals,
and an unwritable output refused before any scoring."""
from __future__ import annotations

import numpy as np

from bench import adaptation


def _scenes(right: float, scenes: int = 40, pixels: int = 1000, seed: int = 0) -> np.ndarray:
    """(scenes, 2, 2) confusions of a two-class labelling that gets about ``right`` of the pixels right."""
    rng = np.random.default_rng(seed)
    out = np.zeros((scenes, 2, 2), np.int64)
    for s in range(scenes):
        hit = rng.binomial(pixels, right)
        out[s] = [[hit // 2, (pixels - hit) // 2], [(pixels - hit) - (pixels - hit) // 2, hit - hit // 2]]
    return out


def test_an_adapted_model_as_good_as_on_sim_wins_back_the_whole_drop():
    sim, before = _scenes(0.9, seed=1), _scenes(0.6, seed=2)
    row = adaptation.compare(sim, before, before.copy())
    assert row["drop"] > 20 and row["gain"] == 0 and row["recovered_percent"] == 0
    row = adaptation.compare(sim, before, sim[: len(before)])
    assert 90 <= row["recovered_percent"] <= 110
    lo, hi = row["recovered_ci95"]
    assert lo <= row["recovered_percent"] <= hi and hi - lo < 40


def test_half_way_is_half_and_scenes_without_pixels_are_left_out():
    sim, before, after = _scenes(0.9, seed=1), _scenes(0.5, seed=2), _scenes(0.7, seed=2)
    empty = np.zeros((5, 2, 2), np.int64)
    row = adaptation.compare(sim, np.concatenate([before, empty]), np.concatenate([after, empty]))
    assert row["target_scenes"] == len(before)
    assert 35 <= row["recovered_percent"] <= 65
    assert row["gain_ci95"][0] > 0  # paired scenes: the gain is clear even where the two scores' intervals overlap


def test_an_unwritable_output_is_refused_before_any_scoring(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert adaptation.main(["--out", str(blocker / "result.json"), "--sim-test", str(tmp_path / "missing")]) == 2
    assert "--out" in capsys.readouterr().err


def test_each_domain_shift_variant_changes_only_its_part():
    from dataclasses import asdict

    from bench.domain_shift import PARTS, variant
    from sim.config import load_sim_config
    from tests.conftest import ROOT
    base = load_sim_config(ROOT / "configs" / "dataset_cell.yaml")
    real_like = load_sim_config(ROOT / "configs" / "dataset_real_like.yaml")
    depth = variant(base, real_like, ["depth sensor"], scenes=4, seed=8)
    changed = {k for k, v in asdict(depth).items() if v != asdict(base)[k]}
    assert changed == {"depth_noise", "dataset"} and depth.depth_noise.enabled
    everything = variant(base, real_like, list(PARTS), scenes=4, seed=8)
    for section in ("lighting", "sensor", "optics", "depth_noise", "camera"):
        assert asdict(everything)[section] == asdict(real_like)[section], section
    assert everything.scene.fabric_patterns == real_like.scene.fabric_patterns
    assert everything.lighting.levels == base.lighting.levels
