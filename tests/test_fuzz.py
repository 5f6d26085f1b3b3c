"""Fuzz the robot-facing entry points: whatever arrays and settings come in, each returns a
result that holds what its docstring promises (finite values, shapes, actions inside the
input's bounds: checked below for every result that comes back) or raises ValueError saying
what it expected; any other exception (IndexError, ZeroDivisionError, MemoryError, ...) or an
example slower than its deadline is a failure. Inputs mix plausible values with NaN, inf,
zero, negative and huge ones, odd shapes and dtypes."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

FUZZ = settings(max_examples=40, deadline=2000, derandomize=True, suppress_health_check=[HealthCheck.too_slow], database=None)

#: a number as a careless or hostile caller might give one
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64), st.sampled_from([0.0, -1.0, 1e-9, 1e302, -1e302]))
SETTINGS = st.one_of(NUMBERS, st.floats(1e-4, 0.2))


def mostly(good, bad=NUMBERS):
    """``good`` in about three draws of four, ``bad`` in the others: enough plausible input that
    many examples return a result, whose properties the tests check (``st.one_of`` would not
    do: it draws the arbitrary floats' branch more often)."""
    return st.sampled_from([True, True, True, False]).flatmap(lambda ok: good if ok else bad)


def _only_value_errors(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # overflow in a refused input's arithmetic
        try:
            return fn(*args, **kwargs)
        except ValueError:
            return None


def _as(dtype):
    def cast(a):
        with np.errstate(over="ignore", invalid="ignore"):
            return a.astype(dtype)

    return cast


def _float_arrays(shape, elements=NUMBERS):
    """float64 or float32 arrays (drawn as float64, cast: huge values become inf in float32)."""
    return hnp.arrays(np.float64, shape, elements=elements).flatmap(lambda a: st.sampled_from([a, _as(np.float32)(a)]))


@st.composite
def height_maps(draw):
    """Top-view height maps: a folded-garment-like map (a raised flap on a base) with some
    pixels replaced by arbitrary numbers, or an arbitrary array."""
    h, w = draw(mostly(st.integers(8, 48), st.integers(4, 48))), draw(mostly(st.integers(8, 48), st.integers(4, 48)))
    if draw(mostly(st.just(True), st.just(False))):
        m = np.zeros((h, w), np.float64)
        m[h // 6 : h - h // 6, w // 6 : w - w // 6] = 0.004
        m[h // 4 : h // 2, w // 6 : w - w // 6] = 0.008
        k = draw(st.sampled_from([0, 0, 1, 3, 5]))
        for _ in range(k):
            m[draw(st.integers(0, h - 1)), draw(st.integers(0, w - 1))] = draw(mostly(st.floats(0.0, 0.012)))
        return m * draw(mostly(st.just(1.0), st.sampled_from([1e3, 1e-6])))
    return draw(_float_arrays((h, w)))


def _inside(rc, shape, margin: float = 0.0) -> bool:
    r, c = float(rc[0]), float(rc[1])
    return -margin <= r <= shape[0] - 1 + margin and -margin <= c <= shape[1] - 1 + margin


def check_unfold_plan(plan, height: np.ndarray, resolution: float) -> None:
    """What `plan_unfold` promises of a plan it returns."""
    from pipelines.unfold.pick_place import mirror

    shape = height.shape
    assert plan.resolution == resolution
    assert plan.mask.shape == shape and plan.mask.dtype == bool and plan.mask.any()
    assert plan.contour.ndim == 2 and plan.contour.shape[1] == 2 and np.isfinite(plan.contour).all()
    assert all(_inside(p, shape) for p in plan.contour)  # the outline's vertices are map pixels
    assert np.isfinite(plan.bumpiness).all() and (plan.bumpiness >= 0).all()
    assert all(np.isfinite(v).all() for v in plan.stages.values() if isinstance(v, (float, int, list)) and v != [])
    assert np.isfinite(plan.stages["garment_area_m2"]) and plan.stages["garment_area_m2"] > 0
    if plan.unfolded:
        assert plan.pick_px is plan.place_px is plan.fold_edge is None and plan.reason
        return
    (r, c), place, (e0, e1) = plan.pick_px, np.array(plan.place_px), np.array(plan.fold_edge)
    assert isinstance(r, int) and isinstance(c, int)
    # the pick is a pixel of the garment: the flap is part of the garment's mask
    assert _inside((r, c), shape) and plan.mask[r, c], (plan.pick_px, shape)
    # the fold edge is a contour edge (refitted to outline pixels within 2 px of it: its ends
    # stay on the edge's line, near its vertices): inside the map up to that band
    assert np.isfinite([e0, e1]).all() and _inside(e0, shape, 2.0) and _inside(e1, shape, 2.0) and np.linalg.norm(e1 - e0) > 0
    # the place is the pick mirrored about the fold edge: where the flap lay before it was
    # folded, which may be off the map (a cloud's map is the garment's box plus 4 px), but no
    # farther from the map than the mirror of a map pixel about a line through the map: one
    # diagonal
    assert np.isfinite(place).all()
    assert np.allclose(mirror(np.array([[r, c]], float), e0, e1)[0], place, atol=1e-6)
    assert _inside(place, shape, float(np.hypot(*shape))), (place, shape)
    assert np.isfinite(plan.stages["drag_m"]) and plan.stages["drag_m"] >= 0


@FUZZ
@given(height_maps(), st.sampled_from(["thesis", "ours"]), mostly(st.floats(1e-3, 0.02), SETTINGS),
       mostly(st.floats(0.001, 0.006), SETTINGS), mostly(st.floats(0.5, 3.0), SETTINGS), st.booleans())  # fmt: skip
def test_plan_unfold_picks_on_the_garment_and_places_at_its_mirror_or_raises_value_error(height, method, resolution, layer_step,
                                                                                         step, with_mask):  # fmt: skip
    from pipelines.unfold import plan_unfold

    mask = np.isfinite(height) & (height > 0) if with_mask else None
    plan = _only_value_errors(plan_unfold, height, mask, resolution, method, layer_step=layer_step, step=step)
    if plan is not None:
        check_unfold_plan(plan, height, resolution)


@st.composite
def clouds(draw):
    """(N, 3) clouds: a noisy patch of a plane (possibly tilted, offset, with outliers) or an
    arbitrary array of any width."""
    n = draw(mostly(st.integers(50, 300), st.integers(0, 300)))
    if draw(mostly(st.just(True), st.just(False))):
        rng = np.random.default_rng(draw(st.integers(0, 2**16)))
        pts = np.c_[rng.uniform(-0.1, 0.1, (n, 2)), rng.normal(0, 0.001, n)]
        pts[:, 2] += draw(st.floats(-1, 1)) * pts[:, 0] + draw(st.floats(-2, 2))
        for _ in range(draw(st.sampled_from([0, 0, 1, 3]))):
            if n:
                pts[draw(st.integers(0, n - 1)), draw(st.integers(0, 2))] = draw(NUMBERS)
        return pts
    return draw(_float_arrays((n, draw(st.sampled_from([3, 3, 2, 4])))))


#: viewpoints: above every plane patch of `clouds` (mostly), or the origin, one that a patch
#: may hold, or arbitrary arrays
VIEWPOINTS = mostly(
    st.just([0.0, 0.0, 5.0]),
    st.one_of(st.none(), st.just([0.0, 0.0, 1.0]), hnp.arrays(np.float64, st.sampled_from([(3,), (2,)]), elements=NUMBERS)),
)


def check_wild(out, n: int) -> None:
    """WiLD of N points: (N,) floats, NaN only where a normal is undefined (at most half the
    points: `MIN_NEIGHBOURED_SHARE`), the rest in [-1, 1] (a unit normal dotted with a mean of
    unit normals; 1e-6 for the voxel method's FFT round-off)."""
    from pipelines.iron.descriptors import MIN_NEIGHBOURED_SHARE

    assert isinstance(out, np.ndarray) and out.shape == (n,) and out.dtype.kind == "f"
    ok = np.isfinite(out)
    assert not np.isinf(out).any() and ok.mean() >= MIN_NEIGHBOURED_SHARE
    assert np.all(np.abs(out[ok]) <= 1 + 1e-6), out[ok][np.abs(out[ok]) > 1 + 1e-6][:5]


RADII = mostly(st.floats(0.01, 0.05), SETTINGS)


@FUZZ
@given(clouds(), RADII, RADII, VIEWPOINTS, st.sampled_from(["exact", "voxel"]))
def test_wild_returns_one_value_in_minus_one_to_one_per_point_or_raises_value_error(points, radius, normal_radius, viewpoint,
                                                                                    method):  # fmt: skip
    from pipelines.iron import wild

    out = _only_value_errors(wild, points, radius=radius, normal_radius=normal_radius, viewpoint=viewpoint, method=method)
    if out is not None:
        check_wild(out, len(points))


@FUZZ
@given(clouds(), RADII, mostly(st.floats(0.05, 0.2), SETTINGS), VIEWPOINTS, mostly(st.integers(1, 8), st.sampled_from([-1, 0, 10**6])))
def test_rsd_returns_ordered_radii_up_to_the_plane_radius_or_raises_value_error(points, radius, plane_radius, viewpoint, nr_subdiv):
    from pipelines.iron import rsd

    out = _only_value_errors(rsd, points, radius=radius, plane_radius=plane_radius, viewpoint=viewpoint, nr_subdiv=nr_subdiv)
    if out is not None:
        lo, hi = out
        assert lo.shape == hi.shape == (len(points),)
        ok = np.isfinite(lo)
        assert np.array_equal(ok, np.isfinite(hi)) and ok.mean() >= 0.5  # NaN where the normal is undefined, both
        # r_min <= r_max, both >= 0 and capped at the plane radius (x 1.1: PCL's correction of r_min)
        assert np.all((0 <= lo[ok]) & (lo[ok] <= hi[ok]) & (hi[ok] <= 1.1 * plane_radius * (1 + 1e-12)))


@st.composite
def ironing_scans(draw):
    """The synthetic board scene of `test_iron_plan` (subsampled, with arbitrary points and
    colours of any dtype), or an arbitrary small cloud."""
    from tests.test_iron_plan import scene

    if draw(st.integers(0, 3)) == 0:
        return draw(clouds()), None
    pts, cols, _, _ = scene(step=0.008)
    rng = np.random.default_rng(draw(st.integers(0, 2**16)))
    keep = rng.random(len(pts)) < draw(st.floats(0.05, 1.0))
    pts, cols = pts[keep], cols[keep]
    for _ in range(draw(st.integers(0, 3))):
        if len(pts):
            pts[draw(st.integers(0, len(pts) - 1)), draw(st.integers(0, 2))] = draw(NUMBERS)
    kind = draw(mostly(st.sampled_from(["uint8", "unit", "none"]), st.sampled_from(["255", "int"])))
    colours = {"uint8": cols, "unit": cols / 255.0, "255": cols.astype(np.float64), "none": None, "int": cols.astype(np.int16)}[kind]
    return pts, colours


def check_ironing_plan(plan, points: np.ndarray) -> None:
    """What `plan_ironing` promises of a plan it returns."""
    n = len(points)
    garment = plan.segmentation.garment
    assert garment.shape == (n,) and garment.dtype == bool and garment.any()
    assert plan.wrinkle_mask.shape == (n,) and plan.wrinkle_mask.dtype == bool
    assert not (plan.wrinkle_mask & ~garment).any()  # False off the garment
    assert np.isfinite(plan.wrinkleness) and 0.0 <= plan.wrinkleness <= 1.0
    assert plan.wild.shape == (n,) and np.isnan(plan.wild[~garment]).all()
    w = plan.wild[garment]
    assert not np.isinf(w).any() and np.all(np.abs(w[np.isfinite(w)]) <= 1 + 1e-6)
    wp = plan.waypoints
    assert wp.ndim == 2 and wp.shape[1] == 3 and np.isfinite(wp).all()
    # every waypoint is a cloud point taken into the board frame and back (an orthonormal
    # frame): inside the cloud's bounding box up to float64 round-off, 1e-9 of its scale
    lo, hi = points.min(axis=0), points.max(axis=0)
    margin = 1e-9 * (1.0 + np.abs(points).max())  # a 1e302 outlier: margin 1e293, still finite
    assert np.all((wp >= lo - margin) & (wp <= hi + margin)), (wp, lo, hi)
    assert np.isfinite(plan.stages["footprint_m2"]) and plan.stages["footprint_m2"] >= 0


@settings(FUZZ, max_examples=12, deadline=8000)
@given(ironing_scans(), mostly(st.one_of(st.just((0.4, 0.95)), st.tuples(st.floats(0.0, 0.45), st.floats(0.55, 1.0))),
                               st.tuples(NUMBERS, NUMBERS)),
       mostly(st.sampled_from([0.005, 0.008]), st.sampled_from([0.0, -0.01, np.nan, 1e-7, 1e300])))  # fmt: skip
def test_plan_ironing_returns_waypoints_in_the_cloud_and_a_mask_per_point_or_raises_value_error(scan, band, resolution):
    from pipelines.iron import plan_ironing

    points, colours = scan
    plan = _only_value_errors(plan_ironing, points, colours, band=band, resolution=resolution)
    if plan is not None:
        check_ironing_plan(plan, points)


@pytest.fixture(scope="module")
def predictors():
    import torch

    from models.foldnet import FoldNet
    from models.hangnet import HangNet
    from pipelines.fold import StripStateEstimator
    from pipelines.hang import HangPredictor

    torch.manual_seed(0)
    return HangPredictor(HangNet("classification").eval()), StripStateEstimator(FoldNet(input_size=32).eval())


DEPTHS = hnp.arrays(np.float64, st.sampled_from([(240, 320), (1, 240, 320), (240, 321), (0, 240, 320)]),
                    elements=st.one_of(st.floats(0.2, 5.0), st.sampled_from([0.0, -1.0, np.inf, -np.inf, np.nan, 1e30]))).flatmap(
    lambda a: st.sampled_from([a, _as(np.float32)(a), _as(np.uint16)(np.nan_to_num(a, posinf=0, neginf=0))]))  # fmt: skip
IMAGE_SHAPES = st.sampled_from([(224, 224, 3), (1, 224, 224, 3), (224, 224), (0, 224, 224, 3)])
IMAGES = hnp.arrays(st.sampled_from([np.uint8, np.float32, np.int64]), IMAGE_SHAPES, elements=st.integers(0, 255))


@settings(FUZZ, max_examples=25)
@given(DEPTHS, IMAGES)
def test_predictors_return_finite_outputs_of_the_input_batch_shape_or_a_value_error(predictors, depth, rgb):
    hang, fold = predictors
    p = _only_value_errors(hang.predict, depth)
    if p is not None:
        assert np.shape(p) == depth.shape[:-2] and np.all(np.isfinite(p)) and np.all((0 <= p) & (p <= 1))  # P(fall)
    m = _only_value_errors(fold.predict, rgb)
    if m is not None:
        assert m.shape == (*rgb.shape[:-3], 241, 3) and m.dtype == np.float32 and np.all(np.isfinite(m))
