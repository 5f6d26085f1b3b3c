"""HangNet on the test split: thesis tables 7.1 (classification at threshold 0.5), 7.2 (the
200-example subset against the thesis's model and human), and the regression errors against
time (figures 7.2, 7.3), with the y error split by how far along the rack the cloth was held.

All positions in metres, world frame; errors in metres (MAE) or square metres (MSE).
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
from sklearn.metrics import confusion_matrix, precision_recall_fscore_support

from datasets.splits import load_split
from pipelines.hang import HangPredictor

#: Thesis table 7.1 (3000 test examples) and 7.2 (200-example subset, model and human).
THESIS_TABLE_7_1 = {"hanged": {"precision": 0.51, "recall": 0.32, "f1": 0.39, "support": 819},
                    "floor": {"precision": 0.78, "recall": 0.88, "f1": 0.83, "support": 2181}}  # fmt: skip
THESIS_TABLE_7_2 = {
    "model": {"hanged": {"precision": 0.60, "recall": 0.39, "f1": 0.47, "support": 54},
              "floor": {"precision": 0.80, "recall": 0.90, "f1": 0.85, "support": 146}},
    "human": {"hanged": {"precision": 0.38, "recall": 0.56, "f1": 0.45, "support": 54},
              "floor": {"precision": 0.80, "recall": 0.66, "f1": 0.72, "support": 146}},
}  # fmt: skip
CLASSES = ("hanged", "floor")  # label 0, 1


def thesis_confusion(table: dict) -> list[list[int]]:
    """The confusion matrix that a per-class recall/support table implies (rounded)."""
    h, f = table["hanged"], table["floor"]
    tp_h, tp_f = round(h["recall"] * h["support"]), round(f["recall"] * f["support"])
    return [[tp_h, h["support"] - tp_h], [f["support"] - tp_f, tp_f]]


def _batches(path: Path, rows: np.ndarray, batch: int = 64):
    with h5py.File(path, "r") as f:
        for i in range(0, len(rows), batch):
            idx = rows[i : i + batch]
            yield idx, f["depth"][idx.tolist()], f["com_trajectory"][idx.tolist()], f["fell"][idx.tolist()]


def class_report(fell: np.ndarray, pred: np.ndarray) -> dict:
    """Per-class precision, recall, F1, support and the confusion matrix (rows: truth)."""
    p, r, f1, s = precision_recall_fscore_support(fell, pred, labels=[0, 1], zero_division=0)
    out = {c: {"precision": float(p[k]), "recall": float(r[k]), "f1": float(f1[k]), "support": int(s[k])} for k, c in enumerate(CLASSES)}
    out["confusion"] = confusion_matrix(fell, pred, labels=[0, 1]).tolist()
    out["accuracy"] = float((fell == pred).mean()) if len(fell) else float("nan")
    return out


def _predict_part(predictor: HangPredictor, data: Path, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    probs, fells = [], []
    for _, depth, _, fell in _batches(data, rows):
        probs.append(np.atleast_1d(predictor.predict(depth)))
        fells.append(fell)
    return np.concatenate(probs), np.concatenate(fells).astype(int)


#: Bin edges of the P(fall) histogram in the report (20 bins of 0.05).
P_FALL_BINS = np.linspace(0.0, 1.0, 21)


def p_fall_histogram(prob: np.ndarray, fell: np.ndarray) -> dict:
    """Counts of the predicted P(fall) per bin of `P_FALL_BINS`, split by the true class."""
    return {"edges": P_FALL_BINS.round(2).tolist(),
            **{c: np.histogram(prob[fell == k], bins=P_FALL_BINS)[0].tolist() for k, c in enumerate(CLASSES)}}  # fmt: skip


def tune_threshold(prob: np.ndarray, fell: np.ndarray) -> float:
    """The P(fall) threshold that maximises the mean of the two classes' F1 (on validation)."""
    grid = np.linspace(0.05, 0.95, 91)
    scores = [np.mean(precision_recall_fscore_support(fell, (prob > t).astype(int), labels=[0, 1], zero_division=0)[2]) for t in grid]
    return float(grid[int(np.argmax(scores))])


