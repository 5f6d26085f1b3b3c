"""Wrinkle mask, top view, cleaning, skeleton path and waypoints on synthetic garments."""

from __future__ import annotations

import numpy as np

from pipelines.iron.path import clean_mask, skeleton_path, top_view, waypoints_3d, wrinkle_mask, wrinkleness


def test_wrinkle_band_and_wrinkleness():
    v = np.array([0.0, 0.5, 0.96, 1.0, np.nan, 0.3])
    m = wrinkle_mask(v)  # normalised: 0, .5, .96, 1, nan, .3
    assert m.tolist() == [False, True, False, False, False, False]
    assert wrinkleness(m) == 1 / 6


def test_percentile_normalisation_ignores_one_outlier_that_moves_the_min_max_band():
    import pytest

    rng = np.random.default_rng(0)
    v = np.r_[rng.uniform(0.8, 1.0, 999), np.nan]
    outlier = v.copy()
    outlier[0] = 0.1  # one point far below the rest
    a, b = wrinkle_mask(v, (0.4, 0.95)), wrinkle_mask(outlier, (0.4, 0.95))
    assert (a[1:] != b[1:]).mean() > 0.3  # min-max: the band moves for every point
    p, q = wrinkle_mask(v, (0.4, 0.95), "percentile"), wrinkle_mask(outlier, (0.4, 0.95), "percentile")
    assert (p[1:] != q[1:]).mean() < 0.01 and not p[-1] and not q[0]
    with pytest.raises(ValueError, match="normalise must be one of"):
        wrinkle_mask(v, normalise="zscore")


def test_top_view_keeps_the_highest_point_per_cell():
    pts = np.array([[0.001, 0.001, 0.0], [0.002, 0.002, 0.01], [0.012, 0.001, 0.0]])
    tv = top_view(pts, 0.005)
    assert tv.index.shape == (1, 3) and tv.index[0, 0] == 1 and tv.index[0, 2] == 2 and tv.index[0, 1] == -1
    assert tv.image(np.array([False, True, False])).tolist() == [[True, False, False]]


def test_path_runs_along_a_wrinkle_from_the_interior_to_the_rim():
    garment = np.zeros((100, 160), bool)
    garment[10:90, 10:150] = True
    wr = np.zeros_like(garment)
    wr[44:56, 40:149] = True  # a 12 px wide wrinkle from the interior to the right rim
    wr[5:8, 10:150] = True  # a thin rim-like stroke: removed by the cleaning
    blob = clean_mask(wr)
    assert not blob[5:8].any() and blob[50, 60:140].all()
    path = skeleton_path(blob, garment)
    assert len(path) > 50
    assert path[0][1] < path[-1][1]  # starts inside (left end), ends near the rim (right end)
    assert np.abs(path[:, 0] - 49.5).max() <= 3
    pts = np.c_[np.argwhere(garment)[:, 1] * 0.005, np.argwhere(garment)[:, 0] * 0.005, np.zeros(garment.sum())]
    tv = top_view(pts, 0.005)
    rows0, cols0 = np.flatnonzero(garment.any(1))[0], np.flatnonzero(garment.any(0))[0]
    wp = waypoints_3d(path - [rows0, cols0], tv, pts)
    assert wp.shape[1] == 3 and len(wp) >= len(path) // 4
    assert wp[0, 0] < wp[-1, 0]
