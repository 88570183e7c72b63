"""The garment library: category outlines, procedural cloth meshes, fabric parameters, and loading as soft bodies.

Every garment is a single-layer cloth cut from a category-typical 2-D outline (a flat-laid
T-shirt, trousers with two legs, a glove with fingers, ...), sized from per-category
ranges, meshed by resampling the outline, filling a hex grid and keeping the Delaunay
triangles whose centroid lies inside (docs/pybullet_cloth.md: no LGPL ``triangle`` package).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
from matplotlib.path import Path as PolygonPath
from scipy.spatial import Delaunay, cKDTree

from sim.config import GARMENT_CATEGORIES
from sim.textures import PATTERNS, fabric_texture

Outline = np.ndarray  # (N, 2) float metres, counter-clockwise, garment centred near the origin


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _arc(cx: float, cy: float, rx: float, ry: float, a0: float, a1: float, n: int = 10) -> list[tuple[float, float]]:
    t = np.linspace(a0, a1, n)
    return list(zip(cx + rx * np.cos(t), cy + ry * np.sin(t)))


def outline_top(rng: np.random.Generator) -> Outline:
    """A T-shirt laid flat: body, two sleeves angled down, a scooped neck."""
    w, l = _u(rng, 0.44, 0.56), _u(rng, 0.58, 0.72)
    sl, sw = _u(rng, 0.16, 0.24), _u(rng, 0.13, 0.17)
    neck = _u(rng, 0.14, 0.18)
    drop = 0.45 * sl  # sleeves hang down by this much over their length
    ys = l / 2 - 0.03  # shoulder height at the sleeve seam
    pts = [(-w / 2, -l / 2), (w / 2, -l / 2), (w / 2, ys - sw),
           (w / 2 + sl, ys - sw - drop + 0.02), (w / 2 + sl, ys - drop + 0.02), (w / 2, ys), (neck / 2, l / 2)]
    pts += _arc(0.0, l / 2, neck / 2, 0.05, 0.0, -np.pi, 8)[1:-1]
    pts += [(-neck / 2, l / 2), (-w / 2, ys), (-w / 2 - sl, ys - drop + 0.02), (-w / 2 - sl, ys - sw - drop + 0.02),
            (-w / 2, ys - sw)]
    return np.array(pts)


def outline_trousers(rng: np.random.Generator) -> Outline:
    """Trousers laid flat: waistband, two legs tapering to the hems, the crotch gap between them."""
    waist, length = _u(rng, 0.36, 0.44), _u(rng, 0.85, 1.0)
    hem, rise = _u(rng, 0.15, 0.2), _u(rng, 0.26, 0.32)
    gap = _u(rng, 0.08, 0.14)  # between the hems
    top, bottom = length / 2, -length / 2
    pts = [(-waist / 2, top), (-waist / 2 - 0.02, top - rise), (-gap / 2 - hem, bottom), (-gap / 2, bottom),
           (0.0, top - rise), (gap / 2, bottom), (gap / 2 + hem, bottom), (waist / 2 + 0.02, top - rise),
           (waist / 2, top)]
    return np.array(pts[::-1])


def outline_brief(rng: np.random.Generator) -> Outline:
    """Briefs laid flat: waistband, leg openings curving in to a narrow gusset."""
    w, h = _u(rng, 0.26, 0.34), _u(rng, 0.2, 0.26)
    gusset = _u(rng, 0.07, 0.1)
    pts = [(w / 2, h / 2), (-w / 2, h / 2), (-w / 2, h / 2 - 0.05)]
    pts += _arc(-gusset / 2 - (w - gusset) / 2, -h / 2, (w - gusset) / 2, h - 0.05, np.pi / 2, 0.0, 10)[1:-1]
    pts += [(-gusset / 2, -h / 2), (gusset / 2, -h / 2)]
    pts += _arc(gusset / 2 + (w - gusset) / 2, -h / 2, (w - gusset) / 2, h - 0.05, np.pi, np.pi / 2, 10)[1:-1]
    pts += [(w / 2, h / 2 - 0.05)]
    return np.array(pts[::-1])


def outline_skirt(rng: np.random.Generator) -> Outline:
    """An A-line skirt laid flat: narrow waist, flared and slightly curved hem."""
    waist, hem, length = _u(rng, 0.3, 0.38), _u(rng, 0.5, 0.66), _u(rng, 0.42, 0.56)
    pts = [(-waist / 2, length / 2)]
    t = np.linspace(0, 1, 12)
    pts += [(-hem / 2 + hem * s, -length / 2 - 0.04 * np.sin(np.pi * s)) for s in t]
    pts += [(waist / 2, length / 2)]
    return np.array(pts)


def outline_sock(rng: np.random.Generator) -> Outline:
    """A sock laid flat: the leg tube turning into the foot, rounded heel and toe."""
    w, leg, foot = _u(rng, 0.08, 0.1), _u(rng, 0.16, 0.24), _u(rng, 0.18, 0.24)
    top = leg
    pts = [(-w / 2, top), (-w / 2, 0.0)]
    pts += _arc(-w / 2 + w / 2, 0.0, w / 2, w / 2, np.pi, 1.5 * np.pi, 5)[1:]  # heel
    pts += [(foot - w / 2, -w / 2)]
    pts += _arc(foot - w / 2, 0.0, w / 2, w / 2, -0.5 * np.pi, 0.5 * np.pi, 7)[1:-1]  # toe
    pts += [(foot - w / 2, w / 2), (w / 2, w / 2), (w / 2, top)]
    out = np.array(pts)
    return out - out.mean(axis=0)


def outline_glove(rng: np.random.Generator) -> Outline:
    """A glove laid flat: cuff, palm, four fingers and a thumb splayed to the side."""
    palm_w, palm_h, cuff = _u(rng, 0.09, 0.11), _u(rng, 0.09, 0.11), _u(rng, 0.05, 0.08)
    fw = palm_w / 4
    lengths = [_u(rng, 0.055, 0.065), _u(rng, 0.07, 0.08), _u(rng, 0.065, 0.075), _u(rng, 0.05, 0.06)]
    pts = [(-palm_w / 2 + 0.005, -cuff), (palm_w / 2 - 0.005, -cuff), (palm_w / 2, palm_h * 0.35),
           (palm_w / 2 + 0.045, palm_h * 0.6), (palm_w / 2 + 0.05, palm_h * 0.6 + 0.022), (palm_w / 2, palm_h * 0.75)]
    for i in range(3, -1, -1):  # fingers, right to left, each a rounded tab
        x0 = -palm_w / 2 + i * fw
        pts += [(x0 + fw, palm_h), (x0 + fw, palm_h + lengths[i] - fw / 2)]
        pts += _arc(x0 + fw / 2, palm_h + lengths[i] - fw / 2, fw / 2, fw / 2, 0.0, np.pi, 5)[1:-1]
        pts += [(x0, palm_h + lengths[i] - fw / 2), (x0, palm_h)]
    out = np.array(pts)
    # Drop repeated points where neighbouring fingers share a base corner.
    keep = np.r_[True, np.linalg.norm(np.diff(out, axis=0), axis=1) > 1e-6]
    out = out[keep]
    return out - out.mean(axis=0)


def outline_hat(rng: np.random.Generator) -> Outline:
    """A beanie laid flat: a turned-up cuff band under a rounded crown."""
    w, h, band = _u(rng, 0.2, 0.25), _u(rng, 0.2, 0.26), _u(rng, 0.05, 0.07)
    pts = [(-w / 2 - 0.01, 0.0), (w / 2 + 0.01, 0.0), (w / 2 + 0.01, band), (w / 2, band)]
    pts += _arc(0.0, band, w / 2, h - band, 0.0, np.pi, 14)[1:-1]
    pts += [(-w / 2, band), (-w / 2 - 0.01, band)]
    out = np.array(pts)
    return out - out.mean(axis=0)


def outline_tie(rng: np.random.Generator) -> Outline:
    """A necktie laid out: pointed wide blade tapering to the narrow neck end."""
    length, blade, neck = _u(rng, 0.85, 1.0), _u(rng, 0.075, 0.09), _u(rng, 0.035, 0.045)
    point = blade * 0.5
    pts = [(0.0, -length / 2), (blade / 2, -length / 2 + point), (neck / 2, length / 2 - neck / 2),
           (0.0, length / 2), (-neck / 2, length / 2 - neck / 2), (-blade / 2, -length / 2 + point)]
    return np.array(pts)


def outline_scarf(rng: np.random.Generator) -> Outline:
    """A long rectangular scarf with fringed (zig-zag) ends."""
    w, length = _u(rng, 0.16, 0.22), _u(rng, 0.9, 1.1)
    teeth = 4
    xs = np.linspace(w / 2, -w / 2, 2 * teeth + 1)
    top = [(x, length / 2 + (0.025 if i % 2 else 0.0)) for i, x in enumerate(xs)]
    bottom = [(x, -length / 2 - (0.025 if i % 2 else 0.0)) for i, x in enumerate(xs[::-1])]
    return np.array(bottom + top)


@dataclass(frozen=True)
class GarmentSpec:
    """Category-typical shape and fabric; ranges are sampled per garment."""
    category: str
    outline: Callable[[np.random.Generator], Outline]
    spacing_m: float  # mesh edge length: fine enough for the narrowest feature, coarse enough to settle fast
    areal_density: tuple[float, float]  # kg/m^2 of the fabric (jersey ~0.18, denim ~0.35)
    elastic_stiffness: tuple[float, float]  # PyBullet mass-spring stretch stiffness
    bending_stiffness: tuple[float, float]  # PyBullet bending-spring stiffness
    damping: float = 0.1
    friction: tuple[float, float] = (0.6, 0.9)
    patterns: tuple[float, ...] = (0.4, 0.25, 0.15, 0.2)  # probabilities of PATTERNS
    min_mass_kg: float = 0.05  # simulation floor: below ~50 g, cloth-cloth contact explodes (measured)


GARMENT_SPECS: dict[str, GarmentSpec] = {s.category: s for s in (
    GarmentSpec("top", outline_top, 0.055, (0.15, 0.22), (30, 50), (0.5, 2.0)),
    GarmentSpec("trousers", outline_trousers, 0.06, (0.3, 0.4), (40, 60), (2.0, 5.0), patterns=(0.7, 0.1, 0.1, 0.1)),
    GarmentSpec("brief", outline_brief, 0.028, (0.15, 0.2), (20, 35), (0.3, 1.0)),
    GarmentSpec("skirt", outline_skirt, 0.05, (0.15, 0.3), (30, 50), (0.5, 2.0)),
    GarmentSpec("sock", outline_sock, 0.022, (0.25, 0.35), (20, 35), (0.5, 1.5), patterns=(0.4, 0.3, 0.0, 0.3)),
    GarmentSpec("glove", outline_glove, 0.016, (0.3, 0.45), (15, 25), (0.5, 1.5), patterns=(0.6, 0.0, 0.1, 0.3)),
    GarmentSpec("hat", outline_hat, 0.025, (0.3, 0.45), (20, 35), (1.0, 3.0), patterns=(0.4, 0.3, 0.0, 0.3)),
    GarmentSpec("tie", outline_tie, 0.026, (0.15, 0.25), (25, 40), (1.0, 3.0), patterns=(0.4, 0.4, 0.2, 0.0)),
    GarmentSpec("scarf", outline_scarf, 0.045, (0.2, 0.35), (30, 50), (0.5, 2.0), patterns=(0.2, 0.3, 0.3, 0.2)),
)}
# Mass-spring cloth is stable at dt = 1/240 s while stiffness / (mass per vertex) stays below
# about 1.2e5 (measured: a 150-vertex glove of 20 g explodes at stiffness 50, rests at 20).
# The bound scales with 1/dt^2. Sampled stiffness is capped by it, so light, finely meshed
# garments stay stable without a category-specific hack.
STIFFNESS_PER_NODE_MASS = 1.2e5


def stable_stiffness(stiffness: float, mass_kg: float, vertices: int, dt: float) -> float:
    """The sampled spring stiffness, capped at the stability bound for this node mass and time step."""
    bound = STIFFNESS_PER_NODE_MASS * (mass_kg / vertices) * (1.0 / 240.0 / dt) ** 2
    return float(min(stiffness, bound))


assert tuple(GARMENT_SPECS) == GARMENT_CATEGORIES, "every category needs exactly one spec"


@dataclass
class ClothMesh:
    """A flat triangle mesh in the garment's plane (z = 0) with UVs over its bounding box."""
    vertices: np.ndarray  # (V, 3) float metres
    uvs: np.ndarray  # (V, 2) in [0, 1]
    faces: np.ndarray  # (F, 3) int vertex indices

    @property
    def area(self) -> float:
        a, b, c = (self.vertices[self.faces[:, i]] for i in range(3))
        return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())

    def write_obj(self, path: Path) -> Path:
        """Wavefront OBJ with ``vt`` lines: PyBullet reads the UVs from them for textures."""
        lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in self.vertices]
        lines += [f"vt {u:.6f} {v:.6f}" for u, v in self.uvs]
        lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in self.faces + 1]
        path.write_text("\n".join(lines) + "\n")
        return path


