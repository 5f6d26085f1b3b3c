"""What the LightningModules share: the three steps through one ``_step(batch, stage)`` and
Adam over the injected network's parameters at ``hparams.lr``."""

from __future__ import annotations

import lightning as L
import torch


class StepsModule(L.LightningModule):
    """Subclasses set ``self.net`` and ``hparams.lr`` and implement ``_step``, which logs
    ``<stage>/loss`` and returns the loss."""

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
