"""Garment Clustering Stage (thesis 4.4).

On the garment's pixels of the height map: heights normalised to [0, 1] (the thesis's 8-bit
depth image), total-variation denoising (Chambolle, weight 0.05), histogram equalisation
(optional, see below), watershed flooding the local gradient (disk 2) from markers where the
gradient over a disk of 5 px is below 10 (of 255), each region replaced by the median of its
heights in metres. The highest region is the one with the highest median; its highest point
is the highest denoised pixel in it.

Histogram equalisation is off by default (``equalize=False``), a measured deviation from
the authors' code: equalising spreads each height level over its share of the 0-255 range, so sensor noise
of 0.1 mm on a 4 mm layer step already pushes the disk-5 gradient above 10 everywhere and
no marker survives (the whole garment becomes one region; `tests/test_unfold.py` keeps a case).
Without it the thesis's marker rule works on noisy maps, over-segmenting flat layers into
several regions of equal median, which bumpiness tolerates. ``equalize=True`` restores the
published order (an option of `plan_unfold`; the unfolding replay runs without it).

Speed (end to end: ``bench/plan_unfold.py``; the per-step factors below come from one
profiling session, not a kept benchmark): TV denoising in float32 (2.7x faster than float64, same
weight) and 20 iterations (`TV_ITERATIONS`), the gradients as OpenCV morphological gradients with the same disks (max - min over
the footprint, equal to `skimage.filters.rank.gradient`, 100x faster) and OpenCV's watershed
(4x faster than scikit-image's); its watershed-line pixels join the neighbouring region
with the larger label (a 3x3 dilation of the labels), so every garment pixel has a region.

No region merging (a region-adjacency merge cost 1.4 s in a prototype): the thesis replaced
regions by their medians and let bumpiness cope with split regions, and so do we. Mask
components that hold no marker (thin parts where the gradient is high everywhere) become
regions of their own, so every garment pixel is labelled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage as ndi

TV_WEIGHT = 0.05
#: Chambolle iterations. scikit-image's default stopping (eps 2e-4, ~50 iterations here) ends
#: within 2.3 of 255 levels of the converged solution on bench/plan_unfold.py's map; 20
#: iterations within 4.0, in 16 ms instead of 35.
TV_ITERATIONS = 20
MARKER_DISK = 5
MARKER_GRADIENT = 10
FLOOD_DISK = 2


@dataclass
class Clusters:
    """``labels`` (H, W) int32, 0 off the garment, regions 1..n; ``clustered`` (H, W) float32
    each region's median height (m), 0 off the garment; ``medians`` (n + 1,) m (index 0
    unused, 0); ``highest`` the label of the highest region; ``highest_point`` (row, col);
    ``denoised`` (H, W) float32 heights (m) after TV denoising."""

    labels: np.ndarray
    clustered: np.ndarray
    medians: np.ndarray
    highest: int
    highest_point: tuple[int, int]
    denoised: np.ndarray


def region_medians(values: np.ndarray, labels: np.ndarray, n: int) -> np.ndarray:
    """(n + 1,) median of ``values`` per label 1..n (0 for label 0 and empty labels)."""
    lab = labels.ravel()
    sel = lab > 0
    lab, val = lab[sel], values.ravel()[sel].astype(np.float64)
    if len(val) == 0:
        return np.zeros(n + 1)
    vmin, span = float(val.min()), float(np.ptp(val)) or 1.0
    order = np.argsort(lab + 0.5 * (val - vmin) / span)  # one sort: by label, then value (monotone key)
    lab, val = lab[order], val[order]
    counts = np.bincount(lab, minlength=n + 1)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    out = np.zeros(n + 1)
    has = counts > 0
    lo = starts[has] + (counts[has] - 1) // 2
    hi = starts[has] + counts[has] // 2
    out[has] = 0.5 * (val[lo] + val[hi])
    return out


def cluster_heights(height: np.ndarray, mask: np.ndarray, equalize: bool = False) -> Clusters:
    """Cluster an (H, W) height map (m above the table) on its (H, W) bool garment mask.
    ``equalize`` False skips the histogram equalisation (see the module docstring)."""
    import cv2
    from skimage.exposure import equalize_hist
    from skimage.morphology import disk
    from skimage.restoration import denoise_tv_chambolle

    H, W = height.shape
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    pad = MARKER_DISK + 2
    r0, r1 = max(rows[0] - pad, 0), min(rows[-1] + pad + 1, H)
    c0, c1 = max(cols[0] - pad, 0), min(cols[-1] + pad + 1, W)
    h, m = height[r0:r1, c0:c1].astype(np.float64), mask[r0:r1, c0:c1]
    lo, hi = float(h[m].min()), float(h[m].max())
    span = hi - lo if hi - lo > 1e-9 else 1.0
    norm = np.where(m, (h - lo) / span, 0.0).astype(np.float32)
    den = denoise_tv_chambolle(norm, weight=TV_WEIGHT, max_num_iter=TV_ITERATIONS).astype(np.float64)
    eq = equalize_hist(den, nbins=256, mask=m) if equalize else den
    img = np.round(np.where(m, eq, 0.0) * 255).astype(np.uint8)
    markers_in = (cv2.morphologyEx(img, cv2.MORPH_GRADIENT, disk(MARKER_DISK).astype(np.uint8)) < MARKER_GRADIENT) & m
    markers, n = ndi.label(markers_in)
    comp, nc = ndi.label(m)
    missing = np.setdiff1d(np.arange(1, nc + 1), np.unique(comp[markers > 0]))
    for k, c in enumerate(missing, start=1):  # components without a marker seed themselves
        markers[comp == c] = n + k
    n += len(missing)
    grad = cv2.morphologyEx(img, cv2.MORPH_GRADIENT, disk(FLOOD_DISK).astype(np.uint8))
    seeds = markers.astype(np.int32)
    seeds[~m] = n + 1  # the table: a basin of its own, dropped below
    labels = cv2.watershed(cv2.merge([grad, grad, grad]), seeds)
    for _ in range(3):  # watershed lines (-1) join a neighbouring region
        line = labels == -1
        if not line.any():
            break
        grown = cv2.dilate(np.where(labels > n, 0, labels).astype(np.float32), np.ones((3, 3), np.uint8)).astype(np.int32)
        labels[line] = grown[line]
    labels = np.where(m & (labels > 0) & (labels <= n), labels, 0).astype(np.int32)
    labels[m & (labels == 0)] = ndi.label(m & (labels == 0))[0][m & (labels == 0)] + n  # leftovers: own regions
    n = int(labels.max())
    medians = region_medians(h, labels, n)
    highest = int(np.argmax(medians[1:]) + 1)
    den_m = np.where(m, den * span + lo, 0.0)
    inside = np.where(labels == highest, den_m, -np.inf)
    pr, pc = np.unravel_index(int(np.argmax(inside)), inside.shape)

    full_labels = np.zeros((H, W), np.int32)
    full_labels[r0:r1, c0:c1] = labels
    clustered = np.zeros((H, W), np.float32)
    clustered[r0:r1, c0:c1] = medians[labels] * (labels > 0)
    denoised = np.zeros((H, W), np.float32)
    denoised[r0:r1, c0:c1] = den_m
    return Clusters(full_labels, clustered, medians, highest, (int(pr + r0), int(pc + c0)), denoised)


def threshold_clusters(height: np.ndarray, mask: np.ndarray, layer_step: float, min_share: float = 0.05) -> Clusters:
    """Ours (an option): two levels instead of watershed regions. The lowest layer is the
    10th percentile of the garment's heights; pixels more than half a layer above it are
    folded-over cloth; their connected components are the upper regions, the rest one region.
    The highest region is the largest upper component of at least ``min_share`` of the
    garment's area (5%: smaller ones are crumples a fold does not make; with none the garment
    is taken as unfolded),
    so a flap that rests on a crease loop, sloping instead of lying flat (as PyBullet's cloth
    does), is still one region; the watershed's markers need flat plateaus. Noise is removed
    with a 5 x 5 median instead of TV (the threshold needs no edge-preserving smoothing)."""
    import cv2

    h = height.astype(np.float64)
    lo = float(np.percentile(h[mask], 10))
    den = np.where(mask, cv2.medianBlur(height.astype(np.float32), 5).astype(np.float64), 0.0)  # 5x5 median: sensor noise
    upper = mask & (den > lo + layer_step / 2)
    comp, n = ndi.label(upper)
    labels = np.where(mask, 1, 0).astype(np.int32)
    labels[upper] = comp[upper] + 1
    medians = region_medians(h, labels, n + 1)
    sizes = np.bincount(labels.ravel(), minlength=n + 2)
    big = [k for k in range(2, n + 2) if sizes[k] >= min_share * mask.sum()]
    highest = max(big, key=lambda k: sizes[k]) if big else 1
    inside = np.where(labels == highest, den, -np.inf)
    pr, pc = np.unravel_index(int(np.argmax(inside)), inside.shape)
    clustered = (medians[labels] * (labels > 0)).astype(np.float32)
    return Clusters(labels, clustered, medians, int(highest), (int(pr), int(pc)), den.astype(np.float32))
