"""The hanging harness: HangNet on the test split (thesis tables 7.1, 7.2, figures 7.2-7.4)
and the closed loop of release-point choice replayed in the simulator.

All positions in metres, world frame; errors in metres (MAE) or square metres (MSE).
"""

from __future__ import annotations

import html
import logging
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
from sklearn.metrics import confusion_matrix, precision_recall_fscore_support

from datasets.splits import load_split
from pipelines.hang import HangPredictor, choose_release

log = logging.getLogger("evaluate")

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
           "num_test": len(prob), "p_fall": prob.tolist(), "fell": fell.tolist()}  # fmt: skip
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


@dataclass
class ReleaseEpisodes:
    model: float  # success rate of the model-chosen release
    random: float  # expected success rate of a uniformly random candidate
    oracle: float  # ... of the best candidate found by simulating them all
    episodes: list


def replay_release(predictor: HangPredictor, dataset_cfg, episodes: int, candidates: int, seed: int) -> ReleaseEpisodes:
    """Closing the loop in simulation. Per episode: one grasp (vertex and cloth parameters),
    K candidate release positions drawn from the p0 distribution; at each, the held cloth is
    simulated until still and rendered (what a robot's camera would see), HangNet scores it,
    and the release is simulated too, so the model's choice, a random choice and the best
    candidate are all judged on what really happened."""
    from synth import hanging

    log_rows = []
    for e in range(episodes):
        ep_rng = np.random.default_rng([seed, e])
        base = hanging.sample(dataset_cfg, False, ep_rng)
        positions = ep_rng.normal(np.asarray(dataset_cfg.grasp.mean, float), np.asarray(dataset_cfg.grasp.std, float), (candidates, 3))
        results = []
        for c in positions:
            draw = hanging.Draw(base.grasp_vertex, c, dict(base.params), base.sensor_seed)
            try:
                results.append(hanging.simulate(dataset_cfg, draw))
            except hanging.PhysicsFailure:
                results.append(None)
        ok = [k for k, r in enumerate(results) if r is not None]
        if not ok:
            continue
        by_position = {tuple(positions[k]): results[k] for k in ok}
        choice = choose_release(predictor, lambda c, found=by_position: found[tuple(c)].depth, positions[ok])
        hanged = np.array([1 - results[k].fell for k in ok])
        log_rows.append({"episode": e, "grasp_vertex": base.grasp_vertex, "candidates": positions[ok].round(4).tolist(),
                         "p_fall": choice.scores.round(4).tolist(), "hanged": hanged.tolist(), "model_choice": choice.best})  # fmt: skip
    if not log_rows:
        raise RuntimeError("every candidate of every episode failed the physics checks")
    model = float(np.mean([r["hanged"][r["model_choice"]] for r in log_rows]))
    random = float(np.mean([np.mean(r["hanged"]) for r in log_rows]))
    oracle = float(np.mean([max(r["hanged"]) for r in log_rows]))
    return ReleaseEpisodes(model, random, oracle, log_rows)