def evaluate_classifier(predictor: HangPredictor, data: Path, subset: int = 200, seed: int = 0, tune: bool = True) -> dict:
    """Table 7.1 on the test split at the thesis's threshold 0.5, the table 7.2 subset, and
    (ours, an option) the same at a threshold tuned on the validation split."""
    split = load_split(data)
    prob, fell = _predict_part(predictor, data, split["test"])
    pred = (prob > 0.5).astype(int)
    sub = np.sort(np.random.default_rng(seed).choice(len(prob), size=min(subset, len(prob)), replace=False))
    out = {"test": class_report(fell, pred), "subset": class_report(fell[sub], pred[sub]), "subset_size": len(sub),
           "num_test": len(prob), "p_fall": prob.tolist(), "fell": fell.tolist(),
           "p_fall_histogram": p_fall_histogram(prob, fell)}  # fmt: skip
    if tune and len(split["val"]):
        t = tune_threshold(*_predict_part(predictor, data, split["val"]))
        out["tuned_threshold"] = t
        out["test_tuned"] = class_report(fell, (prob > t).astype(int))
    return out


def trajectory_errors(pred: np.ndarray, truth: np.ndarray) -> dict:
    """pred, truth (N, T, 3) m -> per step: MSE (sum over axes, mean over examples, eq. 7.1)
    and per-axis MAE and std of the absolute error."""
    err = pred - truth
    return {"mse": (err**2).sum(-1).mean(0).tolist(), "mae": np.abs(err).mean(0).tolist(), "mae_std": np.abs(err).std(0).tolist()}


#: Bands of |grasp y| (m, along the rack) for `errors_by_reach`: p0's sigma_y is 0.4 m and the
#: rack spans about y -0.54..0.50 m, so the outer bands hold cloths past the rack's ends.
REACH_EDGES = (0.0, 0.3, 0.6, 0.9, np.inf)


def errors_by_reach(pred: np.ndarray, truth: np.ndarray, grasp: np.ndarray, in_view: np.ndarray,
                    edges=REACH_EDGES) -> list[dict]:  # fmt: skip
    """The trajectory errors split by how far along the rack the cloth was held: ``pred``,
    ``truth`` (N, T, 3) m, ``grasp`` (N, 3) m (world frame), ``in_view`` (N,) bool (the CoM at
    release projects inside the image). Per band of |grasp y| (``y_to`` None: unbounded): the
    example count, the share in view, and per-axis MAE (m) at release and at the last step."""
    reach = np.abs(np.asarray(grasp)[:, 1])
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (reach >= lo) & (reach < hi)
        e = np.abs(pred[m] - truth[m])
        out.append({"y_from": float(lo), "y_to": float(hi) if np.isfinite(hi) else None, "examples": int(m.sum()),
                    "in_view": float(in_view[m].mean()) if m.any() else None,
                    "mae_release": e[:, 0].mean(0).tolist() if m.any() else None,
                    "mae_last": e[:, -1].mean(0).tolist() if m.any() else None})  # fmt: skip
    return out


def evaluate_trajectory(predictor: HangPredictor, data: Path) -> dict:
    """Errors per step on the test split, and split by the grasp's reach along the rack."""
    from pipelines.geometry import Intrinsics, project

    rows = load_split(data)["test"]
    preds, truths = [], []
    for _, depth, traj, _ in _batches(data, rows):
        preds.append(predictor.predict(depth))
        truths.append(traj)
    pred, truth = np.concatenate(preds), np.concatenate(truths)
    with h5py.File(data, "r") as f:
        grasp = f["grasp_position"][rows.tolist()]
        intr = Intrinsics.from_array(f.attrs["camera_intrinsics"])
        pose = np.asarray(f.attrs["camera_pose"], float)
    uvz = project(truth[:, 0], pose, intr)
    in_view = (uvz[:, 2] > 0) & (uvz[:, 0] >= 0) & (uvz[:, 0] < intr.width) & (uvz[:, 1] >= 0) & (uvz[:, 1] < intr.height)
    out = trajectory_errors(pred, truth)
    out["by_grasp_y"] = errors_by_reach(pred, truth, grasp, in_view)
    return out


def evaluate_regression(ckpts: dict[int, str], data: Path) -> dict:
    """Per-step models (the thesis's): errors at each trained step."""
    rows = load_split(data)["test"]
    out = {}
    for step, ckpt in sorted(ckpts.items()):
        predictor = HangPredictor.from_checkpoint(ckpt)
        preds, truths = [], []
        for _, depth, traj, _ in _batches(data, rows):
            preds.append(np.atleast_2d(predictor.predict(depth)))
            truths.append(traj[:, int(step)])
        e = trajectory_errors(np.concatenate(preds)[:, None], np.concatenate(truths)[:, None])
        out[int(step)] = {k: v[0] for k, v in e.items()}
    return out
