"""From WiLD values to an ironing path (thesis 5.3).

Points are (N, 3) metres in the board frame (z along the board normal, away from it). Steps,
in the thesis's order (5.5): a top view at ``resolution`` m/px with z-buffering (each cell
shows its highest point), giving the WiLD 2D image and the garment's occupancy mask; a closing
of the occupancy mask whose erosion (11 px) is larger than its dilation (3 px), so the curved
outer rim of the garment is dropped (`garment_region`; the garment's contour comes from this
cleaned mask); the WiLD image min-max normalised over the cleaned mask and eq. 5.5 applied
(soft wrinkles inside (low, high)); blob labelling and the largest blob; its Zhang-Suen skeleton
(scikit-image); the skeleton as a graph (8-connected pixels); the path between two leaves, from
the leaf farthest from the garment's contour to the nearest (ironing from the interior towards
the rim, so trapped air leaves: the thesis's stated intent and the authors' code, not its bullet
list); waypoints back in 3D.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

BAND = (0.4, 0.95)
RESOLUTION = 0.005
#: m/px: the coarsest top view accepted (a pixel wider than any garment is a unit mistake)
MAX_RESOLUTION = 1.0
#: The top view is refused above this many cells (its index alone is 8 bytes a cell, ~160 MB;
#: a 0.6 x 0.4 m garment at the default 5 mm needs ~1e4): a tiny resolution or a far outlier
#: would ask for terabytes.
MAX_TOP_VIEW_CELLS = 20_000_000
DILATE, ERODE = 3, 11


NORMALISATIONS = ("minmax", "percentile", "none")
#: percentiles that bound the "percentile" normalisation
PERCENTILES = (1.0, 99.0)


def check_normalise(normalise: str) -> None:
    if normalise not in NORMALISATIONS:
        raise ValueError(f"normalise must be one of {NORMALISATIONS}, got {normalise!r}")


def normalisation_bounds(values: np.ndarray, normalise: str = "minmax") -> tuple[float, float] | None:
    """(low, high) WiLD values that map to 0 and 1: ``normalise`` "minmax" (the thesis: the
    extreme values), "percentile" (ours: the 1st and 99th percentiles, unclipped, so that one
    outlying point cannot move the band: in the replay one point at WiLD 0.16, the next at 0.35,
    moved a scan's JSI from 0.50 to 0.23; docs/iron.md) or "none" (ours: (0, 1), the band on
    the descriptor's own values, 1 on a plane: a flat garment flags nothing, so eq. 7.7's
    wrinkleness can reach zero, which no normalisation over the scan allows). None when no
    value is finite."""
    check_normalise(normalise)
    v = np.asarray(values, float)
    ok = np.isfinite(v)
    if not ok.any():
        return None
    if normalise == "none":
        return 0.0, 1.0
    if normalise == "minmax":
        return float(v[ok].min()), float(v[ok].max())
    lo, hi = np.percentile(v[ok], PERCENTILES)
    return float(lo), float(hi)


def band_mask(values: np.ndarray, bounds: tuple[float, float] | None, band: tuple[float, float] = BAND) -> np.ndarray:
    """Eq. 5.5 on values normalised by ``bounds`` (`normalisation_bounds`); NaN never flagged."""
    v = np.asarray(values, float)
    if bounds is None:
        return np.zeros(v.shape, bool)
    lo, hi = bounds
    with np.errstate(invalid="ignore"):
        norm = (v - lo) / (hi - lo) if hi > lo else np.where(np.isfinite(v), 1.0, np.nan)
        return np.isfinite(v) & (norm > band[0]) & (norm < band[1])


def wrinkle_mask(values: np.ndarray, band: tuple[float, float] = BAND, normalise: str = "minmax") -> np.ndarray:
    """(N,) bool: eq. 5.5 on WiLD values (NaN never flagged), normalised over these values
    (``normalise`` as `normalisation_bounds`)."""
    return band_mask(values, normalisation_bounds(values, normalise), band)


def wrinkleness(mask: np.ndarray) -> float:
    """Eq. 7.7: flagged points over garment points."""
    m = np.asarray(mask, bool)
    return float(m.mean()) if len(m) else 0.0


@dataclass
class TopView:
    """``index`` (H, W) int: the highest point of each cell (-1 empty); ``origin`` (2,) m of
    cell (0, 0)'s corner in board x, y; pixel (row, col) covers y, x."""

    index: np.ndarray
    origin: np.ndarray
    resolution: float
    #: (N, 2) int (row, col) of every point's cell
    cells: np.ndarray | None = None

    def image(self, flags: np.ndarray) -> np.ndarray:
        """(H, W) bool: the flag of each cell's highest point."""
        return np.where(self.index >= 0, np.asarray(flags, bool)[np.maximum(self.index, 0)], False)

    def values(self, v: np.ndarray) -> np.ndarray:
        """(H, W) float: the value of each cell's highest point (z-buffering), NaN where empty."""
        return np.where(self.index >= 0, np.asarray(v, float)[np.maximum(self.index, 0)], np.nan)

    def lookup(self, img: np.ndarray) -> np.ndarray:
        """(N,) the value of ``img`` (H, W) at every point's cell."""
        return img[self.cells[:, 0], self.cells[:, 1]]


