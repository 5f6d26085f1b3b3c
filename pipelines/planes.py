"""Point-cloud primitives the unfolding and ironing pipelines share: voxel down-sampling,
RANSAC planes (scikit-image's `ransac` with a plane model), Euclidean clustering (SciPy's
k-d tree and connected components, PCL's EuclideanClusterExtraction semantics) and the
table frame of a fitted plane.

Points are (N, 3) float metres in whatever frame the caller uses (camera, robot base, world);
a plane is ``n . p + d = 0`` with ``|n| = 1``. No simulator is needed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree


def check_points(points: np.ndarray, name: str = "points", min_points: int = 1) -> np.ndarray:
    """``points`` as float64 (N, 3) with finite values, or a ValueError naming what came."""
    a = np.asarray(points)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must be an (N, 3) array of metres, got shape {a.shape}")
    if not np.issubdtype(a.dtype, np.floating):
        raise ValueError(f"{name} must be a float array, got dtype {a.dtype}")
    if len(a) < min_points:
        raise ValueError(f"{name} must hold at least {min_points} points, got {len(a)}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite; {int((~np.isfinite(a)).any(axis=1).sum())} of {len(a)} rows hold NaN or inf")
    return a.astype(np.float64, copy=False)


def check_real(value, name: str, low: float, high: float, unit: str, low_open: bool = True) -> float:
    """``value`` as a float when it is a real number (not a bool, a string or an array) in
    (``low``, ``high``] (``[low, high]`` with ``low_open=False``), or a ValueError naming
    ``name``, the range and what came."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
    v = float(value) if ok else float("nan")
    if not (np.isfinite(v) and (v > low if low_open else v >= low) and v <= high):
        raise ValueError(f"{name} must be {'>' if low_open else '>='} {low:g} {unit} (a real number, at most {high:g} {unit}), "
                         f"got {value!r}")  # fmt: skip
    return v


def check_direction(value, name: str = "up") -> np.ndarray:
    """``value`` as a unit float64 (3,) vector when it is a finite non-zero real 3-vector, or a
    ValueError naming ``name`` and what came."""
    a = np.asarray(value)
    v = a.astype(np.float64) if a.dtype.kind in "fiu" and a.shape == (3,) else np.zeros(3)
    if not (np.isfinite(v).all() and v.any()):
        raise ValueError(f"{name} must be a finite non-zero (3,) direction, got {a.tolist() if a.size <= 10 else a.shape} "
                         f"(dtype {a.dtype})")  # fmt: skip
    v = v / np.abs(v).max()  # first: a huge vector's norm cannot overflow
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class Plane:
    """``normal . p + offset = 0``; ``normal`` is a unit vector."""

    normal: np.ndarray
    offset: float

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m) of (N, 3) points, positive on the side ``normal`` points to."""
        return points @ self.normal + self.offset

    def flipped_towards(self, direction: np.ndarray) -> Plane:
        """The same plane with its normal on the side of ``direction``."""
        return self if float(self.normal @ direction) >= 0 else Plane(-self.normal, -self.offset)


class PlaneModel:
    """A plane for `skimage.measure.ransac`: least squares (SVD) through the samples;
    residuals are point-to-plane distances."""

    def __init__(self, normal: np.ndarray | None = None, offset: float = 0.0):
        self.normal, self.offset = normal, offset

    @classmethod
    def from_estimate(cls, data: np.ndarray) -> PlaneModel:
        c = data.mean(axis=0)
        _, s, vt = np.linalg.svd(data - c, full_matrices=False)
        if len(s) < 2 or s[1] < 1e-12:  # collinear samples define no plane
            return _Failed()
        n = vt[-1]
        return cls(n, -float(n @ c))

    def __bool__(self) -> bool:
        return self.normal is not None

    def residuals(self, data: np.ndarray) -> np.ndarray:
        return np.abs(data @ self.normal + self.offset)


class _Failed(PlaneModel):
    def __bool__(self) -> bool:
        return False


def fit_plane(points: np.ndarray, threshold: float, max_trials: int = 500, seed: int = 0) -> tuple[Plane, np.ndarray]:
    """RANSAC plane through (N, 3) points (m), inlier threshold in metres; returns the plane
    refitted to its inliers and the (N,) inlier mask. Deterministic for a given ``seed``."""
    from skimage.measure import ransac

    pts = check_points(points, min_points=3)
    model, inliers = ransac(pts, PlaneModel, min_samples=3, residual_threshold=threshold, max_trials=max_trials, rng=seed)
    if not model or inliers is None or inliers.sum() < 3:
        raise ValueError(f"no plane found among {len(pts)} points at threshold {threshold} m")
    return Plane(np.asarray(model.normal, float), float(model.offset)), np.asarray(inliers, bool)


def voxel_indices(points: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """Group points by voxel: (index of the first point of each voxel, voxel id of every
    point). The first point in input order represents its voxel (deterministic); voxels are
    numbered in the lexicographic order of their integer (x, y, z) cells. ``points`` (N, 3)
    finite, ``voxel`` > 0 in the points' unit."""
    points = np.asarray(points, float)
    if points.ndim != 2 or points.shape[1] != 3 or not np.isfinite(points).all():
        bad = "" if points.ndim != 2 or points.shape[1] != 3 else " with non-finite values"
        raise ValueError(f"expected finite (N, 3) points, got shape {points.shape}{bad}")
    if not (np.isfinite(voxel) and voxel > 0):
        raise ValueError(f"voxel must be a positive size, got {voxel}")
    keys = np.floor(points / voxel).astype(np.int64)
    if len(keys) == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    # one int64 per voxel, ordered as the rows are lexicographically, so np.unique on it gives
    # what np.unique(keys, axis=0) gives (same voxel order, same first points) several times
    # faster; extents too large for one int64 keep the row-wise form
    keys -= keys.min(axis=0)
    sx, sy, sz = (int(k) + 1 for k in keys.max(axis=0))  # Python ints: their product cannot overflow
    if sx * sy * sz < 2**62:
        flat = (keys[:, 0] * sy + keys[:, 1]) * sz + keys[:, 2]
        _, first, inverse = np.unique(flat, return_index=True, return_inverse=True)
    else:
        _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    return first, inverse.ravel()


