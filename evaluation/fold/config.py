"""Settings of FoldNet's evaluation (top-level keys of `configs/task/fold.yaml`)."""

from __future__ import annotations

from dataclasses import dataclass

from evaluation.config import EvaluateConfig, check_base, require


@dataclass
class FoldEvaluateConfig(EvaluateConfig):
    """``foldnet`` a FoldNet checkpoint; ``data_file`` a strip set with its saved
    trajectory-level split (the test trajectories are scored); ``batch_size`` frames per
    forward pass; ``grid`` test frames drawn with the predicted and true midlines."""

    task: str = "fold"
    foldnet: str = "runs/foldnet/checkpoints/best.ckpt"
    data_file: str = "data/strip.h5"
    batch_size: int = 32
    grid: int = 8


def check(cfg) -> None:
    check_base(cfg, FoldEvaluateConfig)
    require(cfg.batch_size >= 1, "batch_size", ">= 1", cfg.batch_size)
    require(cfg.grid >= 0, "grid", ">= 0", cfg.grid)
