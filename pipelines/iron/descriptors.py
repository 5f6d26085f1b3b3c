"""Surface descriptors of the ironing perception (thesis 5.2): normals by radius
PCA, WiLD (eq. 5.4) and the RSD baseline (Marton et al. 2010, as PCL's RSDEstimation).

Points are (N, 3) float metres in one frame; normals are unit vectors oriented towards
``viewpoint`` (the camera, in that frame). No simulator.

WiLD_i = (1/|B_i|) sum_{j in B_i} n_i . n_j = n_i . mean_{j in B_i}(n_j) over the ball B_i of
radius ``radius`` around point i (the point itself included): a ball filter of the normal
field, dotted with the point's own normal. ``method="exact"`` sums the neighbours' normals over
k-d tree ball pairs, in chunks (the reference); ``method="voxel"`` accumulates normals and
counts on a voxel grid and filters them with a ball kernel by FFT (`scipy.signal.fftconvolve`),
each point reading the result trilinearly at its position (approximate: neighbourhoods are
rounded to voxels; how far its thesis-band wrinkle mask is from the exact one's is measured, as
a JSI between the two masks, by `bench/wild.py` on its synthetic million-point cloud and by the
ironing replay's perception trials on their ~42 k-point garment scans, median
``table_7_5.exact_vs_voxel_jsi_median`` in ``reports/iron/metrics.json``; the replay's scans,
not the benchmark's cloud, chose "voxel" as `plan_ironing`'s default: its masks score a higher
JSI against the replay's ground truth than the exact method's, in less time, table 7.5). Normals are
computed the same two ways (exact pairs, or the voxel grid's moments filtered by the
normal-radius ball). The original C++ started its accumulator at +1 by mistake; not here.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from pipelines.planes import check_points

METHODS = ("exact", "voxel")
#: Voxel edge (m) of the approximate method, as a fraction of the WiLD radius.
VOXEL_FRACTION = 1 / 6
CHUNK_PAIRS = 20_000_000  # pairs per chunk of the exact method (memory bound)
#: The voxel method refuses a grid of more cells than this (~160 MB per float64 grid; a garment
#: scan needs ~1e5): a far outlier or an uncropped room would ask for tens of GB.
MAX_VOXELS = 20_000_000
#: ... or of more cells per point than this: the method is for dense scans (a garment scan has
#: ~2 cells per point); on a sparse cloud the exact method is faster and the FFT's cost is waste.
MAX_VOXELS_PER_POINT = 1000
#: Normals cannot be oriented towards a viewpoint that lies (nearly) in the surface: refused when
#: the median |cos| between a point's normal and its direction to the viewpoint is below this
#: (sin 5 deg), e.g. a world-frame cloud of a board whose plane holds the default origin.
MIN_VIEW_COS = 0.087
#: m: the largest radius accepted (a neighbourhood wider than any garment scan is a unit mistake)
MAX_RADIUS = 10.0
#: Normals (and WiLD's balls) are refused when fewer than this share of the points has the
#: neighbours they need within the radius (3 points for a normal, one other point for a WiLD
#: ball): a cloud too sparse for the radius, or not in metres (a scan in millimetres has no
#: neighbour within 2 cm), would come back as all NaN (or, with given normals, all 1: flat).
MIN_NEIGHBOURED_SHARE = 0.5
#: RSD keeps two float64 bins per point and subdivision: (N x nr_subdiv) is refused above
#: this (~320 MB; a 42 k-point scan at PCL's default nr_subdiv = 5 needs 2.1e5).
MAX_RSD_BINS = 20_000_000


def _check_radius(**radii: float) -> None:
    bad = {k: v for k, v in radii.items() if not (np.isfinite(v) and 0 < v <= MAX_RADIUS)}
    if bad:
        raise ValueError(f"{', '.join(bad)} must be finite and > 0 m (at most {MAX_RADIUS} m), "
                         f"got {', '.join(repr(v) for v in bad.values())}")  # fmt: skip


def _check(points, viewpoint, method) -> tuple[np.ndarray, np.ndarray]:
    pts = check_points(points, min_points=3)
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    vp = np.zeros(3) if viewpoint is None else np.asarray(viewpoint, float)
    if vp.shape != (3,) or not np.all(np.isfinite(vp)):
        raise ValueError(f"viewpoint must be a finite (3,) point in metres, got {np.asarray(viewpoint).tolist()}")
    return pts, vp


def _check_normals(point_normals, pts: np.ndarray) -> np.ndarray:
    """Given normals as float64 (N, 3) unit vectors: rows holding NaN stay NaN (undefined, as
    `normals` returns them), the others are normalised; zero-length or infinite rows, another
    shape or a non-real dtype raise ValueError."""
    a = np.asarray(point_normals)
    if a.dtype.kind not in "fiu":
        raise ValueError(f"point_normals must be real (float) vectors (N, 3), got dtype {a.dtype}")
    if a.shape != pts.shape:
        raise ValueError(f"point_normals must be (N, 3) = {pts.shape}, got {a.shape}")
    a = a.astype(np.float64)
    undefined = np.isnan(a).any(axis=1)
    inf = ~undefined & np.isinf(a).any(axis=1)
    scale = np.where(undefined | inf, 1.0, np.abs(a).max(axis=1))  # scaled first: a huge row's norm cannot overflow
    zero = ~undefined & ~inf & ~(scale > 0)
    if inf.any() or zero.any():
        got = ", ".join(f"{int(k.sum())} {w} rows" for k, w in ((zero, "zero-length"), (inf, "inf")) if k.any())
        raise ValueError(f"point_normals must be finite non-zero vectors (normalised here; NaN rows mark undefined normals), "
                         f"got {got} of {len(a)}")  # fmt: skip
    with np.errstate(invalid="ignore"):
        b = a / np.where(scale > 0, scale, 1.0)[:, None]
        return b / np.linalg.norm(b, axis=1, keepdims=True)


def _refuse_sparse(method: str, what: str, name: str, radius: float, have: int, pts: np.ndarray) -> None:
    """ValueError when fewer than `MIN_NEIGHBOURED_SHARE` of the points (``have`` of them) have
    the neighbours ``what`` needs within ``radius`` (argument ``name``)."""
    if have >= MIN_NEIGHBOURED_SHARE * len(pts):
        return
    extent = pts.max(axis=0) - pts.min(axis=0)
    raise ValueError(f"the {method} method found {what} within {name} {radius:g} m for {have} of {len(pts)} points (extent "
                     f"{np.round(extent, 3).tolist()} m; at least {MIN_NEIGHBOURED_SHARE:.0%} must have them): the cloud is too "
                     f"sparse for this radius, or not in metres (millimetres?): give the points in metres, or raise {name}")  # fmt: skip


def _ball_pairs(tree: cKDTree, pts: np.ndarray, radius: float):
    """Yield (i, j) index arrays of every pair closer than ``radius`` (i, j both ways and i = j
    included), chunked over i to bound memory."""
    n = len(pts)
    per_point = float(np.mean(tree.query_ball_point(pts[:: max(1, n // 200)], radius, return_length=True)))
    step = max(1, int(CHUNK_PAIRS / max(per_point, 1.0)))
    for s in range(0, n, step):
        q = cKDTree(pts[s : s + step])
        m = q.sparse_distance_matrix(tree, radius, output_type="coo_matrix")
        yield m.row.astype(np.int64) + s, m.col.astype(np.int64)
        # sparse_distance_matrix drops zero distances: the point itself and duplicates
        yield np.arange(s, min(s + step, n)), np.arange(s, min(s + step, n))


def _orient(normals: np.ndarray, pts: np.ndarray, viewpoint: np.ndarray, strict: bool = True) -> np.ndarray:
    to_view = viewpoint[None, :] - pts
    dist = np.linalg.norm(to_view, axis=1)
    cos = np.abs(np.einsum("ij,ij->i", normals, to_view)) / np.maximum(dist, 1e-12)
    if strict and len(cos) and float(np.median(cos)) < MIN_VIEW_COS:
        raise ValueError(f"viewpoint {viewpoint.tolist()} lies (nearly) in the surface (median |cos| between the normals and "
                         f"the view direction {float(np.median(cos)):.3f} < {MIN_VIEW_COS}): the normals' orientation is "
                         "ambiguous; pass viewpoint= the camera's position in the cloud's frame")  # fmt: skip
    flip = np.einsum("ij,ij->i", normals, to_view) < 0
    normals[flip] *= -1
    return normals


def _normals_from_moments(count: np.ndarray, s1: np.ndarray, s2: np.ndarray) -> np.ndarray:
    """Unit normals (smallest-eigenvalue eigenvectors) of the covariances given by point counts
    (N,), sums (N, 3) and sums of outer products (N, 3, 3); NaN where fewer than 3 points."""
    c = np.maximum(count, 1)[:, None, None]
    mean = s1 / c[:, :, 0]
    cov = s2 / c - mean[:, :, None] * mean[:, None, :]
    _, vec = np.linalg.eigh(cov)
    n = vec[:, :, 0].copy()
    n[count < 3] = np.nan
    return n


def normals(points: np.ndarray, radius: float = 0.02, viewpoint=None, method: str = "exact") -> np.ndarray:
    """(N, 3) unit normals by PCA of the points within ``radius`` (m), oriented towards
    ``viewpoint`` (default the origin, the camera of a camera-frame cloud; a viewpoint in the
    surface's plane is refused, `MIN_VIEW_COS`); NaN rows where a ball holds fewer than 3
    points (refused, ValueError, when that leaves fewer than `MIN_NEIGHBOURED_SHARE` of the
    points a normal: a cloud too sparse for ``radius``, or not in metres)."""
    return _normals(points, radius, viewpoint, method, strict=True)


def _normals(points, radius, viewpoint, method, strict: bool, name: str = "radius") -> np.ndarray:
    """`normals`; ``strict=False`` orients without refusing an ambiguous viewpoint (for RSD,
    which takes normals as lines, so their orientation is moot); ``name`` the radius's
    argument name in messages."""
    pts, vp = _check(points, viewpoint, method)
    _check_radius(**{name: radius})
    if method == "exact":
        tree = cKDTree(pts)
        n = len(pts)
        count = np.zeros(n)
        s1 = np.zeros((n, 3))
        s2 = np.zeros((n, 9))
        for i, j in _ball_pairs(tree, pts, radius):
            count += np.bincount(i, minlength=n)
            p = pts[j]
            for a in range(3):
                s1[:, a] += np.bincount(i, weights=p[:, a], minlength=n)
            outer = (p[:, :, None] * p[:, None, :]).reshape(-1, 9)
            for a in range(9):
                s2[:, a] += np.bincount(i, weights=outer[:, a], minlength=n)
        out = _normals_from_moments(count, s1, s2.reshape(n, 3, 3))
    else:
        grid = _VoxelGrid(pts, radius * VOXEL_FRACTION * 1.5)
        p = pts - grid.origin
        # moments read at the point's voxel: trilinear mixing of neighbouring voxels' moments
        # turned 30% of a tilted plane's edge normals into the plane (measured)
        count = grid.filter(np.ones(len(pts)), radius, interpolate=False)
        s1 = np.stack([grid.filter(p[:, a], radius, interpolate=False) for a in range(3)], axis=1)
        s2 = np.stack([grid.filter(p[:, a] * p[:, b], radius, interpolate=False) for a in range(3) for b in range(3)], axis=1)
        out = _normals_from_moments(np.round(count), s1, s2.reshape(-1, 3, 3))
    ok = np.isfinite(out).all(axis=1)
    _refuse_sparse(method, "the 3 points a normal needs", name, radius, int(ok.sum()), pts)
    out[ok] = _orient(out[ok], pts[ok], vp, strict)
    return out


class _VoxelGrid:
    """Points binned on a regular grid of edge ``voxel`` (m); `filter` sums per-point values
    over a ball around every voxel (FFT convolution) and reads them back at each point's
    position by trilinear interpolation."""

    def __init__(self, pts: np.ndarray, voxel: float):
        self.voxel = voxel
        self.origin = pts.min(axis=0)
        self.coords = (pts - self.origin) / voxel - 0.5  # continuous grid coordinates of the points
        extent = pts.max(axis=0) - self.origin
        cells = float(np.prod(np.floor(extent / voxel) + 1))
        limit = min(MAX_VOXELS, MAX_VOXELS_PER_POINT * len(pts))
        if not cells <= limit:
            raise ValueError(f"the voxel method would need a {cells:.3g}-cell grid for {len(pts)} points (extent "
                             f"{np.round(extent, 3).tolist()} m at {voxel * 1e3:.2f} mm voxels; at most {limit:.3g}: "
                             f"{MAX_VOXELS:.0e} cells, {MAX_VOXELS_PER_POINT} per point): crop the cloud to the garment "
                             "(far outliers stretch the grid), or use method='exact'")  # fmt: skip
        idx = np.floor((pts - self.origin) / voxel).astype(np.int64)
        self.shape = tuple((idx.max(axis=0) + 1).tolist())
        self.flat = np.ravel_multi_index(idx.T, self.shape)

    def filter(self, values: np.ndarray, radius: float, interpolate: bool = True) -> np.ndarray:
        from scipy.signal import fftconvolve

        g = np.bincount(self.flat, weights=values, minlength=int(np.prod(self.shape))).reshape(self.shape)
        r = int(np.floor(radius / self.voxel + 0.5))
        ax = np.arange(-r, r + 1)
        zz, yy, xx = np.meshgrid(ax, ax, ax, indexing="ij")
        ball = ((xx**2 + yy**2 + zz**2) * self.voxel**2 <= radius**2).astype(np.float64)
        from scipy.ndimage import map_coordinates

        out = fftconvolve(g, ball, mode="same")
        if not interpolate:
            return out.ravel()[self.flat]
        # trilinear read at each point's own position (a voxel's value belongs to its centre)
        return map_coordinates(out, self.coords.T, order=1, mode="nearest")


def wild(points: np.ndarray, radius: float = 0.03, normal_radius: float = 0.02, viewpoint=None, method: str = "exact",
         point_normals: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """(N,) WiLD (eq. 5.4) of an (N, 3) cloud in metres: 1 on a plane, lower where the normals
    around a point turn (wrinkles, rims). ``point_normals`` (N, 3) skips the normal estimation
    (radius ``normal_radius``, oriented to ``viewpoint``); given normals are normalised (NaN
    rows: undefined; zero-length or infinite ones are refused). NaN where the normal is
    undefined. A cloud too sparse for the radii, or not in metres, is refused (ValueError) by
    either method: the voxel method's grid would be too large, the exact method's balls empty
    (`MIN_NEIGHBOURED_SHARE`)."""
    pts, vp = _check(points, viewpoint, method)
    _check_radius(radius=radius, normal_radius=normal_radius)
    if point_normals is None:
        nrm = _normals(pts, normal_radius, vp, method, strict=True, name="normal_radius")
    else:
        nrm = _check_normals(point_normals, pts)
    ok = np.isfinite(nrm).all(axis=1)
    n0 = np.where(ok[:, None], nrm, 0.0)
    if method == "exact":
        n = len(pts)
        count = np.zeros(n)
        members = np.zeros(n)
        s = np.zeros((n, 3))
        for i, j in _ball_pairs(cKDTree(pts), pts, radius):
            w = ok[j].astype(float)
            count += np.bincount(i, weights=w, minlength=n)
            members += np.bincount(i, minlength=n)
            for a in range(3):
                s[:, a] += np.bincount(i, weights=n0[j, a], minlength=n)
        _refuse_sparse(method, "another point (a WiLD ball needs one)", "radius", radius, int((members >= 2).sum()), pts)
    else:
        grid = _VoxelGrid(pts, radius * VOXEL_FRACTION)
        count = grid.filter(ok.astype(float), radius)
        s = np.stack([grid.filter(n0[:, a], radius) for a in range(3)], axis=1)
    out = np.einsum("ij,ij->i", n0, s) / np.maximum(count, 1e-12)
    out[~ok] = np.nan
    return out


def rsd(points: np.ndarray, radius: float = 0.03, plane_radius: float = 0.1, normal_radius: float = 0.02, viewpoint=None,
        nr_subdiv: int = 5, point_normals: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Radius-based Surface Descriptor (Marton et al. 2010) as PCL's ``RSDEstimation``:
    (r_min, r_max) (N,) each, metres, capped at ``plane_radius``.

    For each point, its neighbours within ``radius`` are binned by distance into
    ``nr_subdiv`` bins; per bin the smallest and largest angle between the normals (as lines,
    in [0, pi/2]) is kept (the first bin starts at 0, as the query point is its own first
    neighbour); radii are the least-squares fits of d = r alpha through the bin centres,
    capped at ``plane_radius``, corrected by x1.1 (min) and x0.9 (max) as PCL does, and
    swapped if needed. ``point_normals`` as in `wild`. The bins are bounded (`MAX_RSD_BINS`),
    and a cloud too sparse for the radii (or not in metres) is refused, as in `wild`."""
    pts, vp = _check(points, viewpoint, "exact")
    _check_radius(radius=radius, plane_radius=plane_radius, normal_radius=normal_radius)
    if not (isinstance(nr_subdiv, (int, np.integer)) and not isinstance(nr_subdiv, bool) and nr_subdiv >= 1):
        raise ValueError(f"nr_subdiv must be an integer >= 1, got {nr_subdiv!r}")
    n = len(pts)
    if n * int(nr_subdiv) > MAX_RSD_BINS:
        raise ValueError(f"nr_subdiv={int(nr_subdiv)} for {n} points would need {n * int(nr_subdiv):.3g} bins "
                         f"({2 * 8 * n * int(nr_subdiv) / 2**30:.3g} GiB); at most {MAX_RSD_BINS:.0e} (N x nr_subdiv): "
                         "lower nr_subdiv (PCL's default is 5) or subsample the cloud")  # fmt: skip
    nr_subdiv = int(nr_subdiv)
    # RSD takes the angle between normals as lines: their orientation (and so the viewpoint) is moot
    if point_normals is None:
        nrm = _normals(pts, normal_radius, vp, "exact", strict=False, name="normal_radius")
    else:
        nrm = _check_normals(point_normals, pts)
    amin = np.full((n, nr_subdiv), np.inf)
    amax = np.full((n, nr_subdiv), -np.inf)
    amin[:, 0] = amax[:, 0] = 0.0
    tree = cKDTree(pts)
    members = np.zeros(n)
    for i, j in _ball_pairs(tree, pts, radius):
        members += np.bincount(i, minlength=n)
        keep = i != j
        i, j = i[keep], j[keep]
        d = np.linalg.norm(pts[i] - pts[j], axis=1)
        cos = np.clip(np.einsum("ij,ij->i", nrm[i], nrm[j]), -1.0, 1.0)
        ang = np.arccos(cos)
        ang = np.where(ang > np.pi / 2, np.pi - ang, ang)
        b = np.minimum((nr_subdiv * d / radius).astype(np.int64), nr_subdiv - 1)
        flat = i * nr_subdiv + b
        np.minimum.at(amin.reshape(-1), flat, ang)
        np.maximum.at(amax.reshape(-1), flat, ang)
    _refuse_sparse("exact", "another point (RSD's bins need one)", "radius", radius, int((members >= 2).sum()), pts)
    used = amax >= 0
    f = (np.arange(nr_subdiv) + 0.5) * radius / nr_subdiv
    pmin, pmax = np.where(used, amin, 0.0), np.where(used, amax, 0.0)
    a1, b1 = (pmin**2).sum(axis=1), (pmin * f).sum(axis=1)
    a2, b2 = (pmax**2).sum(axis=1), (pmax * f).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        rmin = np.where(a1 == 0, plane_radius, np.minimum(b1 / a1, plane_radius)) * 1.1
        rmax = np.where(a2 == 0, plane_radius, np.minimum(b2 / a2, plane_radius)) * 0.9
    lo, hi = np.minimum(rmin, rmax), np.maximum(rmin, rmax)
    bad = ~np.isfinite(nrm).all(axis=1)
    lo[bad] = hi[bad] = np.nan
    return lo, hi
