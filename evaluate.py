"""Run an evaluation harness and write `reports/<name>/` (index.html, metrics.json, PNGs).

    python evaluate.py task=hanging classifier=runs/hangnet_classification/checkpoints/last.ckpt \
        trajectory=runs/hangnet_trajectory/checkpoints/last.ckpt
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

TASKS = ("hanging",)


@hydra.main(version_base="1.3", config_path="configs", config_name="evaluate")
def main(cfg: DictConfig) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if cfg.task not in TASKS:
        raise ValueError(f"task must be one of {TASKS}, got {cfg.task!r}")
    from evaluation import hanging

    hanging.run(cfg)


if __name__ == "__main__":
    main()
