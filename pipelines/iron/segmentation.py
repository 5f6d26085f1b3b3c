"""Garment Segmentation of the ironing perception (thesis 5.2).

Input: an (N, 3) cloud in metres in a frame whose ``up`` direction points away from the floor
(the robot base frame; default +z), and optionally (N, 3) RGB colours: uint8 (0-255) or floats
in [0, 1]; anything else (floats 0-255, other integer types) is refused, as a silent rescaling
would change the clustering. Steps:

1. RANSAC planes, one after another on what is left (scikit-image `ransac`, a voxelised cloud):
   horizontal ones (normal within 25 degrees of ``up``) and vertical ones. The ground is the
   lowest horizontal plane, the board top the largest other one (the garment's flat parts are
   planes a few millimetres above it), at least ``GROUND_GAP`` above the ground (a scan's floor
   came as two planes 2 mm apart after an ironing pass, and the larger one was taken for the
   board); vertical planes (the board's legs, cloth hanging from
   its edge) are dropped. The search takes ``MAX_PLANES`` planes, and goes on (up to
   ``MAX_PLANES_HARD``) while fewer than two horizontal ones were found (more vertical planes than
   expected, legs and cloth hanging from the board, could fill the first four). The inlier threshold (2 mm) stays below the
   garment's thickness: a larger one let RANSAC take the garment's flat part for the board
   when the garment had more points than the visible board.
2. Distance filtering: points from ``-threshold`` to ``max_height`` above the board plane and
   within the board inliers' extent in that plane.
3. With colours: k-means (k = 2, scikit-learn) on standardised (x, y, z, h, s, v); the board's
   cluster is the one whose mean colour is nearer the colour of the board plane's RANSAC
   inliers (naming clusters by position split the garment in half when few board points
   remained). Without colours: the points more than ``threshold`` above the plane.
4. Euclidean clustering (1.5 cm, `pipelines.planes.largest_cluster`) of the garment points;
   the largest cluster is the garment. A garment lies on the board, so its points stand above
   the board plane: when the median candidate lies within ``threshold`` of the plane, k-means
   has split a bare board in two and the scan is refused ("no garment on the board").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipelines.planes import Plane, check_direction, check_points, fit_plane, largest_cluster, plane_frame, voxel_indices

THRESHOLD = 0.002  # m
VOXEL = 0.005  # m, for RANSAC
HORIZONTAL_DEG = 25.0
MAX_PLANES = 4
GROUND_GAP = 0.05  # m: horizontal planes this close to the lowest one are the ground too
MAX_PLANES_HARD = 8  # keep searching up to this many while fewer than two horizontal planes were found
MIN_PLANE_POINTS = 200  # voxels
MAX_HEIGHT = 0.1  # m above the board
CLUSTER_TOLERANCE = 0.015


@dataclass
class BoardSegmentation:
    """``board`` the board-top plane (normal towards ``up``); ``ground`` the floor plane or
    None; ``garment`` (N,) bool; ``board_points`` (N,) bool (the board's inliers)."""

    board: Plane
    ground: Plane | None
    garment: np.ndarray
    board_points: np.ndarray


def check_colors(colors: np.ndarray, n: int) -> np.ndarray:
    """``colors`` as given when they are (n, 3) uint8 or finite floats in [0, 1]; ValueError
    saying what came otherwise."""
    c = np.asarray(colors)
    if c.shape != (n, 3):
        raise ValueError(f"colors must be (N, 3) like points ({n}, 3), got {c.shape}")
    if np.issubdtype(c.dtype, np.floating):
        if c.size and not (np.all(np.isfinite(c)) and c.min() >= 0.0 and c.max() <= 1.0):
            raise ValueError(f"float colors must be RGB in [0, 1], got values in [{np.nanmin(c):.3g}, {np.nanmax(c):.3g}] "
                             "(0-255 colours: pass them as uint8)")  # fmt: skip
    elif c.dtype != np.uint8:
        raise ValueError(f"colors must be uint8 (0-255) or floats in [0, 1], got dtype {c.dtype}")
    return c


def _hsv(colors: np.ndarray) -> np.ndarray:
    import cv2

    c = np.asarray(colors)
    if np.issubdtype(c.dtype, np.floating):
        c = np.clip(np.round(c * 255), 0, 255)
    return cv2.cvtColor(c.astype(np.uint8).reshape(-1, 1, 3), cv2.COLOR_RGB2HSV).reshape(-1, 3).astype(float)


def segment_board(points: np.ndarray, colors: np.ndarray | None = None, up: np.ndarray | None = None, seed: int = 0) -> BoardSegmentation:
    """Board plane and garment points of an ironing scene (see the module docstring)."""
    pts = check_points(points, min_points=50)
    if colors is not None:
        colors = check_colors(colors, len(pts))
    up = np.array([0, 0, 1.0]) if up is None else check_direction(up, "up")
    first, inverse = voxel_indices(pts, VOXEL)
    vox = pts[first]
    remaining = np.ones(len(vox), bool)
    horizontal: list[tuple[Plane, np.ndarray]] = []
    for k in range(MAX_PLANES_HARD):
        if remaining.sum() < MIN_PLANE_POINTS or (k >= MAX_PLANES and len(horizontal) >= 2):
            break
        try:
            plane, inl = fit_plane(vox[remaining], THRESHOLD, max_trials=300, seed=seed + k)
        except ValueError:
            break
        if inl.sum() < MIN_PLANE_POINTS:
            break
        idx = np.flatnonzero(remaining)[inl]
        remaining[idx] = False
        plane = plane.flipped_towards(up)
        if np.degrees(np.arccos(min(abs(float(plane.normal @ up)), 1.0))) <= HORIZONTAL_DEG:
            horizontal.append((plane, idx))
    if not horizontal:
        raise ValueError("no horizontal plane found: expected an ironing board (and floor) in the cloud")
    heights = [float(-p.offset) for p, _ in horizontal]  # n . x + d = 0 with n ~ up: height ~ -d
    lowest = int(np.argmin(heights))
    # the board is the largest horizontal plane well above the lowest one (the ground): the
    # garment's flat parts form planes too, a few millimetres above the board, so "the highest"
    # would be the garment; and a noisy floor can come as two planes millimetres apart, so
    # "any plane but the lowest" took the floor's main layer for the board
    rest = [k for k, h in enumerate(heights) if h > heights[lowest] + GROUND_GAP]
    ground = horizontal[lowest][0] if rest else None
    if not rest:
        rest = list(range(len(horizontal)))
    board, board_vox = horizontal[max(rest, key=lambda k: len(horizontal[k][1]))]
    board_points = np.isin(inverse, board_vox) & (np.abs(board.distance(pts)) <= THRESHOLD)
    d = board.distance(pts)
    # the board inliers' extent in the board plane (x, y of its frame): a bounding box in the
    # input frame would also bound the height, and cut off a ridge's crest 2 cm above the board
    frame = plane_frame(board)
    in_plane = (pts - frame[:3, 3]) @ frame[:3, :2]
    bp = in_plane[board_points]
    lo, hi = bp.min(axis=0) - 0.02, bp.max(axis=0) + 0.02
    near = (d >= -THRESHOLD) & (d <= MAX_HEIGHT) & np.all((in_plane >= lo) & (in_plane <= hi), axis=1)
    if colors is None:
        cand = near & (d > THRESHOLD)
    else:
        from sklearn.cluster import KMeans

        hsv = _hsv(colors)
        feat = np.c_[pts, hsv][near]
        std = feat.std(axis=0)
        feat = (feat - feat.mean(axis=0)) / np.where(std > 0, std, 1.0)
        lab = KMeans(n_clusters=2, n_init=4, random_state=seed).fit_predict(feat)
        board_colour = hsv[board_points].mean(axis=0)
        means = [hsv[near][lab == c].mean(axis=0) if (lab == c).any() else np.full(3, np.inf) for c in (0, 1)]
        board_c = int(np.argmin([np.linalg.norm(m - board_colour) for m in means]))
        cand = np.zeros(len(pts), bool)
        cand[np.flatnonzero(near)[lab != board_c]] = True
    idx = np.flatnonzero(cand)
    if len(idx) < 10:
        raise ValueError(f"no garment on the board: {len(idx)} candidate points above the board plane")
    if np.median(d[idx]) <= THRESHOLD:
        raise ValueError(f"no garment on the board: the points unlike the board lie in its plane (median "
                         f"{np.median(d[idx]) * 1e3:.1f} mm above it, a garment stands > {THRESHOLD * 1e3:.0f} mm)")  # fmt: skip
    inside, _ = largest_cluster(pts[idx], CLUSTER_TOLERANCE)
    garment = np.zeros(len(pts), bool)
    garment[idx[inside]] = True
    return BoardSegmentation(board, ground, garment, board_points)
