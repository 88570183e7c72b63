"""bench.held_view's silhouette feature and its leave-one-out nearest neighbour."""
from __future__ import annotations

import numpy as np
import pytest

from bench.held_view import SILHOUETTE_PX, _picture, nearest_neighbour_names, silhouette_feature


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


def test_a_picture_that_cannot_be_written_is_an_error_naming_the_file(tmp_path):
    rows = [{"category": "sock", "rgb": np.zeros((32, 32, 3), np.uint8), "mask": np.ones((32, 32), bool)}]
    _picture(rows, tmp_path / "held.png")
    assert (tmp_path / "held.png").stat().st_size > 0
    missing = tmp_path / "no_such_folder" / "held.png"
    with pytest.raises(OSError, match="no_such_folder"):
        _picture(rows, missing)
