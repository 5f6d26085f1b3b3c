"""The LightningModule that trains a `FoldNet` (injected, so robots load the plain net).

Batches come from `datasets.strip_datamodule`: raw uint8 ``rgb`` (B, H, W, 3) and the
``midline`` (B, 241, 3), metres, strip frame. Loss: MSE over the 723 numbers (thesis 6.4.2);
logged besides: the mean Euclidean error over the 241 points (eq. 7.8), metres. Adam.
``channels_last`` puts the conv stack in NHWC memory order (faster on CPU with bf16 autocast,
``trainer.precision=bf16-mixed``). Images are preprocessed in the network's input convention
(`FoldNet.convention`), which the checkpoint's hyper-parameters record (``convention``), with the
initialisation's provenance (``init``, ``init_info``).
"""

from __future__ import annotations

import torch
from torch import nn

from models.foldnet import FoldNet, preprocess
from models.lit_base import StepsModule


def mean_point_error(pred: torch.Tensor, truth: torch.Tensor) -> torch.Tensor:
    """Eq. 7.8 per example: the mean over the 241 points of the Euclidean error (m)."""
    return (pred - truth).norm(dim=-1).mean(dim=-1)


#: ``kaiming``: the output layer as the rest of the net (thesis); ``mean_shape`` (ours): it
#: starts at the training split's mean midline (`FoldNet.start_at_shape`).
HEAD_INITS = ("kaiming", "mean_shape")


class FoldNetModule(StepsModule):
    def __init__(self, net: FoldNet, lr: float = 1e-4, channels_last: bool = True, head_init: str = "kaiming"):
        super().__init__()
        self.net = net
        self.save_hyperparameters(ignore=["net"])
        self.hparams["input_size"] = net.input_size
        self.hparams["batch_norm"] = net.batch_norm
        if head_init not in HEAD_INITS:
            raise ValueError(f"head_init must be one of {HEAD_INITS}, got {head_init!r}")
        self.hparams["init"] = net.init
        self.hparams["init_info"] = dict(net.init_info)
        self.hparams["convention"] = net.convention
        self._head_started = False
        if channels_last:
            self.net.to(memory_format=torch.channels_last)

    def setup(self, stage: str) -> None:
        # before Lightning restores a checkpoint (ckpt_path=last), so a resumed run keeps its weights
        if stage == "fit" and self.hparams.head_init == "mean_shape" and not self._head_started:
            dm = self.trainer.datamodule
            if not hasattr(dm, "mean_train_midline"):
                raise ValueError("head_init=mean_shape needs a datamodule with mean_train_midline() (data=strip)")
            self.net.start_at_shape(dm.mean_train_midline())
            self._head_started = True
            self.net.init += "; output layer started at the mean training midline"
            self.hparams["init"] = self.net.init

    def on_fit_start(self) -> None:
        print(f"FoldNet initialisation: {self.net.init}")  # loud, also in the checkpoint's hyper_parameters

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        dm = getattr(self.trainer, "datamodule", None)
        info = dm.provenance() if dm is not None and hasattr(dm, "provenance") else {}
        checkpoint["laundrylab"] = {**info, "model": "foldnet", "init": self.net.init}
        super().on_save_checkpoint(checkpoint)  # last: the state_dict's hash

    def forward(self, rgb: torch.Tensor) -> torch.Tensor:
        x = preprocess(rgb, self.net.input_size, self.net.convention)
        if self.hparams.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        return self.net(x)

    def _step(self, batch: dict, stage: str) -> torch.Tensor:
        pred = self(batch["rgb"])
        truth = batch["midline"].to(pred.dtype)
        loss = nn.functional.mse_loss(pred, truth)
        n = len(truth)
        # under DDP every logged number is the mean over all ranks' batches (one scalar all-reduce a
        # step next to the gradients' all-reduce)
        self.log(f"{stage}/loss", loss, prog_bar=stage != "test", on_epoch=True, on_step=stage == "train", batch_size=n, sync_dist=True)
        if stage != "train":
            self.log(f"{stage}/mean_error_m", mean_point_error(pred.float(), truth.float()).mean(), on_epoch=True, batch_size=n,
                     sync_dist=True)  # fmt: skip
        return loss
