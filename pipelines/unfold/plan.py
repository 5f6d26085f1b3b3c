"""The unfolding planner (thesis chapter 4): segmentation -> contour -> clustering -> pick and
place, with every stage's output kept on the returned `UnfoldPlan`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipelines.geometry import Intrinsics
from pipelines.planes import check_real
from pipelines.unfold.clustering import Clusters, cluster_heights, threshold_clusters
from pipelines.unfold.contour import garment_contour, largest_blob
from pipelines.unfold.pick_place import (
    CREASE_INSET,
    PICKS,
    RULES,
    Candidates,
    candidate_paths,
    choose_fold_edge,
    crease_edge,
    farthest_point,
    mirror,
    pick_point,
)
from pipelines.unfold.segmentation import HeightMap, colour_heightmap, segment_cloud

#: One garment layer (m). Only the ``steps`` rule and the "already unfolded" test use it:
#: jumps above half of it count as layer steps.
LAYER_STEP = 0.004
SAMPLE_STEP = 1.0  # px, l of eq. 4.2 (the authors' code)
CLUSTERINGS = ("watershed", "threshold")  # thesis, ours (see `clustering`)
STARTS = ("highest", "centre")
MIN_GARMENT_PX = 50
#: The public switch of `plan_unfold`: each method's stage options (any may be overridden).
#: "thesis": watershed clustering, the lowest-bumpiness path's edge, the extended path's pick,
#: and an action on every observation (the thesis has no "already unfolded" test). "ours":
#: two-level clustering, the crease rule, the flap's pixel farthest from the crease, and no
#: action when no folded-over layer is seen (``stop_flat``).
METHODS = {
    "thesis": {"clustering": "watershed", "rule": "bumpiness", "pick": "extend", "start": "highest", "stop_flat": False},
    "ours": {"clustering": "threshold", "rule": "crease", "pick": "farthest", "start": "centre", "stop_flat": True},
}
PICK_ERODE = 3  # px: the "farthest" pick keeps this far inside the flap's region
MIN_FOLDED_SHARE = 0.005  # of the garment's area: smaller folded-over components are noise


@dataclass
class UnfoldPlan:
    """Result of `plan_unfold`. Pixel coordinates are (row, col) of the height map.

    ``unfolded`` True means the plan has no action (``reason`` says why: no layer step seen,
    with ``stop_flat``, or no fold edge found): ``pick_px``, ``place_px`` and ``fold_edge``
    are None. Otherwise ``fold_edge`` is
    the contour edge ((row, col), (row, col)), ``pick_px`` / ``place_px`` the action.
    ``bumpiness`` (m) holds one value per kept candidate path (``candidates`` has all edges;
    both empty / None under the crease rule, whose edge scores are ``stages["crease_scores"]``).
    Intermediate stages: ``mask`` (H, W) bool, ``contour`` (K, 2), ``clusters``; ``heightmap``
    is set when the plan started from a sensor (it converts pixels to 3D points)."""

    pick_px: tuple[int, int] | None
    place_px: tuple[float, float] | None
    fold_edge: tuple[tuple[float, float], tuple[float, float]] | None
    bumpiness: np.ndarray
    mask: np.ndarray
    contour: np.ndarray
    clusters: Clusters | None
    candidates: Candidates | None
    rule: str
    resolution: float
    unfolded: bool = False
    reason: str = ""
    heightmap: HeightMap | None = None
    stages: dict = field(default_factory=dict)

    def pick_place_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Pick and place as 3D points in the input frame (m); needs ``heightmap``. The place
        point is on the table (height 0)."""
        if self.heightmap is None or self.pick_px is None:
            raise ValueError("no action to convert: the plan is unfolded or did not start from a sensor")
        return self.heightmap.to_input(self.pick_px), self.heightmap.to_input(self.place_px, height=0.0)


#: m: the highest garment point a height map may hold (beyond it the map is not in metres)
MAX_HEIGHT_M = 2.0
#: m/px: the finest and coarsest maps accepted (a pixel wider than a garment, or narrower than
#: a micron, is a unit mistake; below it the metric stages would underflow to 0 m²)
MIN_RESOLUTION_M, MAX_RESOLUTION_M = 1e-6, 1.0
#: px: the bumpiness sampling step's range; below it a path's samples (L / step) grow without
#: bound (1e-9 px asked for tens of GB), above it every path is one sample
MIN_STEP_PX, MAX_STEP_PX = 0.01, 1e4


