"""`plan_ironing(points, colors=None)`: the ironing perception chain (thesis chapter 5) from a
scanned cloud to the waypoints the controller follows."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from pipelines.iron.descriptors import wild
from pipelines.iron.path import (
    BAND,
    MAX_RESOLUTION,
    RESOLUTION,
    band_mask,
    check_normalise,
    garment_region,
    normalisation_bounds,
    skeleton_path,
    top_view,
    top_view_shape,
    waypoints_3d,
    wrinkleness,
)
from pipelines.iron.segmentation import BoardSegmentation, segment_board
from pipelines.planes import check_direction, check_points, check_real, plane_frame
from pipelines.unfold.contour import largest_blob

#: where the WiLD values are normalised: the cleaned 2D image (the thesis) or the 3D points
NORMALISE_ON = ("image", "points")


@dataclass
class IroningPlan:
    """``waypoints`` (M, 3) m in the input frame, from the interior to the rim (empty when no
    wrinkle is found); ``wrinkle_mask`` (N,) bool over the input points (False off the
    garment); ``wrinkleness`` (eq. 7.7, flagged / garment points); ``wild`` (N,) (NaN off the
    garment); the stages in ``segmentation`` and ``stages`` (with each stage's wall time in
    ``stages["seconds"]``: segmentation, wild (normals included), path) and the garment's
    footprint on the board in ``stages["footprint_m2"]`` (m², the cleaned occupancy region's
    area in the board plane: what a robot compares between scans to see the garment pushed
    off the board or rucked up)."""

    waypoints: np.ndarray
    wrinkle_mask: np.ndarray
    wrinkleness: float
    wild: np.ndarray
    segmentation: BoardSegmentation
    stages: dict = field(default_factory=dict)


def board_frame_points(points: np.ndarray, board, viewpoint: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``points`` (N, 3) m in the board frame (`pipelines.planes.plane_frame`: z along the
    board normal), and the viewpoint (3,) there: ``viewpoint`` (input frame) transformed, or by
    default 1 m above the points' centre."""
    input_from_board = plane_frame(board)
    R, t = input_from_board[:3, :3], input_from_board[:3, 3]
    local = (np.asarray(points, float) - t) @ R
    if viewpoint is None:
        return local, np.r_[local[:, :2].mean(axis=0), local[:, 2].max() + 1.0]
    return local, (np.asarray(viewpoint, float) - t) @ R


def plan_ironing(
    points: np.ndarray,
    colors: np.ndarray | None = None,
    up: np.ndarray | None = None,
    viewpoint: np.ndarray | None = None,
    radius: float = 0.03,
    normal_radius: float = 0.02,
    band: tuple[float, float] = BAND,
    normalise: str = "minmax",
    normalise_on: str = "image",
    method: str = "voxel",
    resolution: float = RESOLUTION,
    seed: int = 0,
) -> IroningPlan:
    """Segment the garment on the board, WiLD (``method`` "voxel" or "exact"), the path stage
    in the thesis's order (`pipelines.iron.path`): top view, the occupancy mask closed (rim
    dropped), eq. 5.5's band (``band`` low, high) on the WiLD image normalised (``normalise``
    "minmax" or "percentile", `path.normalisation_bounds`) over the cleaned mask's cells
    (``normalise_on="image"``, the thesis) or over the garment's 3D points (``"points"``, an
    option), the largest blob's skeleton path.
    ``points`` (N, 3) m in a frame with ``up`` (a finite non-zero 3-vector) away from the floor
    (default +z); ``viewpoint`` (3,) the camera for orienting normals (default 1 m above the
    garment); ``resolution`` in (0, `path.MAX_RESOLUTION`] m/px, its top view at most
    `path.MAX_TOP_VIEW_CELLS` cells. Bad input raises ValueError saying what was expected."""
    check_normalise(normalise)  # fail before the segmentation's work
    if normalise_on not in NORMALISE_ON:
        raise ValueError(f"normalise_on must be one of {NORMALISE_ON}, got {normalise_on!r}")
    lo_hi = np.asarray(band, float)
    if lo_hi.shape != (2,) or not np.all(np.isfinite(lo_hi)) or not 0.0 <= lo_hi[0] < lo_hi[1] <= 1.0:
        raise ValueError(f"band must be (low, high) with 0 <= low < high <= 1, got {band!r}")
    resolution = check_real(resolution, "resolution", 0.0, MAX_RESOLUTION, "m/px")
    up = None if up is None else check_direction(up, "up")
    if viewpoint is not None:
        v = np.asarray(viewpoint)
        if v.dtype.kind not in "fiu" or v.shape != (3,) or not np.isfinite(v.astype(float)).all():
            got = v.tolist() if v.size <= 10 else v.shape
            raise ValueError(f"viewpoint must be a finite (3,) point in metres (input frame), got {got}")
    pts = check_points(points, min_points=50)
    t0 = time.perf_counter()
    seg = segment_board(pts, colors, up=up, seed=seed)
    t1 = time.perf_counter()
    g = np.flatnonzero(seg.garment)
    local, vp = board_frame_points(pts[g], seg.board, viewpoint)
    top_view_shape(local, resolution)  # a grid too large is refused before the WiLD's work
    input_from_board = plane_frame(seg.board)
    R, t = input_from_board[:3, :3], input_from_board[:3, 3]
    w = wild(local, radius=radius, normal_radius=normal_radius, viewpoint=vp, method=method)
    t2 = time.perf_counter()
    view = top_view(local, resolution)
    region = garment_region(view.index >= 0)
    wild_img = np.where(region, view.values(w), np.nan)
    bounds = normalisation_bounds(wild_img if normalise_on == "image" else w, normalise)
    blob = largest_blob(band_mask(wild_img, bounds, band))
    flags = band_mask(w, bounds, band) & view.lookup(region)
    path = skeleton_path(blob, region) if blob.any() else np.zeros((0, 2), np.int64)
    wp_local = waypoints_3d(path, view, local)
    waypoints = wp_local @ R.T + t if len(wp_local) else np.zeros((0, 3))
    full_mask = np.zeros(len(pts), bool)
    full_mask[g] = flags
    full_wild = np.full(len(pts), np.nan)
    full_wild[g] = w
    seconds = {"segmentation": t1 - t0, "wild": t2 - t1, "path": time.perf_counter() - t2}
    stages = {"garment_points": int(len(g)), "path_px": path, "blob_px": int(blob.sum()), "input_from_board": input_from_board,
              "region_px": int(region.sum()), "footprint_m2": float(region.sum()) * resolution**2, "bounds": bounds,
              "seconds": seconds}  # fmt: skip
    return IroningPlan(waypoints, full_mask, wrinkleness(flags), full_wild, seg, stages)
