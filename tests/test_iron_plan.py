"""plan_ironing on a synthetic scene: floor, board, a garment with one soft wrinkle."""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.iron.plan import plan_ironing


def scene(seed: int = 0, step: float = 0.004):
    rng = np.random.default_rng(seed)
    g = np.arange(-1.0, 1.0, 0.02)
    fx, fy = np.meshgrid(g, g)
    floor = np.c_[fx.ravel(), fy.ravel(), np.zeros(fx.size)]
    bx, by = np.meshgrid(np.arange(-0.6, 0.6, step), np.arange(-0.2, 0.2, step))
    board = np.c_[bx.ravel(), by.ravel(), np.full(bx.size, 0.9)]
    inside = (np.abs(board[:, 0]) < 0.3) & (np.abs(board[:, 1]) < 0.15)
    board_only = board[~inside]
    garment = board[inside].copy()
    x = garment[:, 0]
    garment[:, 2] = 0.9 + 0.004 + 0.015 * np.exp(-((garment[:, 1] / 0.04) ** 2)) * (x > -0.2)  # a soft ridge along x
    pts = np.vstack([floor, board_only, garment])
    pts += rng.normal(0, 0.0003, pts.shape)
    grey = np.full((len(floor), 3), 90)
    cover = np.full((len(board_only), 3), [200, 200, 205])
    blue = np.full((len(garment), 3), [40, 90, 180])
    cols = np.vstack([grey, cover, blue])
    truth = np.r_[np.zeros(len(floor) + len(board_only), bool), (np.abs(garment[:, 1]) < 0.08) & (x > -0.2)]
    garment_truth = np.r_[np.zeros(len(floor) + len(board_only), bool), np.ones(len(garment), bool)]
    return pts, cols.astype(np.uint8), truth, garment_truth


def ridge_scene(seed: int = 0, step: float = 0.0025, height: float = 0.025):
    """A 0.48 x 0.30 m sheet on the board with one ridge ``height`` m high and about 6 cm wide
    (Gaussian, 2 cm scale) along x, rising over 3 cm from x = -0.08 m and running to the
    sheet's rim at x = 0.24 m; points on a 2.5 mm grid as the replay's voxelised scan."""
    rng = np.random.default_rng(seed)
    fx, fy = np.meshgrid(np.arange(-1.0, 1.0, 0.02), np.arange(-1.0, 1.0, 0.02))
    floor = np.c_[fx.ravel(), fy.ravel(), np.zeros(fx.size)]
    bx, by = np.meshgrid(np.arange(-0.6, 0.6, step), np.arange(-0.2, 0.2, step))
    board = np.c_[bx.ravel(), by.ravel(), np.full(bx.size, 0.9)]
    inside = (np.abs(board[:, 0]) < 0.24) & (np.abs(board[:, 1]) < 0.15)
    garment = board[inside].copy()
    along = np.clip((garment[:, 0] + 0.08) / 0.03, 0, 1)
    garment[:, 2] = 0.904 + height * along * np.exp(-((garment[:, 1] / 0.02) ** 2))
    pts = np.vstack([floor, board[~inside], garment])
    pts += rng.normal(0, 0.0003, pts.shape)
    cols = np.vstack([np.full((len(floor), 3), 90), np.full(((~inside).sum(), 3), [200, 200, 205]),
                      np.full((len(garment), 3), [40, 90, 180])])  # fmt: skip
    return pts, cols.astype(np.uint8), len(pts) - len(garment)


def test_the_segmentation_keeps_a_ridge_2_5_cm_above_the_board():
    pts, cols, first = ridge_scene()
    seg = plan_ironing(pts, cols).segmentation
    assert seg.garment[first:].mean() > 0.99 and not seg.garment[:first].any()


@pytest.mark.parametrize("band", [(0.4, 0.95), (0.0, 0.85)])
def test_the_plan_follows_a_ridge_from_the_interior_to_the_rim(band):
    # the mask order of the thesis: the closing cleans the garment's occupancy mask, not the
    # wrinkle flags (whose strokes on this ridge are 1-3 px wide and would vanish under it)
    pts, cols, _ = ridge_scene()
    p = plan_ironing(pts, cols, band=band)
    w = p.waypoints
    assert len(w) >= 8
    assert np.abs(w[:, 1]).max() < 0.05  # on the ridge
    assert w[:, 0].min() < -0.02 and w[-1, 0] > 0.18  # from its interior part, ending at the rim
    assert np.linalg.norm(np.diff(w[:, :2], axis=0), axis=1).max() < 0.05  # a connected path
    if band == (0.0, 0.85):  # the crest is one blob: a single pass from the interior to the rim
        assert w[0, 0] < w[-1, 0] - 0.2


@pytest.mark.parametrize("with_colours", [True, False])
def test_plan_finds_the_garment_the_wrinkle_and_a_path_along_it(with_colours):
    pts, cols, truth, garment = scene()
    p = plan_ironing(pts, cols if with_colours else None)
    seg = p.segmentation
    iou = (seg.garment & garment).sum() / (seg.garment | garment).sum()
    assert iou > 0.95
    assert abs(seg.board.offset + 0.9) < 0.005 and seg.ground is not None
    jsi = (p.wrinkle_mask & truth).sum() / (p.wrinkle_mask | truth).sum()
    assert jsi > 0.2  # the thesis band flags the ridge's flanks more than its crest (issue 6: calibrate)
    assert len(p.waypoints) >= 5
    assert np.abs(p.waypoints[:, 1]).max() < 0.05  # along the ridge
    assert np.linalg.norm(np.diff(p.waypoints[:, :2], axis=0), axis=1).max() < 0.05  # a connected path
    assert 0 < p.wrinkleness < 0.5


