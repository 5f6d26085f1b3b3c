"""Structured-config schema of `train.py` (top level; the groups are `_target_` nodes)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig


@dataclass
class TrainConfig:
    data: Any = MISSING
    model: Any = MISSING
    trainer: Any = MISSING
    callbacks: Any = MISSING
    logger: Any = MISSING
    experiment: Any = None
    run_name: str = "hangnet_classification"
    output_dir: str = MISSING
    seed: int = 0
    deterministic: bool = True
    ckpt_path: str | None = None
    target_step: int = 50
    test: bool = True


def register() -> None:
    ConfigStore.instance().store(name="train_schema", node=TrainConfig)


def check(cfg: DictConfig) -> None:
    """Range checks; ValueError naming the key."""
    if not 0 <= cfg.target_step <= 50:
        raise ValueError(f"target_step must be in [0, 50] (51 CoM samples), got {cfg.target_step}")
    if cfg.seed < 0:
        raise ValueError(f"seed must be >= 0, got {cfg.seed}")
    if cfg.data.batch_size < 1:
        raise ValueError(f"data.batch_size must be >= 1, got {cfg.data.batch_size}")
