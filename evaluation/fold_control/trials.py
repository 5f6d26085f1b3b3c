"""Episodes of the folding methods on held-out strips, each in a fresh process, resumable
(`evaluation.harness.TrialLog`), then the report. Lengths m, forces N, strip frame."""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from evaluation.fold_control.config import EVAL_SEED_OFFSET

#: points kept of each recorded midline in a row's side view (every 10th of 241)
SHAPE_STRIDE = 10


@dataclass(frozen=True)
class Spec:
    method: str
    episode: int
    seed: int

    @property
    def key(self) -> str:
        return f"{self.method}/{self.episode}/{self.seed}"


def specs(methods: list[str], episodes: int, seed: int) -> list[Spec]:
    """Every method on the same strips: episode k's strip from seed EVAL_SEED_OFFSET + 10,000 seed + k."""
    return [Spec(m, k, EVAL_SEED_OFFSET + 10_000 * seed + k) for k in range(episodes) for m in methods]


def row_key(row: dict) -> str:
    """The trial of a row: method, episode and the strip's seed (so rows of two run seeds
    never stand for each other)."""
    return f"{row['method']}/{row['episode']}/{row['seed']}"


def file_sha(path: str | None) -> str | None:
    """sha256 (16 hex digits) of a file's bytes; None for None; FileNotFoundError if missing."""
    if path is None:
        return None
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such file")
    return hashlib.sha256(p.read_bytes()).hexdigest()[:16]


def make_controller(spec: Spec, cfg, env, policy: str | None, state: str, foldnet: str | None):
    """The episode's controller: a baseline path for its strip, or the policy on its state,
    which ends the first phase when it sees the strip touch itself in that state (the
    simulated midline for ``petrik`` and ``ground_truth``, FoldNet's estimate for ``foldnet``:
    the rule of `pipelines.fold.self_contact` with the environment's gap and arc ratio)."""
    from synth.replay.fold import baseline

    if spec.method != "controller":
        return baseline(spec.method, cfg, env, spec.episode, spec.seed)
    from pipelines.fold import FoldingController, StripStateEstimator, petrik_state, self_contact

    ctl = FoldingController.from_file(policy)
    if ctl.state != state:
        raise ValueError(f"{policy} is a {ctl.state} policy; state={state} was asked for")
    est = None
    if state == "foldnet":
        import torch

        torch.set_num_threads(1)  # one thread per episode process: the same estimates for any worker count or machine
        est = StripStateEstimator.from_checkpoint(foldnet)
    known: dict = {}

    def act(obs: dict) -> float | None:
        known.setdefault("length", float(obs["grip"][0]))  # the strip's length, from where it was grasped flat
        seen = est.predict(obs["rgb"], obs.get("camera_pose")).astype(float) if state == "foldnet" else obs["midline"]
        if self_contact(seen, env.contact_gap_m, env.contact_min_arc_ratio * known["length"]) is not None:
            return None  # the controller sees the first contact in its state: the straight phase follows
        return ctl.act(petrik_state(seen) if state == "petrik" else seen)

    return act


def run_one(args) -> dict:
    """One episode in a worker: ``(spec, strip config as a dict, env, policy, state, foldnet)``."""
    from omegaconf import OmegaConf

    from synth.replay.fold import run_episode
    from synth.scenes.strip import plain

    spec, strip, env, policy, state, foldnet = args
    t0 = time.perf_counter()
    cfg = plain(OmegaConf.create(strip))
    ctl = make_controller(spec, cfg, env, policy, state, foldnet)
    ep = run_episode(cfg, env, spec.episode, spec.seed, ctl, render=spec.method == "controller" and state == "foldnet")
    row = {"method": spec.method, **ep.row(), "episode": spec.episode, "wall_s": round(time.perf_counter() - t0, 2)}
    if spec.episode == 0:  # the side view of figure "strip shapes"
        row["shapes_xz"] = np.round(ep.midlines[:, ::SHAPE_STRIDE][..., [0, 2]], 4).tolist()
        row["grip_xz"] = np.round(ep.grip[:, [0, 2]], 4).tolist()
    return row


def run(cfg):
    """Run (or resume) the episodes of ``cfg`` (composed `configs/evaluate.yaml`, task
    fold_control), then write the report."""
    from omegaconf import OmegaConf

    from evaluation.fold_control import report
    from evaluation.fold_control.config import check, row_config
    from evaluation.harness import TrialLog, write_run

    env = check(cfg)
    strip = OmegaConf.to_container(cfg.strip, resolve=True)
    todo = specs(list(cfg.methods), cfg.episodes, cfg.seed)
    t0 = time.perf_counter()
    trials = TrialLog(cfg.out, row_key, row_config(cfg, env), cfg.resume, cfg.spot_rerun)
    trials.check()
    args = lambda s: (s, strip, env, cfg.policy, cfg.state, cfg.foldnet)  # noqa: E731
    trials.run(todo, lambda s: s.key, run_one, args, cfg.workers, preload=["evaluation.fold_control.trials", "synth.replay.fold"])
    run = write_run(trials.out, "fold_control", OmegaConf.to_container(cfg, resolve=True), time.perf_counter() - t0,
                    trials.summary(todo, lambda s: s.key))  # fmt: skip
    return report.build(trials.out, trials.rows(todo, lambda s: s.key), run)
