"""bench.category_decision's shown share (how much of a garment's flat area the frame shows) and its averaged vote."""
from __future__ import annotations

import numpy as np
import pytest

from bench.category_decision import _band, averaged_vote, shown_share
from graspall.dataset import Group


def _group(visible_px: int, area_m2: float, depth_m: float) -> Group:
    instance = np.zeros((100, 100), np.uint8)
    instance.flat[:visible_px] = 1
    meta = {"garments": [{"instance_id": 1, "area_m2": area_m2}]}
    return Group([], np.full((100, 100), depth_m, np.float32), instance, instance, [], meta)


def test_a_garment_laid_flat_and_uncovered_shows_all_its_area_and_a_half_folded_one_half():
    K = np.array([[200.0, 0, 50], [0, 200.0, 50], [0, 0, 1]])
    flat_px = 0.01 * (200.0 / 1.0) ** 2  # 0.01 m^2 at 1 m: 400 px
    assert shown_share(_group(400, 0.01, 1.0), 1, K) == pytest.approx(1.0)
    assert shown_share(_group(200, 0.01, 1.0), 1, K) == pytest.approx(0.5)
    assert shown_share(_group(100, 0.01, 2.0), 1, K) == pytest.approx(100 / (flat_px / 4))  # farther: fewer pixels
    assert shown_share(_group(100, 0.01, 1.0), 2, K) is None  # not in the scene's record


def test_every_share_falls_in_exactly_one_band():
    assert [_band(s) for s in (0.0, 0.49, 0.5, 0.84, 0.85, 1.3)] == ["0-0.5", "0-0.5", "0.5-0.7", "0.7-0.85",
                                                                      ">= 0.85", ">= 0.85"]


def test_the_averaged_vote_is_a_models_own_when_alone_and_the_surer_models_when_two_disagree():
    def maps(garment_class: int, p: float) -> np.ndarray:  # a 3-class model: one garment square at rows/cols 2-7
        m = np.zeros((3, 10, 10), np.float32)
        m[0] = 1.0
        m[:, 2:8, 2:8] = 0.0
        m[garment_class, 2:8, 2:8], m[3 - garment_class, 2:8, 2:8] = p, 1.0 - p
        return m
    unsure, sure = maps(1, 0.6), maps(2, 0.9)
    assert averaged_vote([unsure], 4, 4, 0.0) == averaged_vote([unsure, unsure], 4, 4, 0.0) == 1
    assert averaged_vote([unsure, sure], 4, 4, 0.0) == 2  # 0.6 + 0.1 against 0.4 + 0.9
    assert averaged_vote([unsure, sure], 0, 0, 0.0) is None  # off the garment