def mesh_edges(faces: np.ndarray) -> np.ndarray:
    """(E, 2) the triangle mesh's distinct edges, lower vertex index first."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0)


def edges_through(vertices_a: np.ndarray, faces_a: np.ndarray, vertices_b: np.ndarray, faces_b: np.ndarray) -> int:
    """How many edges of mesh a pass through a triangle of mesh b (segment-triangle intersection).

    Two cloths resting on each other, however closely, cross nowhere; a cloth that has gone
    through another (simulated cloth can, where its contact misses) crosses along a curve, and
    lifting one then lifts the other, as no real garment would.
    """
    edges = mesh_edges(faces_a)
    p0, p1 = vertices_a[edges[:, 0]], vertices_a[edges[:, 1]]
    t0, t1, t2 = (vertices_b[faces_b[:, i]] for i in range(3))
    lo_e, hi_e = np.minimum(p0, p1), np.maximum(p0, p1)
    lo_t, hi_t = np.minimum(np.minimum(t0, t1), t2), np.maximum(np.maximum(t0, t1), t2)
    ei, ti = np.nonzero(np.all((lo_e[:, None] <= hi_t[None]) & (lo_t[None] <= hi_e[:, None]), axis=2))
    if len(ei) == 0:
        return 0
    # Moller-Trumbore on the pairs whose boxes overlap: the segment p0 + s (p1 - p0), s in [0, 1].
    d, o, a = p1[ei] - p0[ei], p0[ei], t0[ti]
    e1, e2 = t1[ti] - a, t2[ti] - a
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = np.abs(det) > 1e-12
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
    tv = o - a
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    v = np.einsum("ij,ij->i", d, qv) * inv
    s = np.einsum("ij,ij->i", e2, qv) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (s >= 0) & (s <= 1)
    return int(len(np.unique(ei[hit])))


def cloths_crossing(vertices_a: np.ndarray, faces_a: np.ndarray, vertices_b: np.ndarray, faces_b: np.ndarray) -> int:
    """Edges of either cloth passing through the other's triangles: 0 for cloths that do not interpenetrate."""
    return (edges_through(vertices_a, faces_a, vertices_b, faces_b)
            + edges_through(vertices_b, faces_b, vertices_a, faces_a))


