"""Train a HangNet: compose the Hydra config, instantiate, fit, test.

    python train.py experiment=hangnet_classification
    python train.py experiment=hangnet_regression target_step=25
    python train.py experiment=hangnet_trajectory trainer=gpu
    python train.py experiment=hangnet_classification ckpt_path=last     # resume
    python train.py experiment=foldnet_cpu
    python train.py experiment=fold_policy state=petrik     # the folding policy: sep-CMA-ES, no Lightning

Outputs in ``runs/<run_name>/``: checkpoints/{best.ckpt,last.ckpt}, tensorboard/,
metrics.json (the test metrics of the best checkpoint), .hydra/ (the composed config).
Checkpoints are read with ``weights_only=True`` (resuming and testing too: a file cannot run
code). On SIGTERM (a scheduler's stop) the run exits with status 143 and no metrics.json, its
last.ckpt (the last finished epoch's) kept for ``ckpt_path=last``; a run that fails before
writing anything leaves no output folder behind.
"""

from __future__ import annotations

import json
import logging
import warnings
from pathlib import Path

import hydra
import lightning as L
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from models.config import check, register
from models.fold_search import POLICY_SEARCH, train_policy

register()
log = logging.getLogger("train")
# Lightning's own use of a torch API that torch deprecates: nothing a user can act on
warnings.filterwarnings("ignore", message=r".*isinstance\(treespec, LeafSpec\)` is deprecated")
# a small set (the demo, tests) has fewer batches than the logging interval: the epoch means are still logged
warnings.filterwarnings("ignore", message=r".*smaller than the logging interval")
# Lightning's advert for its cloud logger, printed by every Trainer that has another logger
logging.getLogger("lightning.pytorch.utilities.rank_zero").addFilter(lambda r: "litlogger" not in r.getMessage())
SIGTERM_STATUS = 143  # 128 + SIGTERM, what a shell reports for a process a signal stopped


def resolve_ckpt(ckpt_path: str | None, output_dir: Path) -> str | None:
    """``last`` -> the run's last.ckpt when it exists (else start fresh); a path must exist."""
    if ckpt_path is None:
        return None
    if ckpt_path == "last":
        last = output_dir / "checkpoints" / "last.ckpt"
        return str(last) if last.exists() else None
    if not Path(ckpt_path).exists():
        raise FileNotFoundError(f"ckpt_path={ckpt_path}: no such checkpoint")
    return ckpt_path


def train(cfg: DictConfig) -> dict:
    if OmegaConf.select(cfg, "trainer._target_") == POLICY_SEARCH:
        from evaluation.harness import revision

        return train_policy(cfg, revision())
    check(cfg)
    out = Path(cfg.output_dir)
    L.seed_everything(cfg.seed, workers=True)
    datamodule = instantiate(cfg.data)
    model = instantiate(cfg.model, _convert_="all")  # plain lists in hparams: checkpoints load weights_only
    callbacks = [instantiate(c) for c in cfg.callbacks.values()]
    trainer = instantiate(cfg.trainer, callbacks=callbacks, logger=instantiate(cfg.logger))
    ckpt = resolve_ckpt(cfg.ckpt_path, out)
    if ckpt:
        log.info("resuming from %s", ckpt)
    from lightning.pytorch.utilities.exceptions import SIGTERMException

    try:
        trainer.fit(model, datamodule=datamodule, ckpt_path=ckpt, weights_only=True)
    except SIGTERMException:
        log.error("SIGTERM: training stopped; %s keeps the last finished epoch, resume with ckpt_path=last", out / "checkpoints")
        raise SystemExit(SIGTERM_STATUS) from None
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
    best = trainer.checkpoint_callback.best_model_path if trainer.checkpoint_callback else ""
    if cfg.test:
        tested = trainer.test(model, datamodule=datamodule, ckpt_path=best or None, verbose=False, weights_only=True)
        metrics.update({k: float(v) for k, v in (tested[0] if tested else {}).items()})
    result = {"run_name": cfg.run_name, "best_checkpoint": best, "metrics": metrics, "config": OmegaConf.to_container(cfg, resolve=True)}
    if trainer.is_global_zero:  # under DDP every rank gets here with the same reduced metrics; one writes them
        out.mkdir(parents=True, exist_ok=True)
        (out / "metrics.json").write_text(json.dumps(result, indent=1, sort_keys=True, default=str))
        log.info("best checkpoint %s; metrics in %s", best, out / "metrics.json")
    return result


@hydra.main(version_base="1.3", config_path="configs", config_name="train")
def main(cfg: DictConfig) -> None:
    from evaluation.harness import discard_unused

    try:
        train(cfg)
    except BaseException:
        discard_unused(Path(cfg.output_dir))
        raise


if __name__ == "__main__":
    main()
