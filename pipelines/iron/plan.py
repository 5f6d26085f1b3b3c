"""`plan_ironing(points, colors=None)`: the ironing perception chain (thesis chapter 5) from a
scanned cloud to the waypoints the controller follows."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from pipelines.iron.descriptors import wild
from pipelines.iron.path import (
    BAND,
    RESOLUTION,
    check_normalise,
    clean_mask,
    skeleton_path,
    top_view,
    waypoints_3d,
    wrinkle_mask,
    wrinkleness,
)
from pipelines.iron.segmentation import BoardSegmentation, segment_board
from pipelines.planes import check_points, plane_frame
from pipelines.unfold.contour import largest_blob


@dataclass
class IroningPlan:
    """``waypoints`` (M, 3) m in the input frame, from the interior to the rim (empty when no
    wrinkle is found); ``wrinkle_mask`` (N,) bool over the input points (False off the
    garment); ``wrinkleness`` (eq. 7.7, flagged / garment points); ``wild`` (N,) (NaN off the
    garment); the stages in ``segmentation`` and ``stages`` (with each stage's wall time in
    ``stages["seconds"]``: segmentation, wild (normals included), path)."""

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
    method: str = "voxel",
    resolution: float = RESOLUTION,
    seed: int = 0,
) -> IroningPlan:
    """Segment the garment on the board, WiLD (``method`` "voxel" or "exact"), the wrinkle band
    (``normalise`` as `path.wrinkle_mask`), the path.
    ``points`` (N, 3) m in a frame with ``up`` away from the floor (default +z);
    ``viewpoint`` (3,) the camera for orienting normals (default 1 m above the garment)."""
    check_normalise(normalise)  # fail before the segmentation's work
    pts = check_points(points, min_points=50)
    t0 = time.perf_counter()
    seg = segment_board(pts, colors, up=up, seed=seed)
    t1 = time.perf_counter()
    g = np.flatnonzero(seg.garment)
    local, vp = board_frame_points(pts[g], seg.board, viewpoint)
    input_from_board = plane_frame(seg.board)
    R, t = input_from_board[:3, :3], input_from_board[:3, 3]
    w = wild(local, radius=radius, normal_radius=normal_radius, viewpoint=vp, method=method)
    t2 = time.perf_counter()
    flags = wrinkle_mask(w, band, normalise)
    view = top_view(local, resolution)
    garment_img = view.index >= 0
    img = view.image(flags)
    blob = largest_blob(clean_mask(img))
    path = skeleton_path(blob, largest_blob(garment_img)) if blob.any() else np.zeros((0, 2), np.int64)
    wp_local = waypoints_3d(path, view, local)
    waypoints = wp_local @ R.T + t if len(wp_local) else np.zeros((0, 3))
    full_mask = np.zeros(len(pts), bool)
    full_mask[g] = flags
    full_wild = np.full(len(pts), np.nan)
    full_wild[g] = w
    seconds = {"segmentation": t1 - t0, "wild": t2 - t1, "path": time.perf_counter() - t2}
    stages = {"garment_points": int(len(g)), "path_px": path, "blob_px": int(blob.sum()), "input_from_board": input_from_board,
              "seconds": seconds}  # fmt: skip
    return IroningPlan(waypoints, full_mask, wrinkleness(flags), full_wild, seg, stages)
