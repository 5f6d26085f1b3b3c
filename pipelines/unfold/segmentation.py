"""Garment Segmentation Stage (thesis 4.3), both variants.

- colour: RGB -> HSV, 5x5 Gaussian blur, Otsu on S (keep high) and on V (keep low), AND,
  morphological close (5x5, 5 iterations) then open (5x5, 8 iterations). A garment darker
  than the table but unsaturated (the black hoodie) fails the S test: the thesis's known
  weakness, kept.
- 3D: RANSAC table plane on a voxelised cloud (voxel 0.01 m, threshold 0.0035 m), the points
  above it clustered (Euclidean, tolerance 0.015 m, at least 100 points), the largest cluster
  is the garment.

Both end in the same top view (`HeightMap`): the garment's points in the table frame binned
at ``resolution`` m/px, each cell holding the highest point's height above the table; the
occupancy is the mask. The colour variant gets there by back-projecting its masked depth
pixels, so the later stages see the same kind of map from either variant.

Map convention: pixel (row, col) covers table-frame x in [x0 + col r, x0 + (col + 1) r) and
y in [y0 + row r, y0 + (row + 1) r) (r = resolution); ``table_from_map`` converts.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pipelines.geometry import Intrinsics, backproject
from pipelines.planes import Plane, check_direction, check_points, check_real, fit_plane, largest_cluster, plane_frame, voxel_indices

#: 3D variant (the authors' code).
RANSAC_VOXEL = 0.01
RANSAC_THRESHOLD = 0.0035
CLUSTER_TOLERANCE = 0.015
CLUSTER_MIN_POINTS = 100
#: Points below this height (m) are the table, also off the RANSAC sample (voxel centres sit
#: up to half a voxel off the surface).
TABLE_CUT = 0.004
#: A height map is refused above this many cells (~100 MB of float64 z-buffer; a 1 m garment at
#: the default 5 mm/px needs 4e4): a tiny resolution or a far outlier would ask for terabytes.
MAX_MAP_CELLS = 20_000_000


def check_rgb(rgb: np.ndarray) -> np.ndarray:
    a = np.asarray(rgb)
    if a.ndim != 3 or a.shape[2] != 3 or a.shape[0] < 8 or a.shape[1] < 8:
        raise ValueError(f"rgb must be an (H, W, 3) image with H, W >= 8, got shape {a.shape}")
    if a.dtype != np.uint8:
        raise ValueError(f"rgb must be uint8, got dtype {a.dtype}")
    return a


def segment_color(rgb: np.ndarray, blur: int = 5, close_iterations: int = 5, open_iterations: int = 8) -> np.ndarray:
    """(H, W) bool garment mask of an (H, W, 3) uint8 RGB image of a garment on a light,
    unsaturated table (thesis 4.3, colour variant)."""
    img = check_rgb(rgb)
    hsv = cv2.cvtColor(cv2.GaussianBlur(img, (blur, blur), 0), cv2.COLOR_RGB2HSV)
    s, v = hsv[..., 1], hsv[..., 2]
    _, high_s = cv2.threshold(s, 0, 1, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    _, low_v = cv2.threshold(v, 0, 1, cv2.THRESH_BINARY_INV + cv2.THRESH_OTSU)
    m = (high_s & low_v).astype(np.uint8)
    k = np.ones((5, 5), np.uint8)
    m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, k, iterations=close_iterations)
    m = cv2.morphologyEx(m, cv2.MORPH_OPEN, k, iterations=open_iterations)
    return m.astype(bool)


@dataclass
class HeightMap:
    """Top view of the garment.

    ``height`` (H, W) float32, metres above the table, 0 off the garment; ``mask`` (H, W)
    bool occupancy; ``resolution`` m/px; ``table_from_map`` 3x3 maps (col, row, 1) pixel
    centres to table-frame (x, y, 1) metres; ``input_from_table`` 4x4 maps table-frame points
    to the frame of the input cloud (the camera for an RGB-D image)."""

    height: np.ndarray
    mask: np.ndarray
    resolution: float
    table_from_map: np.ndarray
    input_from_table: np.ndarray

    def to_input(self, px: tuple[float, float] | np.ndarray, height: float | None = None) -> np.ndarray:
        """The input-frame 3D point (m) of map pixel (row, col), at the map's height there
        (or ``height`` m above the table)."""
        r, c = float(px[0]), float(px[1])
        x, y, _ = self.table_from_map @ [c, r, 1.0]
        if height is None:
            ri = int(np.clip(round(r), 0, self.height.shape[0] - 1))
            ci = int(np.clip(round(c), 0, self.height.shape[1] - 1))
            height = float(self.height[ri, ci])
        return (self.input_from_table @ [x, y, height, 1.0])[:3]


def height_map(
    points_table: np.ndarray,
    resolution: float,
    input_from_table: np.ndarray,
    bounds: tuple[float, float, float, float] | None = None,
    pad: int = 4,
) -> HeightMap:
    """Bin table-frame garment points (N, 3) into a `HeightMap`: each cell keeps its highest
    point. ``bounds`` (x0, y0, x1, y1) m fixes the extent (default: the points' box plus
    ``pad`` cells)."""
    resolution = check_real(resolution, "resolution", 0.0, np.inf, "m/px")
    if bounds is None:
        lo = points_table[:, :2].min(axis=0) - pad * resolution
        hi = points_table[:, :2].max(axis=0) + pad * resolution
    else:
        lo, hi = np.array(bounds[:2], float), np.array(bounds[2:], float)
    w, h = (np.ceil((hi - lo) / resolution) + 1).tolist()
    if not (np.isfinite(w * h) and w * h <= MAX_MAP_CELLS):
        raise ValueError(f"the height map at resolution={resolution:g} m/px would need {h:.3g} x {w:.3g} = {h * w:.3g} cells "
                         f"(extent {np.round(hi - lo, 3).tolist()} m); at most {MAX_MAP_CELLS:.0e}: raise resolution "
                         "(the thesis's is 0.005 m/px) or crop the cloud to the garment")  # fmt: skip
    w, h = int(w), int(h)
    col = np.floor((points_table[:, 0] - lo[0]) / resolution).astype(np.int64)
    row = np.floor((points_table[:, 1] - lo[1]) / resolution).astype(np.int64)
    ok = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    flat = row[ok] * w + col[ok]
    z = np.maximum(points_table[ok, 2], 0.0)
    top = np.full(h * w, -np.inf)
    np.maximum.at(top, flat, z)
    mask = np.isfinite(top).reshape(h, w)
    height = np.where(mask, top.reshape(h, w), 0.0).astype(np.float32)
    table_from_map = np.array([[resolution, 0, lo[0] + resolution / 2], [0, resolution, lo[1] + resolution / 2], [0, 0, 1.0]])
    return HeightMap(height, mask, resolution, table_from_map, np.asarray(input_from_table, float))


def fill_holes(hm: HeightMap) -> HeightMap:
    """Close one-cell gaps of a sparse cloud's occupancy (3x3 closing); the new cells take
    their neighbours' highest height. A choice of ours: the thesis's Kinect Fusion clouds
    were dense."""
    m = cv2.morphologyEx(hm.mask.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)).astype(bool)
    new = m & ~hm.mask
    if new.any():
        dil = cv2.dilate(hm.height, np.ones((3, 3), np.uint8))
        h = hm.height.copy()
        h[new] = dil[new]
        return HeightMap(h, m, hm.resolution, hm.table_from_map, hm.input_from_table)
    return hm


@dataclass
class CloudSegmentation:
    """What the 3D variant found: the table plane (input frame), which input points are the
    table, which the garment, and the garment's top view."""

    plane: Plane
    table: np.ndarray  # (N,) bool
    garment: np.ndarray  # (N,) bool
    heightmap: HeightMap