def euclidean_clusters(points: np.ndarray, tolerance: float, min_size: int = 1) -> np.ndarray:
    """(N,) cluster labels: points closer than ``tolerance`` (m) are linked, clusters are the
    connected components, numbered by decreasing size from 0; clusters smaller than
    ``min_size`` get -1."""
    pts = check_points(points, min_points=1)
    pairs = cKDTree(pts).query_pairs(tolerance, output_type="ndarray")
    n = len(pts)
    graph = coo_matrix((np.ones(len(pairs), bool), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    sizes = np.bincount(comp)
    order = np.lexsort((np.arange(len(sizes)), -sizes))  # by size, ties by first appearance
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    labels = rank[comp]
    labels[sizes[comp] < min_size] = -1
    return labels


def plane_frame(plane: Plane, x_hint: np.ndarray | None = None) -> np.ndarray:
    """4x4 ``input_from_table``: origin on the plane (the foot of the input origin), z along
    the normal, x along ``x_hint`` (default the input x axis) projected on the plane."""
    n = plane.normal / np.linalg.norm(plane.normal)
    hint = np.array([1.0, 0, 0]) if x_hint is None else np.asarray(x_hint, float)
    x = hint - (hint @ n) * n
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0, 1.0, 0]) - n[1] * n
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, np.cross(n, x), n
    T[:3, 3] = -plane.offset * n
    return T


def largest_cluster(points: np.ndarray, tolerance: float) -> tuple[np.ndarray, int]:
    """(N,) bool of the largest Euclidean cluster (``tolerance`` m) and its size in points.
    The clustering runs on a voxel subsample three times finer than the tolerance (a dense
    cloud has thousands of points within 1.5 cm of each other); each point takes its voxel's
    cluster and clusters are sized by their points."""
    pts = check_points(points, min_points=1)
    first, inverse = voxel_indices(pts, tolerance / 3)
    labels = euclidean_clusters(pts[first], tolerance)
    sizes = np.bincount(labels[inverse], minlength=int(labels.max()) + 1)
    best = int(np.argmax(sizes))
    return labels[inverse] == best, int(sizes[best])