def _resample_closed(outline: Outline, spacing: float) -> np.ndarray:
    """Points every ``spacing`` metres along the closed polygon, corners kept."""
    out = []
    n = len(outline)
    for i in range(n):
        a, b = outline[i], outline[(i + 1) % n]
        seg = np.linalg.norm(b - a)
        k = max(1, int(np.ceil(seg / spacing)))
        out.extend(a + (b - a) * t for t in np.arange(k) / k)
    return np.array(out)


def _merge_close(points: np.ndarray, min_distance: float) -> np.ndarray:
    """Drop points closer than ``min_distance`` to an earlier one.

    Near-coincident vertices (outline corners a hair apart) make sliver triangles, and
    PyBullet's soft-body loader hangs on such meshes.
    """
    tree = cKDTree(points)
    drop = set()
    for i, j in sorted(tree.query_pairs(min_distance)):
        if i not in drop:
            drop.add(j)
    return points[[k for k in range(len(points)) if k not in drop]]


def mesh_outline(outline: Outline, spacing: float) -> ClothMesh:
    """Triangulate the interior of a simple polygon at roughly ``spacing`` edge length."""
    polygon = PolygonPath(outline)
    boundary = _resample_closed(outline, spacing)
    lo, hi = outline.min(axis=0), outline.max(axis=0)
    row_h = spacing * np.sqrt(3) / 2
    grid = []
    for j, y in enumerate(np.arange(lo[1], hi[1] + row_h, row_h)):
        xs = np.arange(lo[0], hi[0] + spacing, spacing) + (spacing / 2 if j % 2 else 0.0)
        grid.extend((x, y) for x in xs)
    grid = np.array(grid)
    inside = polygon.contains_points(grid, radius=-1e-9)
    grid = grid[inside]
    # Interior points too close to the boundary make slivers.
    if len(grid):
        d = np.min(np.linalg.norm(grid[:, None, :] - boundary[None, :, :], axis=2), axis=1)
        grid = grid[d > 0.5 * spacing]
    points = _merge_close(np.vstack([boundary, grid]), 0.35 * spacing)
    tri = Delaunay(points).simplices
    centroids = points[tri].mean(axis=1)
    tri = tri[polygon.contains_points(centroids)]
    a, b, c = (points[tri[:, i]] for i in range(3))
    area = 0.5 * np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    tri = tri[area > 0.02 * spacing ** 2]
    used = np.unique(tri)
    remap = -np.ones(len(points), dtype=np.int64)
    remap[used] = np.arange(len(used))
    points = points[used]
    faces = remap[tri]
    # Consistent counter-clockwise winding so normals face +z before the drop.
    a, b, c = (points[faces[:, i]] for i in range(3))
    cw = ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])) < 0
    faces[cw] = faces[cw][:, [0, 2, 1]]
    span = np.maximum(points.max(axis=0) - points.min(axis=0), 1e-9)
    uvs = (points - points.min(axis=0)) / span
    vertices = np.column_stack([points, np.zeros(len(points))])
    return ClothMesh(vertices=vertices, uvs=uvs, faces=faces)


