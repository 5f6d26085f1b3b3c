"""FoldNet on the test frames of a strip set, under one or both test protocols
(`datasets.splits.PROTOCOLS`: ``trajectory``, whole held-out strips; ``frame``, 5,712 random
frames, our reading of the thesis), each with the model trained on that protocol's training
part: every test frame predicted, its eq. 7.8 error with what the frame shows (path type,
frame index, camera elevation, azimuth and distance), the mean-shape baselines from that
protocol's training part, the best, median and worst frames (figure 7.13), then the report.
Midlines in metres, strip frame."""

from __future__ import annotations

import time
from pathlib import Path

import h5py
import numpy as np

from datasets.strip import StripDataset
from evaluation.fold import metrics as fm


def _predict(est, rgb: np.ndarray, precision: str = "fp32", poses: np.ndarray | None = None) -> np.ndarray:
    """The estimator's network on frames of any size (as training sees them: `preprocess`
    crops and scales); the robot-facing `StripStateEstimator.predict` takes 224 x 224 only.
    ``precision``: ``fp32`` (as the exported ONNX model runs) or ``bf16`` (CPU autocast,
    faster on CPUs with bf16 units; the report says which and, with ``precision_check``, how far apart they are)."""
    import contextlib

    import torch

    from models.foldnet import preprocess, to_strip_frame

    ctx = torch.autocast("cpu", dtype=torch.bfloat16) if precision == "bf16" else contextlib.nullcontext()
    with torch.no_grad(), ctx:
        out = est.net(preprocess(torch.from_numpy(rgb), est.net.input_size, est.net.convention)).float().numpy()
    if est.net.output_frame == "camera":  # the frame's known camera pose maps it to the strip frame
        out = to_strip_frame(out.astype(np.float64), np.asarray(poses, np.float64)).astype(np.float32)
    return out


def predict_test(est, path: Path, batch_size: int, protocol: str = "trajectory", precision: str = "fp32") -> dict:
    """The test frames' rows, predictions and labels, with their path type, frame index,
    camera elevation and azimuth (degrees) and distance (m)."""
    rows = StripDataset(path, split="test", protocol=protocol).indices
    if not len(rows):
        raise ValueError(f"{path}: its saved {protocol} split has no test frame")
    preds, truth = [], []
    with h5py.File(path, "r") as f:
        for i in range(0, len(rows), batch_size):
            idx = rows[i : i + batch_size].tolist()
            preds.append(_predict(est, f["rgb"][idx], precision, f["camera_pose"][idx]))
            truth.append(f["midline"][idx])
        info = {k: f[k][rows.tolist()] for k in ("path_type", "frame", "trajectory")}
        info["elevation_deg"] = f["params/camera_elevation_deg"][rows.tolist()]
        info["azimuth_deg"] = f["params/camera_azimuth_deg"][rows.tolist()]
        info["distance_m"] = f["params/camera_distance"][rows.tolist()]
    return {"rows": rows, "pred": np.concatenate(preds), "truth": np.concatenate(truth), **info}


def train_shapes(path: Path, protocol: str = "trajectory") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The training split's midlines (N, 241, 3) m, path types and frame indices."""
    rows = StripDataset(path, split="train", protocol=protocol).indices.tolist()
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
    m["by_distance_m"] = fm.by_bins(err, t["distance_m"], fm.DISTANCE_BINS)
    base = fm.baselines(*train, t["truth"], t["path_type"], t["frame"])
    m["baselines"] = base
    m["baseline_mean_error_m"] = m["baseline_mean_shape_m"] = base["mean_shape"]["mean_m"]
    m["baseline_path_frame_m"] = base["mean_shape_per_path_type_and_frame"]["mean_m"]
    m["extremes"] = {k: [int(t["rows"][i]) for i in v] for k, v in fm.extremes(err, 4).items()}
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
    protocol = info.get("protocol", "trajectory")  # checkpoints from before the frame protocol
    with h5py.File(data, "r") as f:
        fp = fingerprint(f)
        pictures = json.loads(f.attrs.get("backgrounds", "[]"))
        stored = OmegaConf.create(str(f.attrs.get("config", "{}")))
        q = OmegaConf.select(stored, "dataset.photo_probability", default=None)
    training = {"epoch": raw.get("epoch"), "global_step": raw.get("global_step"), "lr": hp.get("lr"),
                "batch_norm": bool(hp.get("batch_norm", False)), "head_init": str(hp.get("head_init", "kaiming")),
                "dataset_fingerprint": info.get("dataset_fingerprint"), "protocol": protocol,
                "frozen_blocks": int(hp.get("frozen_blocks", 0)), "conv_lr": hp.get("conv_lr"),
                "feature_norm": hp.get("feature_norm")}  # fmt: skip
    return {"training": training, "data_fingerprint": fp, "trained_on_this_file": info.get("dataset_fingerprint") == fp,
            "background_pictures": pictures, "photo_probability": (0.0 if not pictures else q)}  # fmt: skip