def _choice(value, name: str, options) -> str:
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"{name} must be one of {tuple(options)}, got {value!r}")
    return value


def _check_settings(resolution, layer_step, step, stop_flat, equalize) -> tuple[float, float, float]:
    """The numeric and boolean settings of `plan_unfold` (types and ranges), or a ValueError
    naming the argument, what it expects and what came."""
    resolution = check_real(resolution, "resolution", 0.0, MAX_RESOLUTION_M, "m/px")
    if resolution < MIN_RESOLUTION_M:
        raise ValueError(f"resolution must be > 0 m/px and at least {MIN_RESOLUTION_M:g} m/px (the thesis's is 0.005), "
                         f"got {resolution!r}")  # fmt: skip
    layer_step = check_real(layer_step, "layer_step", 0.0, MAX_HEIGHT_M, "m")
    step = check_real(step, "step", 0.0, MAX_STEP_PX, "px")
    if step < MIN_STEP_PX:
        raise ValueError(f"step must be > 0 px and at least {MIN_STEP_PX} px (the bumpiness sampling step; the thesis's is "
                         f"1 px), got {step!r}")  # fmt: skip
    if stop_flat is not None and not isinstance(stop_flat, (bool, np.bool_)):
        raise ValueError(f"stop_flat must be True, False or None (the method's default), got {stop_flat!r}")
    if not isinstance(equalize, (bool, np.bool_)):
        raise ValueError(f"equalize must be True or False, got {equalize!r}")
    return resolution, layer_step, step


def check_seed(seed) -> int:
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, (bool, np.bool_)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    return int(seed)


