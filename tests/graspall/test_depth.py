"""TSD-En fills holes from the surface they sit in and keeps depth edges."""
from __future__ import annotations

import numpy as np
import pytest

from graspall.depth import bilateral, enhance_depth, fill_holes


def step_depth() -> np.ndarray:
    """A garment 0.5 m above the bed: left half at 1.0 m, right half at 1.5 m."""
    d = np.full((48, 64), 1.5, np.float32)
    d[:, :32] = 1.0
    return d


def test_a_hole_is_filled_from_its_own_side_of_a_depth_edge():
    d = step_depth()
    d[18:30, 22:29] = 0.0  # a sensor hole on the near surface, 3 px from the edge
    filled = enhance_depth(d)
    assert (filled[18:30, 22:29] > 0).all()
    assert np.allclose(filled[18:30, 22:29], 1.0, atol=1e-3)
    assert np.allclose(filled[:, 33:], 1.5, atol=1e-3) and np.allclose(filled[:, :31], 1.0, atol=1e-3)


def test_bilateral_smooths_noise_but_not_the_edge_and_keeps_holes():
    rng = np.random.default_rng(0)
    d = step_depth() + rng.normal(0, 0.003, (48, 64)).astype(np.float32)
    d[5, 5] = 0.0
    out = bilateral(d)
    assert out[5, 5] == 0.0
    assert out[10:40, 5:28].std() < 0.6 * d[10:40, 5:28].std()
    assert abs(out[20, 31] - 1.0) < 0.02 and abs(out[20, 32] - 1.5) < 0.02


def test_a_hole_too_large_to_reach_stays_invalid_rather_than_invented():
    d = np.zeros((40, 40), np.float32)
    d[0, 0] = 1.0
    filled = fill_holes(d, radius=1, max_passes=3)
    assert (filled == 0).sum() > 0 and filled.max() == pytest.approx(1.0)
