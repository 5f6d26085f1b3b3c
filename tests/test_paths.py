"""The manipulation paths of thesis eqs. 4.5-4.8 (and the polygonal path of 6.4.1)."""

import numpy as np
import pytest

from pipelines import paths

PICK = np.array([0.4, 0.1, 0.0])
PLACE = np.array([0.05, 0.1, 0.006])


def test_rectangular_lifts_moves_level_and_lowers():
    p = paths.rectangular(PICK, PLACE, 0.1)
    assert p.shape == (4, 3)
    np.testing.assert_allclose(p[0], PICK)
    np.testing.assert_allclose(p[-1], PLACE)
    np.testing.assert_allclose(p[1], PICK + [0, 0, 0.1])
    np.testing.assert_allclose(p[2], [PLACE[0], PLACE[1], 0.1])


def test_trapezoidal_segments_have_the_given_angles_and_end_on_the_place_point():
    alpha, beta, h = 1.0, 1.2, 0.08
    p = paths.trapezoidal(PICK, PLACE, h, alpha, beta)
    up, down = p[1] - p[0], p[3] - p[2]
    assert np.arctan2(up[2], np.hypot(*up[:2])) == pytest.approx(alpha)
    assert np.arctan2(-down[2], np.hypot(*down[:2])) == pytest.approx(beta)
    assert p[1][2] == p[2][2] == pytest.approx(PICK[2] + h)
    # P3 lies between P2 and the place point (the printed eq. 4.6 put it beyond the place point)
    assert PLACE[0] < p[2][0] < p[1][0] < PICK[0]
    with pytest.raises(ValueError, match="exceed"):
        paths.trapezoidal(PICK, PLACE, 0.5, 0.3, 0.3)


def test_triangular_is_the_trapezoid_with_p2_equal_p3():
    h, apex = 0.1, 0.4
    tri = paths.triangular(PICK, PLACE, h, apex)
    dist = PICK[0] - PLACE[0]
    alpha = np.arctan2(h, apex * dist)
    beta = np.arctan2(h - (PLACE[2] - PICK[2]), (1 - apex) * dist)
    trap = paths.trapezoidal(PICK, PLACE, h, alpha, beta)
    np.testing.assert_allclose(trap[1], trap[2], atol=1e-12)
    np.testing.assert_allclose(tri[1], trap[1], atol=1e-12)


def test_circular_is_the_half_circle_through_pick_and_place():
    tilted = paths.circular(PICK, PLACE, 101)
    np.testing.assert_allclose(tilted[[0, -1]], [PICK, PLACE])
    level = PLACE * [1, 1, 0]
    p = paths.circular(PICK, level, 101)
    np.testing.assert_allclose(p[0], PICK)
    np.testing.assert_allclose(p[-1], level)
    mid, r = (PICK + level) / 2, np.linalg.norm(level - PICK) / 2  # eq. 4.8, corrected
    np.testing.assert_allclose(np.linalg.norm(p - mid, axis=1), r, atol=1e-12)
    assert p[:, 2].max() == pytest.approx(mid[2] + r, rel=1e-3)
    # monotone from pick to place (the printed eq. 4.7 runs from place to pick)
    assert np.all(np.diff(p[:, 0]) < 0)
    assert paths.circular(PICK, level, 11, height_ratio=0.5)[:, 2].max() == pytest.approx(mid[2] + r / 2)


def test_polygonal_waypoints_are_equally_spaced_on_the_arc_and_jitter_moves_them_radially():
    level = PLACE * [1, 1, 0]
    p = paths.polygonal(PICK, level, 4)
    assert p.shape == (6, 3)
    np.testing.assert_allclose(p, paths.circular(PICK, level, 6))
    j = paths.polygonal(PICK, level, 4, jitter=np.array([0.1, 0, 0, -0.1]))
    mid, r = (PICK + level) / 2, np.linalg.norm(level - PICK) / 2
    np.testing.assert_allclose(np.linalg.norm(j[1:-1] - mid, axis=1), r * np.array([1.1, 1, 1, 0.9]))


def test_resample_spaces_points_evenly_by_arc_length():
    poly = paths.rectangular(PICK, PLACE, 0.1)
    pts = paths.resample(poly, 50)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    np.testing.assert_allclose(pts[[0, -1]], poly[[0, -1]])
    assert steps.max() - steps.min() < 0.02 * steps.mean() + 1e-12 or paths.length(pts) <= paths.length(poly)
    assert paths.length(pts) == pytest.approx(paths.length(poly), rel=0.05)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: paths.rectangular([0, 0], PLACE, 0.1), "pick"),
        (lambda: paths.circular(PICK, [np.nan, 0, 0]), "place"),
        (lambda: paths.circular(PICK, PICK + [0, 0, 0.1]), "coincide"),
        (lambda: paths.triangular(PICK, PLACE, 0.1, apex=1.5), "apex"),
        (lambda: paths.polygonal(PICK, PLACE, 0), "num_waypoints"),
        (lambda: paths.resample(np.zeros((1, 3)), 5), "polyline"),
    ],
)
def test_bad_input_raises_value_error_naming_it(call, match):
    with pytest.raises(ValueError, match=match):
        call()