def _check_height(height: np.ndarray, mask: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    h = np.asarray(height)
    if h.ndim != 2 or min(h.shape) < 8:
        raise ValueError(f"height must be an (H, W) map with H, W >= 8, got shape {h.shape}")
    if not np.issubdtype(h.dtype, np.floating):
        raise ValueError(f"height must be float metres above the table, got dtype {h.dtype}")
    if np.isinf(h).any():
        raise ValueError("height must not hold inf (use 0 or NaN off the garment)")
    nan = np.isnan(h)
    if mask is None:
        m = ~nan & (h > 0)
    else:
        m = np.asarray(mask)
        if m.shape != h.shape:
            raise ValueError(f"mask must have the height map's shape {h.shape}, got {m.shape}")
        if m.dtype != bool and not np.issubdtype(m.dtype, np.integer):
            raise ValueError(f"mask must be bool or integer, got dtype {m.dtype}")
        m = m.astype(bool)
        if (m & nan).any():
            raise ValueError(f"height is NaN on {int((m & nan).sum())} pixels inside the mask")
    if (h[m] < -1e-6).any():
        raise ValueError(f"height must be >= 0 m above the table on the garment, got min {float(h[m].min()):.4g}")
    if m.any() and float(h[m].max()) > MAX_HEIGHT_M:
        raise ValueError(f"height must be metres above the table (a folded garment stands centimetres high, at most "
                         f"{MAX_HEIGHT_M} m here), got max {float(h[m].max()):.4g}: is the map in another unit?")  # fmt: skip
    return np.where(nan, 0.0, h).astype(np.float32), m


def plan_unfold(
    height: np.ndarray,
    mask: np.ndarray | None = None,
    resolution: float = 0.005,
    method: str = "thesis",
    *,
    rule: str | None = None,
    clustering: str | None = None,
    pick: str | None = None,
    start: str | None = None,
    stop_flat: bool | None = None,
    layer_step: float = LAYER_STEP,
    step: float = SAMPLE_STEP,
    equalize: bool = False,
) -> UnfoldPlan:
    """Plan one unfolding action on a top-view height map.

    ``height`` (H, W) float, metres above the table, 0 or NaN off the garment; ``mask`` (H, W)
    bool (default: height > 0); ``resolution`` m/px (the metric outputs in ``stages``);
    ``method`` "thesis" or "ours" (`METHODS`), whose stage options these override:
    ``clustering`` "watershed" (thesis) or "threshold" (`clustering.threshold_clusters`);
    ``rule`` "bumpiness" (thesis), "steps" or "crease" (see `pick_place`); ``pick`` "extend"
    (thesis) or "farthest" (see `pick_place`); ``start`` of the candidate paths: "highest"
    (thesis: the highest point of the highest region) or "centre" (the region's pixel farthest
    from its boundary; a sloping flap's highest point sits on its crease); ``stop_flat``: no
    action, ``unfolded=True``, when the highest region is less than half a layer
    (``layer_step``) above the lowest layer. ``equalize`` the watershed clustering's histogram
    equalisation (off by default, see `clustering`).
    Settings are checked for type and range: ``resolution`` a real number in
    [`MIN_RESOLUTION_M`, `MAX_RESOLUTION_M`] m/px, ``layer_step`` in (0, `MAX_HEIGHT_M`] m, ``step`` in
    [`MIN_STEP_PX`, `MAX_STEP_PX`] px, ``stop_flat`` a bool or None, ``equalize`` a bool, the
    names strings of their options. Bad settings, and an empty mask, raise ValueError."""
    _choice(method, "method", METHODS)
    resolution, layer_step, step = _check_settings(resolution, layer_step, step, stop_flat, equalize)
    opts = dict(METHODS[method])
    for k, v in (("rule", rule), ("clustering", clustering), ("pick", pick), ("start", start), ("stop_flat", stop_flat)):
        if v is not None:
            opts[k] = v
    rule = _choice(opts["rule"], "rule", RULES)
    start = _choice(opts["start"], "start", STARTS)
    pick = _choice(opts["pick"], "pick", PICKS)
    clustering = _choice(opts["clustering"], "clustering", CLUSTERINGS)
    h, m = _check_height(height, mask)
    m = largest_blob(m)  # garment_contour takes the largest blob of this again: cheap on one blob
    if m.sum() < MIN_GARMENT_PX:
        raise ValueError(f"the garment mask has {int(m.sum())} pixels; need >= {MIN_GARMENT_PX} (empty or no garment)")
    if m.all():
        raise ValueError("the garment mask covers the whole map: no table is visible, so no contour can be found")
    contour = garment_contour(m)
    empty = np.zeros(0)

    def done(reason: str, clusters=None, cands=None) -> UnfoldPlan:
        b = cands.bumpiness[cands.kept] if cands is not None else empty
        stages = {"garment_area_m2": float(m.sum() * resolution**2)}
        if clusters is not None:
            stages["highest_region_share"] = share
        return UnfoldPlan(None, None, None, b, m, contour, clusters, cands, rule, resolution, True, reason, stages=stages)

    cl = cluster_heights(h, m, equalize=equalize) if clustering == "watershed" else threshold_clusters(h, m, layer_step)
    region = cl.labels == cl.highest
    share = float(region.sum() / m.sum())
    base = float(np.percentile(h[m], 10))  # the lowest layer (a flap may cover most of the garment)
    top = float(cl.medians[cl.highest])
    if opts["stop_flat"] and top - base < layer_step / 2:
        return done(f"no layer step: highest region {top * 1e3:.1f} mm vs lowest layer {base * 1e3:.1f} mm", cl)
    if start == "highest":
        origin = np.array(cl.highest_point, float)
    else:
        import cv2

        dist = cv2.distanceTransform(np.pad(region, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
        origin = np.array(np.unravel_index(int(np.argmax(dist)), dist.shape), float)
    stages = {}
    flap = region
    if rule == "crease":
        # every folded-over pixel, not only the highest region: where a flap crosses a gap of
        # the layer below (between trouser legs) its two-layer part falls apart in pieces
        flap = _folded(cl, m, base + layer_step / 2)
        cands = None
        k, e0, e1, scores = crease_edge(contour, flap, m)
        if k < 0:
            return done("no contour edge has the folded-over layer inside it", cl)
        stages["crease_scores"] = scores.tolist()
        flap = _touching(flap, e0, e1)
        through = 0.5 * (contour[k] + contour[(k + 1) % len(contour)])
    else:
        cands = candidate_paths(contour, origin, cl.clustered, m, region, step, layer_step / 2)
        k = choose_fold_edge(cands, rule)
        if k < 0:
            return done("every candidate path crosses the contour", cl, cands)
        e0, e1 = contour[k], contour[(k + 1) % len(contour)]
        through = cands.midpoints[k]
    pick_px = pick_point(flap, e0, e1, through, origin) if pick == "extend" else farthest_point(flap, e0, e1, PICK_ERODE)
    place = mirror(pick_px[None, :], e0, e1)[0]
    stages.update({
        "garment_area_m2": float(m.sum() * resolution**2),
        "highest_region_area_m2": float(region.sum() * resolution**2),
        "highest_region_share": share,
        "layer_step_m": top - base,
        "fold_edge_index": k,
        "path_start_px": origin.tolist(),
        "drag_m": float(np.linalg.norm(place - pick_px) * resolution),
    })  # fmt: skip
    return UnfoldPlan(
        (int(pick_px[0]), int(pick_px[1])),
        (float(place[0]), float(place[1])),
        ((float(e0[0]), float(e0[1])), (float(e1[0]), float(e1[1]))),
        cands.bumpiness[cands.kept] if cands is not None else empty,
        m,
        contour,
        cl,
        cands,
        rule,
        resolution,
        stages=stages,
    )


def _folded(cl: Clusters, mask: np.ndarray, level: float) -> np.ndarray:
    """(H, W) bool: the regions whose median is above ``level`` (m), less components under
    `MIN_FOLDED_SHARE` of the garment (specks of noise)."""
    from scipy import ndimage as ndi

    up = mask & (cl.clustered > level)
    lab, n = ndi.label(up)
    if n == 0:
        return up
    sizes = np.bincount(lab.ravel(), minlength=n + 1)
    keep = sizes >= MIN_FOLDED_SHARE * mask.sum()
    keep[0] = False
    return keep[lab]


def _touching(folded: np.ndarray, e0: np.ndarray, e1: np.ndarray, reach: float = 2 * CREASE_INSET) -> np.ndarray:
    """The components of ``folded`` that come within ``reach`` px of the segment e0-e1 (a
    flap hangs from its crease; a wrinkle's bump elsewhere is not it); all when none does."""
    from scipy import ndimage as ndi

    lab, n = ndi.label(folded)
    rc = np.argwhere(folded).astype(float)
    d = e1 - e0
    t = np.clip(((rc - e0) @ d) / max(float(d @ d), 1e-12), 0.0, 1.0)
    near = np.linalg.norm(rc - (e0 + t[:, None] * d), axis=1) <= reach
    keep = np.zeros(n + 1, bool)
    keep[np.unique(lab[folded][near])] = True
    keep[0] = False
    return keep[lab] if keep.any() else folded


def _attach(plan: UnfoldPlan, hm: HeightMap, **stages) -> UnfoldPlan:
    plan.heightmap = hm
    plan.stages.update(stages)
    return plan


def plan_unfold_cloud(
    points: np.ndarray,
    resolution: float = 0.005,
    up: np.ndarray | None = None,
    seed: int = 0,
    **options,
) -> UnfoldPlan:
    """3D variant: plan from an (N, 3) point cloud (m; any frame, ``up`` away from the table,
    default +z), e.g. several fused views; ``options`` go to `plan_unfold` (method, rule, clustering,
    pick, ...). `UnfoldPlan.pick_place_points` gives the action in the cloud's frame. The map
    is bounded (`segmentation.MAX_MAP_CELLS`)."""
    check_real(resolution, "resolution", 0.0, MAX_RESOLUTION_M, "m/px")
    seg = segment_cloud(points, resolution=resolution, up=up, seed=check_seed(seed))
    plan = plan_unfold(seg.heightmap.height, seg.heightmap.mask, resolution, **options)
    return _attach(plan, seg.heightmap, segmentation=seg)


def plan_unfold_rgbd(
    rgb: np.ndarray,
    depth: np.ndarray,
    intrinsics: Intrinsics,
    resolution: float = 0.005,
    seed: int = 0,
    **options,
) -> UnfoldPlan:
    """Colour variant: plan from one top-view RGB-D image (``rgb`` (H, W, 3) uint8, ``depth``
    (H, W) float m, OpenCV camera); the action comes back in the camera frame; ``options`` go
    to `plan_unfold`."""
    check_real(resolution, "resolution", 0.0, MAX_RESOLUTION_M, "m/px")
    image_mask, hm = colour_heightmap(rgb, depth, intrinsics, resolution=resolution, seed=check_seed(seed))
    if not hm.mask.any():
        raise ValueError("the colour segmentation found no garment pixel")
    plan = plan_unfold(hm.height, hm.mask, resolution, **options)
    return _attach(plan, hm, image_mask=image_mask)
