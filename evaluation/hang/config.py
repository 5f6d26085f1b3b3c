"""Settings of the hanging evaluation (top-level keys of `configs/task/hang.yaml`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from evaluation.config import EvaluateConfig, check_base, require


@dataclass
class ReleaseConfig:
    """The closed loop (thesis 3.2) replayed: ``episodes`` grasps, ``candidates`` release
    points each, every candidate simulated."""

    episodes: int = 20
    candidates: int = 5


@dataclass
class HangEvaluateConfig(EvaluateConfig):
    """``data_file`` a synthesised hanging set with its split; ``classifier``, ``trajectory``
    checkpoints (null: skipped); ``regression`` {CoM step: checkpoint} of per-step models;
    ``subset`` the size of table 7.2's subset of the test split."""

    task: str = "hang"
    data_file: str = "data/hanging.h5"
    classifier: str | None = "runs/hangnet_classification/checkpoints/best.ckpt"
    trajectory: str | None = None
    # {step: checkpoint}; Any because Hydra keeps a typed dict in struct mode (no new step keys could be
    # given on the command line): `check` types it
    regression: Any = None
    subset: int = 200
    release: ReleaseConfig = field(default_factory=ReleaseConfig)


def check(cfg) -> None:
    check_base(cfg, HangEvaluateConfig)
    require(cfg.subset >= 1, "subset", ">= 1", cfg.subset)
    require(cfg.release.episodes >= 0, "release.episodes", ">= 0", cfg.release.episodes)
    require(cfg.release.candidates >= 1, "release.candidates", ">= 1", cfg.release.candidates)
    if cfg.regression is not None:
        require(isinstance(cfg.regression, Mapping), "regression", "a mapping {CoM step: checkpoint path}", cfg.regression)
        for step, ckpt in cfg.regression.items():
            require(isinstance(step, int) and 0 <= step <= 50, "regression", "keyed by CoM steps 0..50", step)
            require(isinstance(ckpt, str), f"regression.{step}", "a checkpoint path", ckpt)
    given = bool(cfg.classifier or cfg.trajectory or cfg.regression)
    require(given, "classifier, trajectory or regression", "set (nothing to evaluate)", None)