def run(cfg) -> Path:
    """The hanging report: ``cfg`` is the composed ``configs/evaluate.yaml``."""
    from omegaconf import OmegaConf

    from evaluation import report

    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    data = Path(cfg.data_file)
    metrics: dict = {"label": cfg.label, "data": str(data), "thesis": {"table_7_1": THESIS_TABLE_7_1, "table_7_2": THESIS_TABLE_7_2}}
    sections = []
    with h5py.File(data, "r") as f:
        fps, n, summary = float(f.attrs["fps"]), int(f["fell"].shape[0]), str(f.attrs.get("summary", "{}"))
    sections.append(("Data", f"<p>{html.escape(str(data))}: {n} examples; summary {html.escape(summary[:400])}</p>"))

    if cfg.classifier:
        predictor = HangPredictor.from_checkpoint(cfg.classifier)
        cls = evaluate_classifier(predictor, data, subset=cfg.subset, seed=cfg.seed)
        metrics["classification"] = {k: v for k, v in cls.items() if k not in ("p_fall", "fell")}
        report.confusion_figure([(f"ours, test split ({cls['num_test']})", cls["test"]["confusion"]),
                                 ("thesis, implied by table 7.1 (cf. fig. 7.4)", thesis_confusion(THESIS_TABLE_7_1))],
                                out / "confusion.png")  # fmt: skip
        rows = [(f"ours, test split ({cls['num_test']}), threshold 0.5", cls["test"])]
        if "test_tuned" in cls:
            rows.append((f"ours, threshold {cls['tuned_threshold']:.2f} tuned on validation (option)", cls["test_tuned"]))
        table = report.class_table([*rows, ("thesis table 7.1 (3000)", THESIS_TABLE_7_1)])
        table2 = report.class_table([(f"ours, {cls['subset_size']}-example subset", cls["subset"]),
                                     ("thesis table 7.2 model (200)", THESIS_TABLE_7_2["model"]),
                                     ("thesis table 7.2 human baseline (200)", THESIS_TABLE_7_2["human"])])  # fmt: skip
        sections.append(("Classification (thesis table 7.1)", table + "<p><img src='confusion.png'></p>"))
        sections.append(("Subset against the human baseline (thesis table 7.2)", table2))

    traj = evaluate_trajectory(HangPredictor.from_checkpoint(cfg.trajectory), data) if cfg.trajectory else None
    per_step = evaluate_regression({int(k): v for k, v in cfg.regression.items()}, data) if cfg.regression else None
    if traj or per_step:
        metrics["trajectory"] = traj
        metrics["regression_per_step"] = per_step
        report.error_figures(traj, per_step, fps, out / "mse_vs_time.png", out / "mae_vs_time.png")
        rows = "".join(f"<tr><td>{s}</td><td>{v['mse']:.5f}</td></tr>" for s, v in sorted((per_step or {}).items()))
        body = "<p><img src='mse_vs_time.png'> <img src='mae_vs_time.png'></p>"
        if traj:
            body += f"<p>trajectory model: MSE at step 0 {traj['mse'][0]:.5f} m^2, at step 50 {traj['mse'][-1]:.5f} m^2</p>"
            body += report.reach_table(traj["by_grasp_y"])
        if rows:
            body += f"<table border=1 cellpadding=4><tr><th>step</th><th>MSE per-step model (m^2)</th></tr>{rows}</table>"
        sections.append(("Regression: error against time (thesis figs. 7.2, 7.3)", body))

    if cfg.classifier and cfg.release.episodes > 0:
        ds_cfg = OmegaConf.create(OmegaConf.to_yaml(_dataset_config(data)))
        rel = replay_release(predictor, ds_cfg, cfg.release.episodes, cfg.release.candidates, cfg.seed)
        metrics["release"] = {"model": rel.model, "random": rel.random, "oracle": rel.oracle, "episodes": rel.episodes,
                              "candidates": cfg.release.candidates}  # fmt: skip
        sections.append(
            (
                "Closing the loop: choosing where to release",
                (
                    f"<p>{len(rel.episodes)} simulated episodes, {cfg.release.candidates} candidate release points each "
                    f"(p0 distribution of the dataset), the held cloth rendered at each and scored by HangNet.</p>"
                    f"<table border=1 cellpadding=4><tr><th>policy</th><th>hanging success</th></tr>"
                    f"<tr><td>HangNet: lowest P(fall)</td><td>{rel.model:.1%}</td></tr>"
                    f"<tr><td>random candidate (expected)</td><td>{rel.random:.1%}</td></tr>"
                    f"<tr><td>best candidate (simulating all)</td><td>{rel.oracle:.1%}</td></tr></table>"
                ),
            )
        )
    report.write_metrics(out, metrics)
    page = report.write_html(out, f"laundrylab: hanging ({cfg.name})", cfg.label, sections)
    log.info("report: %s", page)
    print(f"report written to {page}")
    return page


def _dataset_config(data: Path):
    """The dataset config a synthesised file was made with (its `config` attribute)."""
    import yaml

    with h5py.File(data, "r") as f:
        cfg = yaml.safe_load(str(f.attrs["config"]))
    if "dataset" not in cfg or "cloth" not in cfg["dataset"]:
        raise ValueError(f"{data}: the release replay needs a synthesised file (its config names the scene); imported data has none")
    return cfg["dataset"]
