"""bench.landing: where held cloth hangs over a tub, the per-category score, bad options, and one real scene."""
from __future__ import annotations

import json

import numpy as np
import pytest

from bench.landing import _scene, draped_share, held_along, main, summarise
from graspall.config import load_config
from sim.baskets import Basket
from sim.config import TrialConfig, validate_trials


def _tub() -> Basket:
    return Basket("top", centre=np.array([1.0, 2.0, 0.1]), yaw=0.0, width=0.4, depth=0.4, height=0.3)


def test_only_cloth_outside_the_walls_and_below_the_rim_counts_as_draped():
    tub = _tub()
    points = np.array([[1.0, 2.0, 0.2],    # inside the tub
                       [1.0, 2.0, 0.9],    # above it, hanging from the fingers
                       [1.3, 2.0, 0.2],    # outside the near wall, below the rim: draped
                       [1.3, 2.0, 0.6]])   # outside but above the rim
    assert draped_share(points, tub) == pytest.approx(0.25)
    assert draped_share(points[:2], tub) == 0.0


def test_the_summary_scores_placed_garments_per_category_and_keeps_failed_picks_apart():
    rows = [{"category": "top", "picked": True, "landed": True, "draped_before_lowering": 0.1, "held_along": 0.5},
            {"category": "top", "picked": True, "landed": False, "draped_before_lowering": 0.3, "held_along": 0.95},
            {"category": "tie", "picked": True, "landed": True, "draped_before_lowering": 0.0, "held_along": 0.1},
            {"category": "tie", "picked": False, "reason": "no grasp point"}]
    s = summarise(rows, ["top", "tie"])
    assert s["all"]["placed"] == 3 and s["all"]["landed"] == 2
    assert s["per_category"]["top"]["landed"] == 1 and s["per_category"]["tie"]["placed"] == 1
    assert s["not_picked"] == {"no grasp point": 1}
    assert s["draped_before_lowering"] == {"landed_max": 0.1, "failed": [0.3]}
    assert (s["held_near_an_end"]["placed"], s["held_near_an_end"]["landed"]) == (2, 1)
    assert (s["held_elsewhere"]["placed"], s["held_elsewhere"]["landed"]) == (1, 1)
    lo, hi = s["all"]["rate_ci95"]
    assert lo < 2 / 3 < hi


def test_where_a_pinch_holds_a_garment_is_measured_along_its_flat_length_whichever_way_it_was_cut():
    strip = np.array([[x, y, 0.0] for x in np.linspace(0.0, 1.0, 21) for y in (0.0, 0.1, 0.2)])  # 1 m x 0.2 m
    at_an_end = [i for i, v in enumerate(strip) if v[0] <= 0.05]
    middle = [i for i, v in enumerate(strip) if abs(v[0] - 0.5) < 1e-9]
    assert min(held_along(strip, at_an_end), 1 - held_along(strip, at_an_end)) < 0.05
    assert held_along(strip, middle) == pytest.approx(0.5, abs=1e-6)
    turned = strip[:, [1, 0, 2]] + [3.0, -2.0, 0.0]  # cut along y, somewhere else: the same places
    assert held_along(turned, middle) == pytest.approx(0.5, abs=1e-6)
    assert min(held_along(turned, at_an_end), 1 - held_along(turned, at_an_end)) < 0.05


@pytest.mark.parametrize("argv, message", [
    (["--categories", "top,cape"], "cape"),
    (["--per-category", "0"], "positive"),
    (["--set", "baskets.lower_end_far_m=0.5"], "baskets.lower_end_far_m"),
    (["--set", "baskets.lay=0.1"], "lay"),
    (["--set", "lay_m"], "SECTION.KEY=VALUE"),
    (["--pick-along", "1.5"], "--pick-along"),
    # valid on its own, but the arm cannot lower a garment into tubs this far behind the rail
    (["--set", "baskets.row_offset_m=0.401", "--set", "baskets.depth_m=0.6"], "baskets.row_offset_m"),
])
def test_bad_options_are_refused_before_any_scene(tmp_path, capsys, argv, message):
    out = tmp_path / "landing.json"
    assert main(argv + ["--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_an_unwritable_output_is_refused_before_any_scene(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["--out", str(blocker / "landing.json")]) == 2
    assert "--out" in capsys.readouterr().err


def test_a_scene_is_picked_placed_and_judged_with_the_cloth_seen_over_its_tub():
    cfg = validate_trials(load_config(TrialConfig, "configs/sim_trials.yaml"))
    row = _scene({"cfg": cfg, "seed": 70_707, "index": 1, "category": "sock"})
    json.dumps(row)  # what the benchmark saves
    assert row["category"] == "sock" and row["picked"], row
    assert 0.0 <= row["inside"] <= 1.0 and 0.0 <= row["draped_before_lowering"] <= 1.0
    assert 0.0 <= row["held_along"] <= 1.0
    assert row["landed"] == (row["inside"] > cfg.baskets.inside_fraction and row["reason"] == "")
