"""Settings of FoldNet's evaluation (top-level keys of `configs/task/fold.yaml`)."""

from __future__ import annotations

from dataclasses import dataclass

from evaluation.config import EvaluateConfig, check_base, require


@dataclass
class FoldEvaluateConfig(EvaluateConfig):
    """``foldnet`` a FoldNet checkpoint trained under the ``trajectory`` protocol (scored on the
    test trajectories of the saved split; null: none), ``foldnet_frame`` one trained under the
    ``frame`` protocol (scored on its 5,712 random test frames; null: none); at least one.
    ``data_file`` a strip set; ``batch_size`` frames per forward pass; ``grid`` test frames per
    row of the best / median / worst grid (figure 7.13), per protocol (0: none).
    ``precision``: ``fp32`` (the exported model's) or ``bf16`` (CPU autocast, faster
    on CPUs with bf16 units); with bf16, ``precision_check`` test frames are predicted in fp32 too and the
    report gives both errors on them."""

    task: str = "fold"
    foldnet: str | None = "runs/foldnet/checkpoints/best.ckpt"
    foldnet_frame: str | None = None
    data_file: str = "data/strip.h5"
    batch_size: int = 32
    grid: int = 4
    precision: str = "fp32"
    precision_check: int = 200


def check(cfg) -> None:
    check_base(cfg, FoldEvaluateConfig)
    require(cfg.batch_size >= 1, "batch_size", ">= 1", cfg.batch_size)
    require(cfg.grid >= 0, "grid", ">= 0", cfg.grid)
    require(cfg.precision in ("fp32", "bf16"), "precision", "fp32 or bf16", cfg.precision)
    require(cfg.precision_check >= 0, "precision_check", ">= 0", cfg.precision_check)
    require(bool(cfg.foldnet or cfg.foldnet_frame), "foldnet", "a checkpoint (or foldnet_frame one)", cfg.foldnet)
