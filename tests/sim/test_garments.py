"""The garment library: every category meshes cleanly with its typical outline and size; textures and folds;
one cloth passing through another is told from one resting on it."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull

from sim.config import GARMENT_CATEGORIES
from matplotlib.path import Path as PolygonPath

from sim.garments import (GARMENT_SPECS, cloths_crossing, fold_vertices, outline_trousers, sample_garment,
                          stable_stiffness)
from sim.textures import PATTERNS, fabric_texture

# (min, max) of the longest side in metres, per category: a sock is not a scarf.
EXTENT = {"top": (0.6, 1.1), "trousers": (0.8, 1.05), "brief": (0.2, 0.4), "skirt": (0.45, 0.75),
          "sock": (0.18, 0.36), "glove": (0.17, 0.3), "hat": (0.18, 0.3), "tie": (0.8, 1.05), "scarf": (0.9, 1.2)}


def _edges(faces: np.ndarray) -> np.ndarray:
    return np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])


@pytest.mark.parametrize("category", GARMENT_CATEGORIES)
def test_category_meshes_cleanly(category):
    rng = np.random.default_rng(7)
    spacing = GARMENT_SPECS[category].spacing_m
    for _ in range(8):
        g = sample_garment(category, rng)
        v, f = g.mesh.vertices, g.mesh.faces
        assert 40 <= len(v) <= 260, f"{category}: {len(v)} vertices is outside the fast-settling range"
        e = _edges(f)
        lengths = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
        assert lengths.min() > 0.3 * spacing, f"{category}: sliver edge {lengths.min():.4f} m"
        graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(len(v), len(v)))
        assert connected_components(graph, directed=False)[0] == 1, f"{category}: mesh falls apart"
        extent = np.ptp(v[:, :2], axis=0).max()
        lo, hi = EXTENT[category]
        assert lo <= extent <= hi, f"{category}: longest side {extent:.2f} m not in [{lo}, {hi}]"
        assert np.all((g.mesh.uvs >= 0) & (g.mesh.uvs <= 1))
        assert g.mass_kg >= GARMENT_SPECS[category].min_mass_kg


def test_outlines_are_category_typical():
    rng = np.random.default_rng(3)
    hull_fill = {}
    for category in ("trousers", "glove", "top", "scarf"):
        mesh = sample_garment(category, rng).mesh
        hull_fill[category] = mesh.area / ConvexHull(mesh.vertices[:, :2]).volume
    # Fingers and sleeves leave gaps in the convex hull; a scarf is a filled strip.
    assert hull_fill["glove"] < 0.9 and hull_fill["top"] < 0.85
    assert hull_fill["scarf"] > 0.9
    legs = outline_trousers(rng)
    between_hems = (0.0, legs[:, 1].min() + 0.05)
    assert not PolygonPath(legs).contains_point(between_hems), "trousers need two separate legs"
    tie = sample_garment("tie", rng).mesh.vertices
    assert np.ptp(tie[:, 1]) / np.ptp(tie[:, 0]) > 8, "a tie is long and narrow"


def test_fold_is_an_isometry():
    rng = np.random.default_rng(0)
    mesh = sample_garment("top", rng).mesh
    folded = fold_vertices(mesh.vertices, rng)
    e = _edges(mesh.faces)
    before = np.linalg.norm(mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1)
    after = np.linalg.norm(folded[e[:, 0]] - folded[e[:, 1]], axis=1)
    crossing = np.abs(after - before) > 1e-9  # only edges cut by the fold line change
    assert crossing.mean() < 0.15 and np.ptp(folded[:, 2]) > 0.02


def test_textures_differ_by_pattern():
    rng = np.random.default_rng(1)
    textures = {p: fabric_texture(rng, p, 64) for p in PATTERNS}
    assert all(t.shape == (64, 64, 3) and t.dtype == np.uint8 for t in textures.values())
    # A solid fabric varies only by weave grain; stripes and plaid have strong structure.
    spread = {p: float(t.astype(float).std(axis=(0, 1)).mean()) for p, t in textures.items()}
    assert spread["stripes"] > spread["solid"] and spread["plaid"] > spread["solid"]
    with pytest.raises(ValueError, match="unknown fabric pattern"):
        fabric_texture(rng, "paisley")


def test_stiffness_cap_scales_with_node_mass_and_time_step():
    assert stable_stiffness(50.0, 0.05, 150, 1 / 240) < 50.0
    assert stable_stiffness(50.0, 0.2, 150, 1 / 240) == 50.0
    assert stable_stiffness(50.0, 0.05, 150, 1 / 480) > stable_stiffness(50.0, 0.05, 150, 1 / 240)


def test_unknown_category_is_refused():
    with pytest.raises(ValueError, match="unknown garment category 'cape'"):
        sample_garment("cape", np.random.default_rng(0))


def test_a_cloth_through_another_crosses_it_and_one_resting_on_it_does_not():
    sock, top = (sample_garment(c, np.random.default_rng(4)).mesh for c in ("sock", "top"))
    centre = lambda v: v - v.mean(axis=0)  # noqa: E731
    lying = centre(top.vertices)
    resting = centre(sock.vertices) + [0.0, 0.0, 0.004]  # closer than the contact margin, still apart
    assert cloths_crossing(lying, top.faces, resting, sock.faces) == 0
    # The sock stood on its edge through the top: its edges cross the top's triangles and the top's its own.
    upright = centre(sock.vertices)[:, [0, 2, 1]]
    crossing = cloths_crossing(lying, top.faces, upright, sock.faces)
    assert crossing > 0
    assert crossing == cloths_crossing(upright, sock.faces, lying, top.faces), "the count does not depend on the order"
    # Far apart, nothing to cross.
    assert cloths_crossing(lying, top.faces, upright + [2.0, 0.0, 0.0], sock.faces) == 0


def test_a_larger_spacing_scale_meshes_the_same_garment_coarser():
    """scene.mesh_spacing_scale multiplies the edge length: the same draw, the same outline, fewer vertices."""
    fine, coarse = (sample_garment("top", np.random.default_rng(5), spacing_scale=k) for k in (1.0, 1.5))
    assert len(coarse.mesh.vertices) < 0.6 * len(fine.mesh.vertices)  # about 1 / 1.5 ** 2 of them
    assert coarse.mesh.area == pytest.approx(fine.mesh.area, rel=0.05)
    assert coarse.mass_kg == pytest.approx(fine.mass_kg, rel=0.05)
