import numpy as np

from pipelines.geometry import Intrinsics
from synth import sensor

INTR = Intrinsics(288.6, 288.6, 160.0, 120.0, 320, 240)


def _plane(z: float) -> np.ndarray:
    return np.full((240, 320), z)


def test_noise_grows_with_distance_and_keeps_the_mean():
    rng = np.random.default_rng(0)
    stds = []
    for z in (0.8, 1.5, 3.0):
        noisy = sensor.apply(_plane(z), INTR, 100.0, rng, 1.0, 85.0, 0.0, 0.05)
        err = noisy[5:-5, 5:-5] - z
        assert abs(err.mean()) < 1e-3
        stds.append(err.std())
        assert stds[-1] == np.float32(stds[-1]) and abs(stds[-1] - sensor.axial_sigma(z)) < 0.1 * sensor.axial_sigma(z)
    assert stds[0] < stds[1] < stds[2]


def test_grazing_surfaces_and_edges_lose_pixels_background_stays_far():
    rng = np.random.default_rng(1)
    depth = _plane(100.0)
    depth[:, :160] = 1.0  # a wall facing the camera
    # right half: a plane whose normal is 80 deg from the optical axis (n . p = d)
    n, d = np.array([0.0, -0.985, -0.174]), -0.174 * 1.5
    v, u = np.mgrid[0:240, 160:320]
    ray_dot = n[1] * (v - INTR.cy) / INTR.fy + n[2]
    depth[:, 160:] = np.where(ray_dot < 0, d / np.minimum(ray_dot, -1e-9), 100.0)
    depth[100:140, 40:80] = 100.0  # a hole: edges around it
    out = sensor.apply(depth, INTR, 100.0, rng, 1.0, 70.0, 1.0, 0.05)
    assert np.isfinite(out).all() and out.dtype == np.float32
    assert (out[100:140, 40:80] == 100.0).all()
    assert (out[99, 45:75] == 100.0).all()  # edge band dropped with probability 1
    assert (out[50:90, 10:100] < 2.0).mean() > 0.99  # frontal wall kept
    kept = sensor.apply(depth, INTR, 100.0, rng, 1.0, 70.0, 0.0, 0.05)
    assert (kept[115:165, 200:300] == 100.0).mean() > 0.99  # seen at 71-78 deg: dropped
    assert (kept[200:235, 200:300] < 100.0).mean() > 0.99  # seen at ~57 deg: kept