@dataclass
class GarmentSample:
    """One garment drawn from the library: its mesh, fabric and look (no PyBullet state)."""
    category: str
    mesh: ClothMesh
    mass_kg: float
    elastic_stiffness: float
    bending_stiffness: float
    damping: float
    friction: float
    pattern: str
    texture: np.ndarray = field(repr=False)  # (T, T, 3) uint8

    def metadata(self) -> dict:
        return {"category": self.category, "vertices": int(len(self.mesh.vertices)),
                "area_m2": round(self.mesh.area, 5), "mass_kg": round(self.mass_kg, 5),
                "elastic_stiffness": round(self.elastic_stiffness, 3),
                "bending_stiffness": round(self.bending_stiffness, 3), "friction": round(self.friction, 3),
                "pattern": self.pattern}


def sample_garment(category: str, rng: np.random.Generator, patterns: list[str] | None = None,
                   saturation: tuple[float, float] = (0.25, 0.9),
                   value: tuple[float, float] = (0.25, 0.95), spacing_scale: float = 1.0) -> GarmentSample:
    """Draw a garment of ``category``: outline size, fabric parameters, pattern and colours.

    ``patterns`` (any of ``ALL_PATTERNS``) replaces the category's own pattern mix with a uniform
    draw; ``saturation`` and ``value`` bound the HSV colours of the fabric; ``spacing_scale``
    multiplies the category's mesh edge length (``scene.mesh_spacing_scale``).
    """
    if category not in GARMENT_SPECS:
        raise ValueError(f"unknown garment category '{category}'; allowed: {list(GARMENT_CATEGORIES)}")
    spec = GARMENT_SPECS[category]
    mesh = mesh_outline(spec.outline(rng), spec.spacing_m * spacing_scale)
    if patterns:
        pattern = str(rng.choice(patterns))
    else:
        pattern = str(rng.choice(PATTERNS, p=np.array(spec.patterns) / sum(spec.patterns)))
    extent = float(np.max(mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)))
    # Pattern period in metres (2-6 cm), converted to texture pixels over the garment's extent.
    tex_size = 128
    period_px = rng.uniform(0.02, 0.06) / extent * tex_size
    return GarmentSample(
        category=category, mesh=mesh,
        mass_kg=max(spec.min_mass_kg, mesh.area * rng.uniform(*spec.areal_density)),
        elastic_stiffness=rng.uniform(*spec.elastic_stiffness),
        bending_stiffness=rng.uniform(*spec.bending_stiffness),
        damping=spec.damping, friction=rng.uniform(*spec.friction), pattern=pattern,
        texture=fabric_texture(rng, pattern, tex_size, period_px=max(period_px, 3.0),
                               saturation=saturation, value=value),
    )


def fold_vertices(vertices: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Fold the flat garment about a random line through it by 60-160 degrees (an isometry).

    The rest shape stays flat; only the starting pose is folded, so the garment settles
    with a real fold and the wrinkles around it.
    """
    xy = vertices[:, :2]
    angle = rng.uniform(0, np.pi)
    normal = np.array([np.cos(angle), np.sin(angle)])
    offset = rng.uniform(-0.3, 0.3) * np.ptp(xy @ normal)
    signed = xy @ normal - (np.median(xy @ normal) + offset)
    fold = rng.uniform(np.deg2rad(60), np.deg2rad(160))
    out = vertices.copy()
    moving = signed > 0
    # Rotate the moving side about the fold line: distance along the normal goes into z.
    out[moving, 0:2] = xy[moving] - np.outer(signed[moving] * (1 - np.cos(fold)), normal)
    out[moving, 2] = vertices[moving, 2] + signed[moving] * np.sin(fold)
    return out
