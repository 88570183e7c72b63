"""bench.held_view's silhouette feature and its leave-one-out nearest neighbour."""
from __future__ import annotations

import numpy as np

from bench.held_view import SILHOUETTE_PX, nearest_neighbour_names, silhouette_feature


def _bar(height: int, width: int, at: tuple[int, int] = (10, 10)) -> np.ndarray:
    mask = np.zeros((256, 256), bool)
    mask[at[0]:at[0] + height, at[1]:at[1] + width] = True
    return mask


def test_the_feature_keeps_size_and_outline_and_ignores_where_the_garment_hangs_in_the_view():
    a, b = silhouette_feature(_bar(120, 30)), silhouette_feature(_bar(120, 30, at=(100, 150)))
    assert a.shape == (3 + SILHOUETTE_PX ** 2,)
    np.testing.assert_allclose(a, b)  # the same cloth elsewhere in the frame
    longer = silhouette_feature(_bar(200, 30))
    assert longer[0] > a[0] and np.isclose(longer[1], a[1])  # taller, as wide
    assert silhouette_feature(np.zeros((256, 256), bool)) is None  # nothing held in view


def test_each_row_is_named_by_its_nearest_other_row_never_by_itself():
    features = np.array([[0.0], [0.1], [5.0], [5.2]])
    assert nearest_neighbour_names(features, ["sock", "glove", "top", "skirt"]) == ["glove", "sock", "skirt", "top"]
