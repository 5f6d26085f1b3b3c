"""Eq. 7.8 (the mean over the 241 points of the Euclidean error, metres) per test frame, its
summary and breakdowns (thesis figure 7.14: by folding path, by simulation frame, by camera
viewpoint), and what a network must beat: the mean training shape, and the mean training
shape of the same path type at the same frame index."""

from __future__ import annotations

import numpy as np

#: Thesis 7.4: mean error on its 5,712 synthetic test frames, metres.
THESIS = {"mean_error_m": 0.008, "std_m": 0.0037, "best_m": [0.002, 0.003], "worst_m": [0.03, 0.04]}
FRAME_BINS = (0, 50, 100, 150, 200, 251)
ELEVATION_BINS = (0.0, 30.0, 45.0, 60.0, 75.0, 90.1)  # degrees above the table
AZIMUTH_BINS = (-180.0, -90.0, 0.0, 90.0, 180.1)  # degrees about the strip's z axis
DISTANCE_BINS = (0.0, 0.6, 0.7, 0.8, 10.0)  # m, camera to its target (the thesis: closer cameras do best)


def point_error(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(N, 241, 3) m each -> (N,) eq. 7.8 errors, m."""
    return np.linalg.norm(np.asarray(pred, float) - np.asarray(truth, float), axis=-1).mean(-1)


def summary(err: np.ndarray) -> dict:
    err = np.asarray(err, float)
    if not len(err):
        return {"num": 0}
    return {"num": int(len(err)), "mean_m": float(err.mean()), "std_m": float(err.std()), "best_m": float(err.min()),
            "worst_m": float(err.max()), "median_m": float(np.median(err))}  # fmt: skip


def by_bins(err: np.ndarray, values: np.ndarray, edges) -> list[dict]:
    """``summary`` per [edges[i], edges[i+1]) bin of ``values``."""
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (values >= lo) & (values < hi)
        out.append({"from": float(lo), "to": float(hi), **summary(err[m])})
    return out


def baselines(train_mid: np.ndarray, train_type: np.ndarray, train_frame: np.ndarray, test_mid: np.ndarray, test_type: np.ndarray,
              test_frame: np.ndarray) -> dict:  # fmt: skip
    """The mean training midline for every test frame, and the mean training midline of the
    same (path type, frame index) (falls back to the overall mean where the training split has
    none): their eq. 7.8 errors on the test frames."""
    mean = train_mid.mean(0)
    per = {}
    for key in set(zip(test_type.tolist(), test_frame.tolist())):
        m = (train_type == key[0]) & (train_frame == key[1])
        per[key] = train_mid[m].mean(0) if m.any() else mean
    cond = np.stack([per[(t, f)] for t, f in zip(test_type.tolist(), test_frame.tolist())])
    return {"mean_shape": summary(point_error(np.broadcast_to(mean, test_mid.shape), test_mid)),
            "mean_shape_per_path_type_and_frame": summary(point_error(cond, test_mid))}  # fmt: skip


def extremes(err: np.ndarray, k: int) -> dict[str, list[int]]:
    """Indices into ``err`` of the ``k`` best, the ``k`` around the median and the ``k`` worst
    frames (figure 7.13's kind of grid), each in increasing error."""
    order = np.argsort(np.asarray(err, float), kind="stable")
    k = min(k, len(order))
    mid = max(0, len(order) // 2 - k // 2)
    return {"best": order[:k].tolist(), "median": order[mid : mid + k].tolist(), "worst": order[len(order) - k :].tolist()}
