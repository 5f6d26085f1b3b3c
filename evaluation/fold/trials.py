"""FoldNet on the test trajectories of a strip set: every test frame predicted, its eq. 7.8
error with what the frame shows (path type, frame index, camera viewpoint), the mean-shape
baselines from the training split, then the report. Midlines in metres, strip frame."""

from __future__ import annotations

import time
from pathlib import Path

import h5py
import numpy as np

from datasets.strip import StripDataset
from evaluation.fold import metrics as fm


def _predict(est, rgb: np.ndarray) -> np.ndarray:
    """The estimator's network on frames of any size (as training sees them: `preprocess`
    crops and scales); the robot-facing `StripStateEstimator.predict` takes 224 x 224 only."""
    import torch

    from models.foldnet import preprocess

    with torch.no_grad():
        return est.net(preprocess(torch.from_numpy(rgb), est.net.input_size, est.net.convention)).float().numpy()


def predict_test(est, path: Path, batch_size: int) -> dict:
    """The test frames' rows, predictions and labels, with their path type, frame index and
    camera elevation and azimuth (degrees)."""
    rows = StripDataset(path, split="test").indices
    if not len(rows):
        raise ValueError(f"{path}: its saved split has no test trajectory")
    preds, truth = [], []
    with h5py.File(path, "r") as f:
        for i in range(0, len(rows), batch_size):
            idx = rows[i : i + batch_size].tolist()
            preds.append(_predict(est, f["rgb"][idx]))
            truth.append(f["midline"][idx])
        info = {k: f[k][rows.tolist()] for k in ("path_type", "frame", "trajectory")}
        info["elevation_deg"] = f["params/camera_elevation_deg"][rows.tolist()]
        info["azimuth_deg"] = f["params/camera_azimuth_deg"][rows.tolist()]
    return {"rows": rows, "pred": np.concatenate(preds), "truth": np.concatenate(truth), **info}


def train_shapes(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The training split's midlines (N, 241, 3) m, path types and frame indices."""
    rows = StripDataset(path, split="train").indices.tolist()
    with h5py.File(path, "r") as f:
        return f["midline"][rows], f["path_type"][rows], f["frame"][rows]


def compute(t: dict, train: tuple) -> dict:
    """Every number of the report from the test predictions ``t`` and the training shapes."""
    from pipelines.paths import PathType

    err = fm.point_error(t["pred"], t["truth"])
    s = fm.summary(err)
    m: dict = {"num_test": s["num"], "mean_error_m": s["mean_m"], "std_m": s["std_m"], "best_m": s["best_m"],
               "worst_m": s["worst_m"], "median_m": s["median_m"], "test_trajectories": sorted(set(t["trajectory"].tolist()))}  # fmt: skip
    m["by_path_type"] = {PathType(int(p)).name: fm.summary(err[t["path_type"] == p]) for p in sorted(set(t["path_type"].tolist()))}
    m["by_frame"] = fm.by_bins(err, t["frame"], fm.FRAME_BINS)
    m["by_elevation_deg"] = fm.by_bins(err, t["elevation_deg"], fm.ELEVATION_BINS)
    m["by_azimuth_deg"] = fm.by_bins(err, t["azimuth_deg"], fm.AZIMUTH_BINS)
    base = fm.baselines(*train, t["truth"], t["path_type"], t["frame"])
    m["baselines"] = base
    m["baseline_mean_error_m"] = base["mean_shape"]["mean_m"]
    m["thesis"] = fm.THESIS
    return m


def provenance(ckpt: Path, data: Path) -> dict:
    """What the checkpoint was trained with and what the test file holds: its training epoch
    and step, options, the dataset fingerprint it was trained on and this file's, and this
    file's background pictures (names) and share of picture backgrounds."""
    import json

    from omegaconf import OmegaConf

    from datasets.splits import fingerprint
    from pipelines.checkpoint import read_checkpoint

    raw, _, hp = read_checkpoint(ckpt, "FoldNet")
    info = raw.get("laundrylab", {})
    with h5py.File(data, "r") as f:
        fp = fingerprint(f)
        pictures = json.loads(f.attrs.get("backgrounds", "[]"))
        stored = OmegaConf.create(str(f.attrs.get("config", "{}")))
        q = OmegaConf.select(stored, "dataset.photo_probability", default=None)
    training = {"epoch": raw.get("epoch"), "global_step": raw.get("global_step"), "lr": hp.get("lr"),
                "batch_norm": bool(hp.get("batch_norm", False)), "head_init": str(hp.get("head_init", "kaiming")),
                "dataset_fingerprint": info.get("dataset_fingerprint")}  # fmt: skip
    return {"training": training, "data_fingerprint": fp, "trained_on_this_file": info.get("dataset_fingerprint") == fp,
            "background_pictures": pictures, "photo_probability": (0.0 if not pictures else q)}  # fmt: skip


def run(cfg):
    """Evaluate ``cfg.foldnet`` on the test trajectories of ``cfg.data_file``; write the report."""
    from omegaconf import OmegaConf

    from evaluation.fold import report
    from evaluation.fold.config import check
    from evaluation.harness import claim, write_run
    from pipelines.fold import StripStateEstimator

    check(cfg)
    claim(Path(cfg.out), 'fold')
    t0 = time.perf_counter()
    est = StripStateEstimator.from_checkpoint(cfg.foldnet)
    data = Path(cfg.data_file)
    t = predict_test(est, data, cfg.batch_size)
    m = compute(t, train_shapes(data))
    m.update(data=str(data), foldnet=str(cfg.foldnet), initialisation=est.net.init, input_size=est.net.input_size,
             **provenance(Path(cfg.foldnet), data))  # fmt: skip
    out = Path(cfg.out)
    run = write_run(out, "fold", OmegaConf.to_container(cfg, resolve=True), time.perf_counter() - t0)
    if cfg.grid:
        pick = np.random.default_rng(cfg.seed).choice(len(t["rows"]), size=min(cfg.grid, len(t["rows"])), replace=False)
        report.grid_figure(data, t["rows"][np.sort(pick)], t["pred"][np.sort(pick)], out / "test_frames.png")
    return report.build(out, m, run)
