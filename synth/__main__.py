"""`python -m synth dataset=hanging num_examples=N seed=S out=FILE.h5 workers=K [...]`.

Hydra composes ``configs/synth.yaml``; every key is typed by `synth.config`. Multirun shards a
job across processes or a cluster: ``python -m synth -m job='range(0,J)' num_jobs=J`` (the
joblib launcher locally, ``hydra/launcher=slurm`` on SLURM), then ``python -m synth.merge OUT``.
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

from synth.config import check, register

register()


@hydra.main(version_base="1.3", config_path="../configs", config_name="synth")
def main(cfg: DictConfig) -> None:
    from synth import scenes, writer

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    check(cfg)
    writer.run(cfg, scenes.factory(cfg.dataset.name))


if __name__ == "__main__":
    main()
