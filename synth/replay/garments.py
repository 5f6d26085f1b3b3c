"""The six garment categories of the thesis's unfolding experiments (7.2: skirt, jacket, pants,
polo, robe, hoodie) as parametric flat outlines with random proportions, meshed for PyBullet
cloth with Shewchuk's Triangle (the ``triangle`` package: constrained quality Delaunay).

Garment frame: the flat garment on the table, metres, x across (sleeves, legs side by side),
y along its length (collar or waist at +y), z up, centred on its bounding box.

Each category has a colour range (HSV, as OpenCV: H 0-180, S and V 0-255). The hoodie's is
dark and unsaturated (V 25-65, S <= 60), as the thesis describes its hoodie: the colour
segmentation's failure on it (Otsu on S and V keeps high S and low V) is built in by this
choice of range, a reproduction of the thesis's setting rather than a finding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CATEGORIES = ("skirt", "jacket", "pants", "polo", "robe", "hoodie")

#: (low, high) uniform ranges of each category's proportions (m, rad).
PROPORTIONS: dict[str, dict[str, tuple[float, float]]] = {
    "skirt": {"waist": (0.15, 0.20), "hem": (0.24, 0.32), "length": (0.40, 0.60)},
    "pants": {"waist": (0.18, 0.22), "length": (0.80, 1.00), "rise": (0.24, 0.30), "hem": (0.09, 0.12), "gap": (0.03, 0.07)},
    "polo": {"body": (0.22, 0.27), "length": (0.62, 0.74), "neck": (0.07, 0.09), "sleeve": (0.14, 0.20),
             "cuff": (0.13, 0.16), "angle": (0.35, 0.60), "hem_flare": (1.0, 1.05)},
    "jacket": {"body": (0.25, 0.30), "length": (0.62, 0.72), "neck": (0.08, 0.10), "sleeve": (0.42, 0.52),
               "cuff": (0.10, 0.13), "angle": (0.55, 0.80), "hem_flare": (1.0, 1.05)},
    "robe": {"body": (0.27, 0.32), "length": (0.95, 1.10), "neck": (0.08, 0.10), "sleeve": (0.42, 0.50),
             "cuff": (0.14, 0.18), "angle": (0.60, 0.85), "hem_flare": (1.05, 1.20)},
    "hoodie": {"body": (0.26, 0.30), "length": (0.62, 0.70), "neck": (0.09, 0.11), "sleeve": (0.42, 0.52),
               "cuff": (0.10, 0.12), "angle": (0.55, 0.80), "hem_flare": (1.0, 1.02), "hood": (0.22, 0.28)},
}

#: (low, high) HSV per category (OpenCV ranges).
COLOURS: dict[str, tuple[tuple[int, int, int], tuple[int, int, int]]] = {
    "skirt": ((0, 150, 120), (10, 230, 210)),  # reds
    "jacket": ((100, 140, 90), (120, 230, 190)),  # blues
    "pants": ((15, 90, 90), (25, 170, 170)),  # khaki
    "polo": ((40, 130, 110), (75, 220, 200)),  # greens
    "robe": ((140, 90, 140), (170, 170, 220)),  # pinks and purples
    "hoodie": ((0, 0, 25), (180, 60, 65)),  # dark greys, near black
}


@dataclass
class Garment:
    """A drawn garment: ``outline`` (P, 2) counter-clockwise polygon (garment frame, m),
    ``vertices`` (V, 2) and ``triangles`` (T, 3) of its mesh, ``colour`` RGB uint8,
    ``params`` the drawn proportions."""

    category: str
    outline: np.ndarray
    vertices: np.ndarray
    triangles: np.ndarray
    colour: np.ndarray
    params: dict[str, float]

    @property
    def area(self) -> float:
        """Flat area (m^2) of the outline."""
        x, y = self.outline[:, 0], self.outline[:, 1]
        return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _ccw(poly: np.ndarray) -> np.ndarray:
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    return poly if area > 0 else poly[::-1]


def _simple(poly: np.ndarray) -> bool:
    """No two non-adjacent edges of the closed polygon intersect (Triangle crashes on them)."""
    n = len(poly)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        others = [j for j in range(n) if j not in (i, (i - 1) % n, (i + 1) % n)]
        for j in others:
            c, d = poly[j], poly[(j + 1) % n]
            if _segments_cross(a, b, c, d):
                return False
    return True


def _segments_cross(a, b, c, d) -> bool:
    def orient(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    return orient(a, b, c) * orient(a, b, d) < 0 and orient(c, d, a) * orient(c, d, b) < 0


def _symmetric(top: tuple[float, float], right: list[tuple[float, float]], bottom: tuple[float, float]) -> np.ndarray:
    """A left-right symmetric outline: the top centre point, the right half listed downwards,
    the bottom centre point, then the right half mirrored, listed upwards."""
    r = np.array(right, float)
    return np.vstack([top, r, bottom, r[::-1] * [-1, 1]])


def skirt(p: dict[str, float]) -> np.ndarray:
    a, b, L = p["waist"], p["hem"], p["length"]
    return np.array([[a, L], [b, 0.0], [-b, 0.0], [-a, L]])


def pants(p: dict[str, float]) -> np.ndarray:
    a, L, r, hw, g = p["waist"], p["length"], p["rise"], p["hem"], p["gap"]
    return np.array([[a, L], [g / 2 + hw, 0], [g / 2, 0], [0, L - r], [-g / 2, 0], [-(g / 2 + hw), 0], [-a, L]])


def top(p: dict[str, float], hood: float = 0.0) -> np.ndarray:
    """Shirt-like outline (polo, jacket, robe, hoodie): body, two sleeves at ``angle`` below
    the horizontal, a neck notch or, with ``hood`` > 0, a hood of that height."""
    bw, L, nw, sl, cw, ang, flare = (p[k] for k in ("body", "length", "neck", "sleeve", "cuff", "angle", "hem_flare"))
    shoulder = np.array([bw, L - 0.04])
    d = np.array([np.cos(ang), -np.sin(ang)])
    n = np.array([-np.sin(ang), -np.cos(ang)])  # across the sleeve, towards the armpit side
    cuff_top = shoulder + sl * d
    cuff_bottom = cuff_top + cw * n
    root = 1.35 * cw
    armpit = np.array([bw, max(L - 0.04 - root / np.cos(ang), 0.3 * L)])
    right: list[tuple[float, float]] = []
    if hood > 0:
        ts = np.linspace(0.0, np.pi / 2, 6)
        right += [(nw * 1.4 * np.sin(t), L + hood * np.cos(t)) for t in ts[1:-1]]
        right += [(nw * 1.4, L)]
    else:
        right += [(nw * 0.5, L - 0.06), (nw, L)]
    right += [tuple(shoulder), tuple(cuff_top), tuple(cuff_bottom), tuple(armpit), (bw * flare, 0.0)]
    return _symmetric((0.0, L + hood) if hood > 0 else (0.0, L - 0.08), right, (0.0, 0.0))


def outline(category: str, p: dict[str, float]) -> np.ndarray:
    if category == "skirt":
        poly = skirt(p)
    elif category == "pants":
        poly = pants(p)
    elif category in ("polo", "jacket", "robe"):
        poly = top(p)
    elif category == "hoodie":
        poly = top(p, hood=p["hood"])
    else:
        raise ValueError(f"category must be one of {CATEGORIES}, got {category!r}")
    poly = _ccw(np.asarray(poly, float))
    if not _simple(poly):
        raise ValueError(f"the {category} outline drawn from {p} intersects itself")
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    return poly - (lo + hi) / 2


def mesh_outline(poly: np.ndarray, max_edge: float) -> tuple[np.ndarray, np.ndarray]:
    """Quality triangle mesh of a polygon (Triangle, minimum angle 30 degrees, area bound from
    ``max_edge`` m): (V, 2) vertices and (T, 3) counter-clockwise triangles."""
    import triangle

    n = len(poly)
    # split the outline's long edges so that boundary segments are no longer than max_edge
    pts: list[np.ndarray] = []
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        k = max(1, int(np.ceil(np.linalg.norm(b - a) / max_edge)))
        pts += [a + (b - a) * j / k for j in range(k)]
    v = np.array(pts)
    seg = np.c_[np.arange(len(v)), (np.arange(len(v)) + 1) % len(v)]
    area = np.sqrt(3) / 4 * max_edge**2
    out = triangle.triangulate({"vertices": v, "segments": seg}, f"pq30a{area:.8f}Q")
    verts, tris = np.asarray(out["vertices"], float), np.asarray(out["triangles"], np.int64)
    return verts, _ccw_triangles(verts, tris)


def _ccw_triangles(verts: np.ndarray, tris: np.ndarray) -> np.ndarray:
    e1, e2 = verts[tris[:, 1]] - verts[tris[:, 0]], verts[tris[:, 2]] - verts[tris[:, 0]]
    flip = (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) < 0
    tris[flip] = tris[flip][:, ::-1]
    return tris


def refine_near(verts: np.ndarray, tris: np.ndarray, distance, fine_edge: float, band: float, max_edge: float,
                rounds: int = 8) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Refine a Triangle mesh (`mesh_outline`) where ``distance`` ((N, 2) points -> (N,) m) is
    small: elements of ``fine_edge`` m whose centroid lies within ``band`` m, growing by the distance
    beyond it up to ``max_edge`` (minimum angle 30 degrees kept; the boundary kept as segments).
    Returns (V, 2) vertices and (T, 3) counter-clockwise triangles."""
    import triangle

    if not 0 < fine_edge <= max_edge:
        raise ValueError(f"fine_edge must be in (0, max_edge = {max_edge}] m, got {fine_edge!r}")
    if band < 0:
        raise ValueError(f"band must be >= 0 m, got {band!r}")
    v, t = np.asarray(verts, float), np.asarray(tris, np.int64)
    for _ in range(rounds):
        d = np.asarray(distance(v[t].mean(axis=1)), float)
        edge = np.clip(fine_edge + (d - band), fine_edge, max_edge)
        bound = np.sqrt(3) / 4 * edge**2
        e1, e2 = v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]
        if (0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) <= 1.05 * bound).all():
            break
        e = np.sort(np.r_[t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]], axis=1)
        uniq, count = np.unique(e, axis=0, return_counts=True)
        seg = uniq[count == 1]  # the boundary: kept as segments, so a concave outline stays concave
        out = triangle.triangulate({"vertices": v, "triangles": t, "segments": seg, "triangle_max_area": bound}, "rpq30aQ")
        v, t = np.asarray(out["vertices"], float), np.asarray(out["triangles"], np.int64)
    return v, _ccw_triangles(v, t)


def hsv_to_rgb(hsv: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.cvtColor(np.asarray(hsv, np.uint8).reshape(1, 1, 3), cv2.COLOR_HSV2RGB).reshape(3)


def draw_garment(category: str, rng: np.random.Generator, max_edge: float = 0.035) -> Garment:
    """A random garment of ``category``: proportions uniform in `PROPORTIONS`, colour uniform
    in `COLOURS`, meshed at ``max_edge`` m."""
    if category not in CATEGORIES:
        raise ValueError(f"category must be one of {CATEGORIES}, got {category!r}")
    p = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in PROPORTIONS[category].items()}
    poly = outline(category, p)
    verts, tris = mesh_outline(poly, max_edge)
    lo, hi = COLOURS[category]
    hsv = [int(rng.integers(a, b + 1)) for a, b in zip(lo, hi)]
    return Garment(category, poly, verts, tris, hsv_to_rgb(np.array(hsv)), p)
