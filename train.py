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
code) and carry the content hash of their weights (`pipelines.checkpoint.HASH_KEY`).
``ckpt_path`` is checked before the trainer starts (`check_resume`): the file must exist,
load with ``weights_only=True``, be a Lightning checkpoint, match its hash (one without a hash
resumes with a warning) and hold the model this run trains (the same network and head, the
same tensor names and shapes); otherwise a ValueError says what the file is. On SIGTERM (a
scheduler's stop) the run exits with status 143 and no metrics.json, its last.ckpt (the last
finished epoch's) kept for ``ckpt_path=last``. A run that fails before it produced a result (a
checkpoint, metrics.json; the Lightning runs' TensorBoard log and Hydra's .hydra/ do not count)
leaves no output folder behind; a folder that held anything else before the run (an earlier
run's results) is never removed.
"""

from __future__ import annotations

import json
import logging
import warnings
from pathlib import Path

import hydra
import lightning as L
import torch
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


def check_resume(ckpt: str | Path, model: L.LightningModule) -> None:
    """Before fitting: ``ckpt`` must load with ``weights_only=True``, be a Lightning checkpoint
    (``pytorch-lightning_version``, a ``state_dict``) whose content hash matches (none: a
    warning), of the model kind of ``model`` (`pipelines.checkpoint.kind`: FoldNet, HangNet and
    its head) and with its tensor names and shapes; ValueError saying what the file is."""
    from collections.abc import Mapping

    from pipelines.checkpoint import kind, verify

    path = Path(ckpt)
    try:
        c = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        raise ValueError(f"ckpt_path={path}: not a readable checkpoint (loaded with weights_only=True): {e}") from None
    if not isinstance(c, dict) or not isinstance(c.get("state_dict"), Mapping):
        raise ValueError(f"ckpt_path={path} is not a Lightning checkpoint of this project (no state_dict); "
                         f"resume from a train.py run's checkpoints/last.ckpt")  # fmt: skip
    theirs, run = c["state_dict"], kind(model.state_dict(), dict(model.hparams))
    found = kind(theirs, c.get("hyper_parameters") or c.get("hparams") or {})
    if "pytorch-lightning_version" not in c:
        raise ValueError(f"ckpt_path={path} is not a Lightning checkpoint of this project (a plain {found} weights file: no "
                         f"pytorch-lightning_version, no training state to resume); this run trains {run}: resume from a "
                         f"train.py run's checkpoints/last.ckpt")  # fmt: skip
    verify(c, path)
    if found != run:
        raise ValueError(f"ckpt_path={path} is a {found} checkpoint, this run trains {run}")
    mine = model.state_dict()
    missing, extra = sorted(set(mine) - set(theirs)), sorted(set(theirs) - set(mine))
    shapes = [f"{k} {tuple(theirs[k].shape)} (this run: {tuple(mine[k].shape)})" for k in sorted(mine.keys() & theirs.keys())
              if torch.is_tensor(theirs[k]) and tuple(theirs[k].shape) != tuple(mine[k].shape)]  # fmt: skip
    if missing or extra or shapes:
        parts = [f"{name}: {', '.join(v[:4])}{' ...' if len(v) > 4 else ''}" for name, v in
                 (("missing", missing), ("not in this run's model", extra), ("other shapes", shapes)) if v]  # fmt: skip
        raise ValueError(f"ckpt_path={path}: a {found} checkpoint that does not fit this run's {run} "
                         f"(another configuration, e.g. input_size or batch_norm?); {'; '.join(parts)}")  # fmt: skip


def train(cfg: DictConfig) -> dict:
    if OmegaConf.select(cfg, "trainer._target_") == POLICY_SEARCH:
        from evaluation.harness import revision

        return train_policy(cfg, revision())
    check(cfg)
    out = Path(cfg.output_dir)
    L.seed_everything(cfg.seed, workers=True)
    datamodule = instantiate(cfg.data)
    model = instantiate(cfg.model, _convert_="all")  # plain lists in hparams: checkpoints load weights_only
    ckpt = resolve_ckpt(cfg.ckpt_path, out)
    if ckpt:
        check_resume(ckpt, model)  # before the trainer starts its logger
        log.info("resuming from %s", ckpt)
    callbacks = [instantiate(c) for c in cfg.callbacks.values()]
    trainer = instantiate(cfg.trainer, callbacks=callbacks, logger=instantiate(cfg.logger))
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

    out = Path(cfg.output_dir)
    # Hydra has made out/.hydra by now; anything else there is an earlier run's, and then the
    # TensorBoard log counts as a result like the rest (discard_unused keeps any non-empty file)
    fresh = not out.is_dir() or all(p.name == ".hydra" for p in out.iterdir())
    try:
        train(cfg)
    except BaseException:
        discard_unused(out, keep=(".hydra", "tensorboard") if fresh else (".hydra",))
        raise


if __name__ == "__main__":
    main()