def evaluate_protocol(ckpt: Path, data: Path, protocol: str, batch_size: int, precision: str = "fp32",
                      precision_check: int = 0) -> tuple[dict, dict]:  # fmt: skip
    """One protocol's metrics (`compute` plus provenance) and its test predictions. ValueError
    when the checkpoint was trained under another protocol (its training frames would hold
    this protocol's test frames)."""
    from pipelines.fold import StripStateEstimator

    prov = provenance(ckpt, data)
    trained = prov["training"]["protocol"]
    if trained != protocol:
        raise ValueError(f"{ckpt}: trained under the {trained} protocol; the {protocol} protocol's test frames may be among its "
                         f"training frames (give it as {'foldnet' if trained == 'trajectory' else 'foldnet_frame'}=)")  # fmt: skip
    est = StripStateEstimator.from_checkpoint(ckpt)
    t = predict_test(est, data, batch_size, protocol, precision)
    m = compute(t, train_shapes(data, protocol))
    m.update(protocol=protocol, foldnet=str(ckpt), initialisation=est.net.init, input_size=est.net.input_size, precision=precision,
             output_frame=est.net.output_frame, **prov)  # fmt: skip
    if precision != "fp32" and precision_check:
        m["precision_check"] = _precision_check(est, data, t, precision_check, batch_size)
    return m, t


def _precision_check(est, data: Path, t: dict, n: int, batch_size: int) -> dict:
    """The first ``n`` test frames (every k-th, spread over the set) again in fp32: how far the
    ``precision`` predictions are from fp32's, and both errors on those frames."""
    pick = np.linspace(0, len(t["rows"]) - 1, min(n, len(t["rows"]))).round().astype(int)
    pick = np.unique(pick)
    with h5py.File(data, "r") as f:
        rows = t["rows"][pick]
        chunks = [rows[i : i + batch_size].tolist() for i in range(0, len(rows), batch_size)]
        fp32 = np.concatenate([_predict(est, f["rgb"][c], "fp32", f["camera_pose"][c]) for c in chunks])
    return {"frames": int(len(pick)), "max_point_shift_m": float(np.linalg.norm(fp32 - t["pred"][pick], axis=-1).max()),
            "mean_error_m": float(fm.point_error(t["pred"][pick], t["truth"][pick]).mean()),
            "mean_error_fp32_m": float(fm.point_error(fp32, t["truth"][pick]).mean())}  # fmt: skip


def run(cfg):
    """Evaluate ``cfg.foldnet`` (trajectory protocol) and ``cfg.foldnet_frame`` (frame protocol)
    on the test frames of ``cfg.data_file``; write the report. metrics.json: ``protocols`` holds
    each protocol's numbers; the top level repeats the first given (trajectory's if given)."""
    from omegaconf import OmegaConf

    from evaluation.fold import report
    from evaluation.fold.config import check
    from evaluation.harness import claim, write_run

    check(cfg)
    claim(Path(cfg.out), 'fold')
    t0 = time.perf_counter()
    data = Path(cfg.data_file)
    given = [(p, c) for p, c in (("trajectory", cfg.foldnet), ("frame", cfg.foldnet_frame)) if c]
    protocols, preds = {}, {}
    for protocol, ckpt in given:
        protocols[protocol], preds[protocol] = evaluate_protocol(Path(ckpt), data, protocol, cfg.batch_size, cfg.precision,
                                                                 cfg.precision_check)  # fmt: skip
    first = given[0][0]
    m = {**protocols[first], "data": str(data), "protocols": protocols}
    out = Path(cfg.out)
    run = write_run(out, "fold", OmegaConf.to_container(cfg, resolve=True), time.perf_counter() - t0)
    if cfg.grid:
        for protocol, t in preds.items():
            rows = [r for k in ("best", "median", "worst") for r in protocols[protocol]["extremes"][k][: cfg.grid]]
            at = {int(r): i for i, r in enumerate(t["rows"])}
            report.grid_figure(data, np.array(rows), t["pred"][[at[r] for r in rows]], out / f"test_frames_{protocol}.png", cols=cfg.grid)
    return report.build(out, m, run)
