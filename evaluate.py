"""Run an evaluation harness and write `reports/<name>/` (index.html, metrics.json, PNGs).

    python evaluate.py task=hanging classifier=runs/hangnet_classification/checkpoints/last.ckpt \
        trajectory=runs/hangnet_trajectory/checkpoints/last.ckpt
    python evaluate.py task=unfold unfold.trials_7_3=5 unfold.trials_7_4=20   # -> reports/unfolding/
    python evaluate.py task=iron                                               # -> reports/ironing/
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig, open_dict

TASKS = ("hanging", "unfold", "iron")
NAMES = {"hanging": "hanging", "unfold": "unfolding", "iron": "ironing"}
LABELS = {
    "hanging": "thesis experiment: full dataset, thesis training settings",
    "unfold": "simulated replay of the thesis's unfolding experiments (PyBullet cloth, not the thesis's robots)",
    "iron": "simulated replay of the thesis's ironing experiments (PyBullet cloth and iron, not the thesis's robot)",
}


@hydra.main(version_base="1.3", config_path="configs", config_name="evaluate")
def main(cfg: DictConfig) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if cfg.task not in TASKS:
        raise ValueError(f"task must be one of {TASKS}, got {cfg.task!r}")
    with open_dict(cfg):
        cfg.name = cfg.name or NAMES[cfg.task]
        cfg.out = cfg.out or f"reports/{cfg.name}"
        cfg.label = cfg.label or LABELS[cfg.task]
    if cfg.task == "iron":
        from evaluation import ironing

        ironing.run(cfg)
    elif cfg.task == "unfold":
        from evaluation import unfolding

        unfolding.run(cfg)
    else:
        from evaluation import hanging

        hanging.run(cfg)


if __name__ == "__main__":
    main()
