"""Shared image conventions: luminance is the grey-histogram mean; depth round-trips through uint16 mm."""
from __future__ import annotations

import numpy as np
import pytest

from graspall.imaging import class_map, depth_to_mm, grey_histogram, luminance, mm_to_depth


def test_luminance_is_the_mean_grey_level():
    assert luminance(np.full((4, 4, 3), 100, np.uint8)) == pytest.approx(100.0)
    half = np.zeros((2, 2, 3), np.uint8)
    half[0] = 200
    assert luminance(half) == pytest.approx(100.0)
    assert grey_histogram(half, bins=4).sum() == pytest.approx(1.0)


def test_luminance_refuses_wrong_input():
    with pytest.raises(ValueError, match=r"\(H, W, 3\) uint8"):
        luminance(np.zeros((4, 4), np.uint8))


def test_depth_round_trip_and_invalid():
    d = np.array([[0.0, 1.234], [np.nan, 3.9996]], np.float32)
    mm = depth_to_mm(d)
    assert mm.dtype == np.uint16 and mm.tolist() == [[0, 1234], [0, 4000]]
    back = mm_to_depth(mm)
    assert back[0, 0] == 0 and back[1, 0] == 0 and abs(back[0, 1] - 1.234) < 1e-6


def test_depth_beyond_uint16_is_refused_not_clipped():
    with pytest.raises(ValueError, match="exceeds the uint16"):
        depth_to_mm(np.array([70.0]))
    with pytest.raises(ValueError, match="expected uint16"):
        mm_to_depth(np.zeros(3, np.float32))


def test_class_map_gives_argmax_ids_ties_to_the_lower_class_on_either_axis():
    import torch
    rng = np.random.default_rng(0)
    frame = rng.normal(size=(10, 32, 48)).astype(np.float32)
    assert np.array_equal(class_map(frame), frame.argmax(0)) and class_map(frame).dtype == np.uint8
    batch = torch.from_numpy(rng.normal(size=(3, 7, 16, 16)).astype(np.float32))
    assert np.array_equal(class_map(batch, axis=1), batch.argmax(1).numpy())
    tied = np.zeros((5, 4, 4), np.float32)
    tied[[2, 4]] = 1.0  # classes 2 and 4 share the highest score: the lower one wins, as argmax has it
    assert (class_map(tied) == 2).all() and (class_map(np.zeros((3, 2, 2))) == 0).all()
    with pytest.raises(ValueError, match="1 to 256 classes"):
        class_map(np.zeros((300, 2, 2)))