def table_plane(points: np.ndarray, up: np.ndarray, seed: int = 0) -> Plane:
    """RANSAC plane of the voxelised cloud (the largest plane: the table), normal towards
    ``up`` (a direction away from the table in the input frame)."""
    first, _ = voxel_indices(points, RANSAC_VOXEL)
    plane, _ = fit_plane(points[first], RANSAC_THRESHOLD, seed=seed)
    return plane.flipped_towards(up)


def segment_cloud(
    points: np.ndarray,
    resolution: float = 0.005,
    up: np.ndarray | None = None,
    x_hint: np.ndarray | None = None,
    seed: int = 0,
) -> CloudSegmentation:
    """The 3D variant on an (N, 3) cloud in metres (any frame; ``up`` is the direction away
    from the table in that frame, default +z). Raises ValueError when no garment is found."""
    pts = check_points(points, min_points=CLUSTER_MIN_POINTS)
    up = np.array([0, 0, 1.0]) if up is None else check_direction(up, "up")
    plane = table_plane(pts, up, seed)
    d = plane.distance(pts)
    table = np.abs(d) <= max(RANSAC_THRESHOLD, TABLE_CUT)
    above = np.flatnonzero(d > max(RANSAC_THRESHOLD, TABLE_CUT))
    if len(above) < CLUSTER_MIN_POINTS:
        raise ValueError(f"no garment above the table plane: {len(above)} points above it, need >= {CLUSTER_MIN_POINTS}")
    inside, size = largest_cluster(pts[above], CLUSTER_TOLERANCE)
    if size < CLUSTER_MIN_POINTS:
        raise ValueError(f"no garment cluster of >= {CLUSTER_MIN_POINTS} points; the largest has {size}")
    garment = np.zeros(len(pts), bool)
    garment[above[inside]] = True
    input_from_table = plane_frame(plane, x_hint)
    hm = height_map(_to_table(pts[garment], input_from_table), resolution, input_from_table)
    return CloudSegmentation(plane, table, garment, fill_holes(hm))


