"""The LightningModule that trains a `HangNet` (injected, so robots load the plain net).

Targets per head (the batch comes from `datasets.hanging_datamodule`):
- classification: ``fell`` (1 fell, 0 hanged); loss = class-weighted binary cross-entropy
  (weights n / (2 n_c) from the training split, as Keras ``class_weight='balanced'``) plus
  ``l2`` * sum of squared kernel weights of the dense layers (Keras ``l2(0.01)``); val and test
  log precision, recall and F1 (fractions in [0, 1]) of both classes, as the thesis's table 7.1:
  ``{stage}/{precision,recall,f1}_fell`` with "fell" (the floor) the positive class, and
  ``{stage}/{precision,recall,f1}_hanged`` with "hanged" positive (the same metrics on
  1 - target and 1 - prediction); the prediction is fell when P(fall) > `models.hangnet.THRESHOLD`;
- regression: CoM at time step ``target_step`` (m, world); loss = sum_k w_k (d_k)^2 with
  w = (0.033, 0.033, 0.33) (thesis eq. 3.3), averaged over the batch;
- trajectory: all 51 CoM points; the same weighted loss averaged over the points.
"""

from __future__ import annotations

import torch
from torch import nn
from torchmetrics.classification import BinaryF1Score, BinaryPrecision, BinaryRecall

from models.hangnet import THRESHOLD, HangNet, preprocess
from models.lit_base import StepsModule

#: the positive class of each set of classification metrics: "fell" (to the floor) and "hanged"
CLASSES = ("fell", "hanged")


def class_flip(fell_pred: torch.Tensor, fell: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(prediction, target) with "hanged" the positive class: 1 - ``fell_pred`` and 1 - ``fell``
    (both (B,) of 0/1, 1 = fell), as int64, for the torchmetrics Binary* metrics."""
    return 1 - fell_pred.long(), 1 - fell.long()


class HangNetModule(StepsModule):
    def __init__(
        self,
        net: HangNet,
        lr: float = 1e-4,
        l2: float = 0.01,
        loss_weights: tuple[float, float, float] = (0.033, 0.033, 0.33),
        target_step: int = 50,
        class_weighting: bool = True,
    ):
        super().__init__()
        self.net = net
        self.save_hyperparameters(ignore=["net"])
        self.hparams["head"] = net.head
        self.hparams["output_activation"] = net.output_activation
        self.register_buffer("loss_w", torch.tensor(list(loss_weights), dtype=torch.float32))
        self.register_buffer("class_w", torch.ones(2))
        if net.head == "classification":  # "{stage}_{name}_{positive class}"; their states are not saved in checkpoints
            self.metrics = nn.ModuleDict(
                {f"{stage}_{name}_{label}": metric() for stage in ("val", "test") for label in CLASSES
                 for name, metric in (("precision", BinaryPrecision), ("recall", BinaryRecall), ("f1", BinaryF1Score))}
            )  # fmt: skip

    def setup(self, stage: str) -> None:
        dm = getattr(self.trainer, "datamodule", None)
        if self.net.head == "classification" and self.hparams.class_weighting and dm is not None:
            self.class_w = dm.class_weights().to(self.class_w)

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        dm = getattr(self.trainer, "datamodule", None)
        if dm is not None and hasattr(dm, "provenance"):
            checkpoint["laundrylab"] = {**dm.provenance(), **self.run_settings()}
        super().on_save_checkpoint(checkpoint)  # last: the state_dict's hash

    def forward(self, depth: torch.Tensor) -> torch.Tensor:
        return self.net(preprocess(depth))

    def _target(self, batch: dict) -> torch.Tensor:
        if self.net.head == "classification":
            return batch["fell"]
        if self.net.head == "regression":
            return batch["com_trajectory"][:, self.hparams.target_step]
        return batch["com_trajectory"]

    def loss(self, out: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        if self.net.head == "classification":
            w = self.class_w[y.long()]
            loss = nn.functional.binary_cross_entropy_with_logits(out, y, weight=w)
            if self.hparams.l2:
                kernels = [m.weight for m in self.net.modules() if isinstance(m, nn.Linear)]
                loss = loss + self.hparams.l2 * sum((k**2).sum() for k in kernels)
            return loss
        return ((out - y) ** 2 * self.loss_w).sum(-1).mean()

    def _step(self, batch: dict, stage: str) -> torch.Tensor:
        out = self(batch["depth"])
        y = self._target(batch)
        loss = self.loss(out, y)
        # sync_dist: under DDP every logged number is the mean over all ranks' batches (one scalar
        # all-reduce a step next to the gradients' all-reduce)
        self.log(f"{stage}/loss", loss, prog_bar=stage != "test", on_epoch=True, on_step=stage == "train", batch_size=len(y),
                 sync_dist=True)  # fmt: skip
        if self.net.head == "classification" and stage != "train":
            fell = (torch.sigmoid(out) > THRESHOLD).long()  # the prediction: 1 fell, 0 hanged
            for label in CLASSES:
                pred, target = (fell, y.long()) if label == "fell" else class_flip(fell, y)
                for name in ("precision", "recall", "f1"):
                    m = self.metrics[f"{stage}_{name}_{label}"]
                    m(pred, target)
                    self.log(f"{stage}/{name}_{label}", m, on_epoch=True, batch_size=len(y))
        elif stage != "train":
            err = out - y
            self.log(f"{stage}/mse", (err**2).sum(-1).mean(), on_epoch=True, batch_size=len(y), sync_dist=True)
        return loss