def test_bad_scenes_raise():
    pts, cols, _, _ = scene()
    with pytest.raises(ValueError, match="colors must be"):
        plan_ironing(pts, cols[:10])
    wall = np.c_[np.zeros(5000), np.random.default_rng(0).uniform(-1, 1, (5000, 2))]
    with pytest.raises(ValueError, match="no horizontal plane"):
        plan_ironing(wall)
    with pytest.raises(ValueError, match="NaN"):
        plan_ironing(np.full((100, 3), np.nan))
    with pytest.raises(ValueError, match="float"):
        plan_ironing(np.zeros((100, 3), np.int32))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        plan_ironing(np.zeros((100, 2)))
    with pytest.raises(ValueError, match="at least|points"):
        plan_ironing(np.zeros((0, 3)))


def test_board_is_found_behind_more_vertical_planes_than_the_first_four():
    # three walls larger than the visible board (legs, cloth hanging from its edge): RANSAC
    # takes the floor and the walls first; the board must still be found, not the floor
    pts, cols, _, garment_truth = scene()
    rng = np.random.default_rng(1)
    walls = []
    for x0 in (-0.9, 0.0, 0.9):
        wy, wz = np.meshgrid(np.arange(-1.0, 1.0, 0.005), np.arange(0.0, 0.8, 0.005))
        walls.append(np.c_[np.full(wy.size, x0 + 0.05), wy.ravel(), wz.ravel()])
    fx, fy = np.meshgrid(np.arange(-1.0, 1.0, 0.004), np.arange(-1.0, 1.0, 0.004))
    walls.append(np.c_[fx.ravel(), fy.ravel(), np.zeros(fx.size)])  # a floor denser than the walls, as a scan's is
    w = np.vstack(walls) + rng.normal(0, 0.0003, (sum(len(a) for a in walls), 3))
    plan = plan_ironing(np.vstack([pts, w]), np.vstack([cols, np.full((len(w), 3), 120, np.uint8)]))
    assert plan.segmentation.board.offset == pytest.approx(-0.9, abs=0.01)
    g = plan.segmentation.garment[: len(pts)]
    assert (g & garment_truth).sum() / (g | garment_truth).sum() > 0.9


def test_a_floor_in_two_layers_is_not_taken_for_the_board():
    # a scan's noisy floor came as two planes a few millimetres apart (an ironing rescan):
    # the board is the largest plane well above the lowest one, not the floor's larger layer
    pts, cols, _, garment_truth = scene()
    fx, fy = np.meshgrid(np.arange(-1.0, 1.0, 0.004), np.arange(-1.0, 1.0, 0.004))
    layers = [np.c_[fx.ravel(), fy.ravel(), np.full(fx.size, z)] for z in (0.0, -0.005)]
    floor = np.vstack(layers) + np.random.default_rng(2).normal(0, 0.0003, (2 * fx.size, 3))
    plan = plan_ironing(np.vstack([pts, floor]), np.vstack([cols, np.full((len(floor), 3), 90, np.uint8)]))
    assert plan.segmentation.board.offset == pytest.approx(-0.9, abs=0.01)
    g = plan.segmentation.garment[: len(pts)]
    assert (g & garment_truth).sum() / (g | garment_truth).sum() > 0.9


def test_a_bare_board_and_colours_out_of_range_are_refused():
    pts, cols, _, garment = scene()
    bare = pts[~garment]
    with pytest.raises(ValueError, match="no garment on the board: the points unlike the board lie in its plane"):
        plan_ironing(np.vstack([bare, pts[garment] * [1, 1, 0] + [0, 0, 0.9]]),
                     np.vstack([cols[~garment], np.full((garment.sum(), 3), 200, np.uint8)]))  # fmt: skip
    with pytest.raises(ValueError, match=r"float colors must be RGB in \[0, 1\], got values in \[40, 205\]"):
        plan_ironing(pts, cols.astype(np.float64))
    with pytest.raises(ValueError, match="uint8 .* got dtype int64"):
        plan_ironing(pts, cols.astype(np.int64))
    plan = plan_ironing(pts, cols.astype(np.float64) / 255)  # floats in [0, 1] are accepted
    assert plan.segmentation.garment[garment].mean() > 0.95


def test_on_the_descriptor_s_own_values_a_flat_sheet_scores_zero_and_a_ridge_does_not():
    # min-max normalisation stretches any scan's values over [0, 1], so a flat sheet still
    # flags points in the band; the raw descriptor is 1 on a plane
    pts, cols, _ = ridge_scene(height=0.0)
    flat_minmax, flat_raw = plan_ironing(pts, cols), plan_ironing(pts, cols, normalise="none")
    assert flat_minmax.wrinkleness > 0.05 and len(flat_minmax.waypoints) > 0
    assert flat_raw.wrinkleness == 0 and len(flat_raw.waypoints) == 0
    pts, cols, _ = ridge_scene()
    ridge = plan_ironing(pts, cols, normalise="none")
    assert ridge.wrinkleness > 0.01 and len(ridge.waypoints) >= 5 and np.abs(ridge.waypoints[:, 1]).max() < 0.05