def top_view_shape(points: np.ndarray, resolution: float = RESOLUTION) -> tuple[int, int]:
    """(H, W) cells of the top view of (N >= 1, 3) points at ``resolution`` m/px; ValueError
    above `MAX_TOP_VIEW_CELLS`."""
    xy = points[:, :2]
    extent = xy.max(axis=0) - xy.min(axis=0)
    w, h = (np.floor(extent / resolution) + 1).tolist()
    if not h * w <= MAX_TOP_VIEW_CELLS:
        raise ValueError(f"the top view at resolution={resolution:g} m/px would need {h:.3g} x {w:.3g} = {h * w:.3g} cells "
                         f"(extent {np.round(extent, 3).tolist()} m); at most {MAX_TOP_VIEW_CELLS:.0e}: raise resolution "
                         "(the thesis's is 0.005 m/px) or crop the cloud to the garment")  # fmt: skip
    return int(h), int(w)


def top_view(points: np.ndarray, resolution: float = RESOLUTION) -> TopView:
    """The z-buffered top view of (N >= 1, 3) board-frame points (bounded: `top_view_shape`)."""
    top_view_shape(points, resolution)
    xy = points[:, :2]
    origin = xy.min(axis=0)
    cr = np.floor((xy - origin) / resolution).astype(np.int64)
    w, h = (cr.max(axis=0) + 1).tolist()
    flat = cr[:, 1] * w + cr[:, 0]
    order = np.lexsort((points[:, 2], flat))  # by cell, then height: the last of a cell is its top
    last = np.r_[flat[order][1:] != flat[order][:-1], True]
    index = np.full(h * w, -1, np.int64)
    index[flat[order][last]] = order[last]
    return TopView(index.reshape(h, w), origin, resolution, cr[:, ::-1].copy())


def clean_mask(img: np.ndarray, dilate: int = DILATE, erode: int = ERODE) -> np.ndarray:
    """Dilate by ``dilate`` then erode by ``erode`` (square kernels): gaps close, and strokes
    thinner than about erode - dilate px disappear (on a garment mask: its outer rim, about
    (erode - dilate) / 2 px deep)."""
    m = cv2.dilate(img.astype(np.uint8), np.ones((dilate, dilate), np.uint8))
    return cv2.erode(m, np.ones((erode, erode), np.uint8)).astype(bool)


def garment_region(occupancy: np.ndarray, dilate: int = DILATE, erode: int = ERODE) -> np.ndarray:
    """(H, W) bool: the garment's occupancy mask closed by `clean_mask` (empty cells filled,
    the curved rim dropped), its largest blob: where wrinkles are looked for, and whose contour
    orders the path."""
    from pipelines.unfold.contour import largest_blob

    return largest_blob(clean_mask(occupancy, dilate, erode))


def skeleton_path(blob: np.ndarray, garment: np.ndarray) -> np.ndarray:
    """(K, 2) (row, col) pixels of the skeleton path of ``blob``, from the leaf farthest from
    the ``garment`` mask's contour to the nearest leaf; empty when the blob has no skeleton."""
    from skimage.morphology import skeletonize

    sk = skeletonize(blob, method="zhang")
    rc = np.argwhere(sk)
    if len(rc) == 0:
        return np.zeros((0, 2), np.int64)
    if len(rc) == 1:
        return rc
    ident = -np.ones(sk.shape, np.int64)
    ident[rc[:, 0], rc[:, 1]] = np.arange(len(rc))
    rows, cols, wts = [], [], []
    H, W = sk.shape
    for dr, dc in ((0, 1), (1, -1), (1, 0), (1, 1)):
        r2, c2 = rc[:, 0] + dr, rc[:, 1] + dc
        ok = (r2 >= 0) & (r2 < H) & (c2 >= 0) & (c2 < W)
        j = np.full(len(rc), -1)
        j[ok] = ident[r2[ok], c2[ok]]
        k = j >= 0
        rows.append(np.flatnonzero(k))
        cols.append(j[k])
        wts.append(np.full(int(k.sum()), np.hypot(dr, dc)))
    i, j, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(wts)
    g = coo_matrix((w, (i, j)), shape=(len(rc), len(rc))).tocsr()
    g = g + g.T
    degree = np.diff(g.indptr)
    leaves = np.flatnonzero(degree == 1)
    if len(leaves) < 2:
        leaves = np.array([0, len(rc) - 1])
    inside = cv2.distanceTransform(np.pad(garment, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    depth = inside[rc[leaves, 0], rc[leaves, 1]]
    first = int(np.argmax(depth))
    start = leaves[first]
    others = np.delete(np.arange(len(leaves)), first)  # the end is another leaf, also when depths tie
    end = leaves[others[int(np.argmin(depth[others]))]]
    _, pred = dijkstra(g, indices=start, return_predecessors=True)
    path = [end]
    while path[-1] != start and pred[path[-1]] >= 0:
        path.append(pred[path[-1]])
    if path[-1] != start:  # end not connected to start: the path is the start's component only
        return rc[[start]]
    return rc[np.array(path[::-1])]


def waypoints_3d(path_px: np.ndarray, view: TopView, points: np.ndarray, every: int = 4) -> np.ndarray:
    """(M, 3) points (m) along the pixel path, every ``every`` px plus the end: each cell's
    highest point, or the nearest filled cell's when the cell is empty."""
    if len(path_px) == 0:
        return np.zeros((0, 3))
    sel = np.r_[np.arange(0, len(path_px), every), len(path_px) - 1]
    sel = np.unique(sel)
    filled = np.argwhere(view.index >= 0)
    out = []
    for r, c in path_px[sel]:
        k = view.index[r, c]
        if k < 0:
            rr, cc = filled[int(np.argmin(np.abs(filled - [r, c]).sum(axis=1)))]
            k = view.index[rr, cc]
        out.append(points[k])
    return np.asarray(out)