def _to_table(points: np.ndarray, input_from_table: np.ndarray) -> np.ndarray:
    R, t = input_from_table[:3, :3], input_from_table[:3, 3]
    return (points - t) @ R


def colour_heightmap(
    rgb: np.ndarray,
    depth: np.ndarray,
    intrinsics: Intrinsics,
    resolution: float = 0.005,
    seed: int = 0,
) -> tuple[np.ndarray, HeightMap]:
    """The colour variant on an RGB-D image: the colour mask (H, W) bool, and the top view of
    the masked pixels, heights above the table plane fitted (RANSAC) to the unmasked pixels.
    ``depth`` (H, W) float metres along the optical axis (0 or NaN where invalid); frames are
    the camera's (OpenCV), the map's x along the camera x."""
    mask = segment_color(rgb)
    d = np.asarray(depth)
    if d.shape != mask.shape:
        raise ValueError(f"depth must be (H, W) = {mask.shape} like rgb, got {d.shape}")
    if not np.issubdtype(d.dtype, np.floating):
        raise ValueError(f"depth must be float metres, got dtype {d.dtype}")
    valid = np.isfinite(d) & (d > 0)
    pts = backproject(np.where(valid, d, 0.0), intrinsics)
    bg = valid & ~mask
    if bg.sum() < 3:
        raise ValueError("no table pixels outside the colour mask to fit the table plane")
    plane = table_plane(pts[bg], up=np.array([0, 0, -1.0]), seed=seed)  # the camera looks down at the table
    sel = valid & mask
    if not sel.any():
        return mask, HeightMap(np.zeros((1, 1), np.float32), np.zeros((1, 1), bool), resolution, np.eye(3), np.eye(4))
    input_from_table = plane_frame(plane, np.array([1.0, 0, 0]))
    hm = height_map(_to_table(pts[sel], input_from_table), resolution, input_from_table)
    return mask, fill_holes(hm)
