"""Closing the loop in simulation (thesis 3.2): choosing where to release the held cloth by
HangNet's P(fall), each candidate simulated so the choice is judged on what happened.
Positions in metres, world frame."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from pipelines.hang import HangPredictor, choose_release

log = logging.getLogger(__name__)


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
    from evaluation.harness import Progress
    from synth.scenes import hanging

    log_rows = []
    bar = Progress(episodes, "release replay", unit="episode")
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
        bar.done(f"release episode {e}", "" if ok else "every candidate failed the physics checks")
        if not ok:
            continue
        by_position = {tuple(positions[k]): results[k] for k in ok}
        choice = choose_release(predictor, lambda c, found=by_position: found[tuple(c)].depth, positions[ok])
        hanged = np.array([1 - results[k].fell for k in ok])
        log_rows.append({"episode": e, "grasp_vertex": base.grasp_vertex, "candidates": positions[ok].round(4).tolist(),
                         "p_fall": choice.scores.round(4).tolist(), "hanged": hanged.tolist(), "model_choice": choice.best})  # fmt: skip
    bar.close()
    if not log_rows:
        raise RuntimeError("every candidate of every episode failed the physics checks")
    model = float(np.mean([r["hanged"][r["model_choice"]] for r in log_rows]))
    random = float(np.mean([np.mean(r["hanged"]) for r in log_rows]))
    oracle = float(np.mean([max(r["hanged"]) for r in log_rows]))
    return ReleaseEpisodes(model, random, oracle, log_rows)


def dataset_config(data: Path):
    """The dataset config a synthesised file was made with (its `config` attribute)."""
    import yaml

    with h5py.File(data, "r") as f:
        cfg = yaml.safe_load(str(f.attrs["config"]))
    if "dataset" not in cfg or "cloth" not in cfg["dataset"]:
        raise ValueError(f"{data}: the release replay needs a synthesised file (its config names the scene); imported data has none")
    return cfg["dataset"]


def run(cfg):
    """The hanging evaluation of ``cfg`` (composed `configs/evaluate.yaml`, task hang): the
    metrics of each given checkpoint on the test split, the release replay, then the report."""
    import time

    from omegaconf import OmegaConf

    from evaluation.hang import metrics as hm
    from evaluation.hang import report
    from evaluation.hang.config import check
    from evaluation.harness import claim, write_run

    check(cfg)
    claim(Path(cfg.out), 'hang')
    t0 = time.perf_counter()
    out = Path(cfg.out)
    data = Path(cfg.data_file)
    if not data.is_file():
        raise FileNotFoundError(f"data_file={data}: no such dataset file (make it with `make synth`, or `python -m synth "
                                f"dataset=hanging num_examples=N out={data}`)")  # fmt: skip
    with h5py.File(data, "r") as f:
        m: dict = {"data": str(data), "fps": float(f.attrs["fps"]), "examples": int(f["fell"].shape[0]),
                   "data_summary": str(f.attrs.get("summary", "{}"))}  # fmt: skip
    predictor = None
    if cfg.classifier:
        predictor = HangPredictor.from_checkpoint(cfg.classifier)
        cls = hm.evaluate_classifier(predictor, data, subset=cfg.subset, seed=cfg.seed)
        m["classification"] = {k: v for k, v in cls.items() if k not in ("p_fall", "fell")}
    if cfg.trajectory:
        m["trajectory"] = hm.evaluate_trajectory(HangPredictor.from_checkpoint(cfg.trajectory), data)
    if cfg.regression:
        m["regression_per_step"] = hm.evaluate_regression({int(k): v for k, v in cfg.regression.items()}, data)
    if predictor is not None and cfg.release.episodes > 0:
        ds_cfg = OmegaConf.create(OmegaConf.to_yaml(dataset_config(data)))
        rel = replay_release(predictor, ds_cfg, cfg.release.episodes, cfg.release.candidates, cfg.seed)
        m["release"] = {"model": rel.model, "random": rel.random, "oracle": rel.oracle, "episodes": rel.episodes,
                        "candidates": cfg.release.candidates}  # fmt: skip
    from synth.preview import hanging_preview

    out.mkdir(parents=True, exist_ok=True)
    m["preview"] = hanging_preview(data, out / "preview.png").name
    run = write_run(out, "hang", OmegaConf.to_container(cfg, resolve=True), time.perf_counter() - t0)
    return report.build(out, m, run)
