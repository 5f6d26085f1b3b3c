"""What the LightningModules share: the three steps through one ``_step(batch, stage)`` and
Adam over the injected network's parameters at ``hparams.lr``; the content hash of every
checkpoint's ``state_dict`` (`pipelines.checkpoint.HASH_KEY`: written on save, checked on
load); `EpochLine`, the one-line epoch summary printed when the progress bar is off."""

from __future__ import annotations

import logging
import time

import lightning as L
import torch

from pipelines.checkpoint import HASH_KEY, stamp, verify

log = logging.getLogger("train")


class EpochLine(L.Callback):
    """After each validation epoch (rank 0 only, and only when the trainer's progress bar is
    off, as in logs and batch jobs): ``epoch 3/10: train/loss 0.412, val/loss 0.398, val/f1_fell
    0.71 (38 s)``, every epoch-level metric the module logged."""

    def __init__(self):
        self.t0 = time.perf_counter()

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        self.t0 = time.perf_counter()

    def on_validation_epoch_end(self, trainer, pl_module) -> None:
        if trainer.sanity_checking or not trainer.is_global_zero or trainer.progress_bar_callback is not None:
            return
        cm = trainer.callback_metrics
        # a metric logged per step and per epoch appears as k, k_step and k_epoch: the epoch's mean only
        m = {k.removesuffix("_epoch"): float(v) for k, v in cm.items()
             if v.numel() == 1 and not k.endswith("_step") and f"{k}_epoch" not in cm}  # fmt: skip
        text = ", ".join(f"{k} {v:.4g}" for k, v in sorted(m.items()))
        log.info("epoch %d/%d: %s (%.0f s)", trainer.current_epoch + 1, trainer.max_epochs, text, time.perf_counter() - self.t0)


class StepsModule(L.LightningModule):
    """Subclasses set ``self.net`` and ``hparams.lr`` and implement ``_step``, which logs
    ``<stage>/loss`` and returns the loss. A subclass's ``on_save_checkpoint`` calls this
    one's last: it records the hash of the finished ``state_dict``."""

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        stamp(checkpoint)

    def run_settings(self) -> dict:
        """What a checkpoint records of how it was trained beside the hyper-parameters: the
        batch size (the datamodule's) and the trainer's precision (``32-true``, ``bf16-mixed``)."""
        dm = getattr(self.trainer, "datamodule", None)
        return {"batch_size": getattr(dm, "batch_size", None), "precision": str(self.trainer.precision)}

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        # train.py checks the file before it fits (naming it); this catches any other Lightning load
        if HASH_KEY in checkpoint:
            verify(checkpoint, "the checkpoint Lightning loads", type(self).__name__)

    def _step(self, batch: dict, stage: str) -> torch.Tensor:
        raise NotImplementedError

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        return self._step(batch, "train")

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._step(batch, "val")

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._step(batch, "test")

    def configure_optimizers(self):
        return torch.optim.Adam(self.net.parameters(), lr=self.hparams.lr)
