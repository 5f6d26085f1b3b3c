"""The LightningModule that trains a `FoldNet` (injected, so robots load the plain net).

Batches come from `datasets.strip_datamodule`: raw uint8 ``rgb`` (B, H, W, 3), or with a feature
cache the frozen blocks' output ``features`` (B, C, h, w) (`datasets.strip_features`), and the
``midline`` (B, 241, 3), metres, strip frame (mapped to each frame's camera frame for a net
with ``output_frame="camera"``, by the batch's ``camera_pose``). Loss: MSE over the 723 numbers (thesis 6.4.2);
logged besides: the mean Euclidean error over the 241 points (eq. 7.8), metres, and
``train/dead_relu``: the share of the dense 1024's units that are zero for every example of the
batch (dead units: the symptom of unscaled HED features, `models.foldnet`). Adam.
``channels_last`` puts the conv stack in NHWC memory order (faster on CPU with bf16 autocast,
``trainer.precision=bf16-mixed``). Images are preprocessed in the network's input convention
(`FoldNet.convention`), which the checkpoint's hyper-parameters record (``convention``), with the
initialisation's provenance (``init``, ``init_info``).

Options (ours; the thesis fine-tunes every layer at one learning rate):

- ``frozen_blocks`` k in 0..5: the convolutions of blocks 1..k keep their initial weights (not
  in the optimiser). With a feature cache of block j <= k's output blocks 1..j never run.
- ``conv_lr``: the learning rate of the trained convolutions (None: ``lr``, as the dense layers).
- ``feature_norm``: how `FoldNet.feature_mean` and `FoldNet.feature_scale` are set from the
  pool5 features of the first `SCALE_FRAMES` training frames (in the split's order) before
  training starts (a resumed run keeps its checkpoint's): ``scale``, one 1 / std for every
  channel, no shift; ``standardize``, each channel's mean and 1 / std (a channel that is always
  0 keeps scale 1); None leaves them (0 and 1: the thesis).
- ``fused_adam``: torch's fused Adam kernel (the same update rule as the default loop, rounded
  differently): on 2 CPU cores its step over the 26 M dense weights took 37 ms against 211 ms,
  where their forward and backward took 156 ms (batch 32, beside another job:
  ``python bench/foldnet_adam.py``).
"""

from __future__ import annotations

import torch
from torch import nn

from models.foldnet import FoldNet, preprocess, to_camera_frame
from models.lit_base import StepsModule


def mean_point_error(pred: torch.Tensor, truth: torch.Tensor) -> torch.Tensor:
    """Eq. 7.8 per example: the mean over the 241 points of the Euclidean error (m)."""
    return (pred - truth).norm(dim=-1).mean(dim=-1)


#: ``kaiming``: the output layer as the rest of the net (thesis); ``mean_shape`` (ours): it
#: starts at the training split's mean midline (`FoldNet.start_at_shape`).
HEAD_INITS = ("kaiming", "mean_shape")
#: training frames whose pool5 statistics set ``feature_norm``
SCALE_FRAMES = 64
FEATURE_NORMS = ("scale", "standardize")


class FoldNetModule(StepsModule):
    def __init__(self, net: FoldNet, lr: float = 1e-4, channels_last: bool = True, head_init: str = "kaiming",
                 frozen_blocks: int = 0, conv_lr: float | None = None, feature_norm: str | None = None,
                 fused_adam: bool = True):  # fmt: skip
        super().__init__()
        self.net = net
        self.save_hyperparameters(ignore=["net"])
        self.hparams["input_size"] = net.input_size
        self.hparams["batch_norm"] = net.batch_norm
        if head_init not in HEAD_INITS:
            raise ValueError(f"head_init must be one of {HEAD_INITS}, got {head_init!r}")
        if not isinstance(frozen_blocks, int) or not 0 <= frozen_blocks <= 5:
            raise ValueError(f"frozen_blocks must be an integer in 0..5, got {frozen_blocks!r}")
        if conv_lr is not None and not conv_lr > 0:
            raise ValueError(f"conv_lr must be > 0 or None, got {conv_lr!r}")
        if feature_norm is not None and feature_norm not in FEATURE_NORMS:
            raise ValueError(f"feature_norm must be one of {FEATURE_NORMS} or None, got {feature_norm!r}")
        self.hparams["init"] = net.init
        self.hparams["init_info"] = dict(net.init_info)
        self.hparams["convention"] = net.convention
        self.hparams["output_frame"] = net.output_frame
        self.start = net.block_end(frozen_blocks)
        for p in net.features[: self.start].parameters():
            p.requires_grad_(False)
        self._head_started = False
        self._scaled = False
        self.cache_blocks = frozen_blocks  # the blocks a batch's ``features`` went through (the datamodule's cache says)
        if channels_last:
            self.net.to(memory_format=torch.channels_last)

    def setup(self, stage: str) -> None:
        # before Lightning restores a checkpoint (ckpt_path=last), so a resumed run keeps its weights
        if stage != "fit":
            return
        dm = self.trainer.datamodule
        if hasattr(dm, "check_features"):
            self.cache_blocks = dm.check_features(self.net, self.hparams.frozen_blocks)
        if self.hparams.feature_norm is not None and not self._scaled:
            self._scaled = True
            mean, std = self.pool5_stats(dm.first_train_batches(SCALE_FRAMES))
            self.net.feature_mean.copy_(mean)
            self.net.feature_scale.copy_(1.0 / std)
            self.net.init += (f"; pool5 {self.hparams.feature_norm}d by {SCALE_FRAMES} training frames' statistics "
                              f"(std {float(std.mean()):.4g} mean over channels)")  # fmt: skip
            self.hparams["init"] = self.net.init
        if self.hparams.head_init == "mean_shape" and not self._head_started:
            if not hasattr(dm, "mean_train_midline"):
                raise ValueError("head_init=mean_shape needs a datamodule with mean_train_midline() (data=strip)")
            self.net.start_at_shape(dm.mean_train_midline(self.net.output_frame))
            self._head_started = True
            self.net.init += "; output layer started at the mean training midline"
            self.hparams["init"] = self.net.init

    @torch.no_grad()
    def pool5_stats(self, batches) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-channel (mean, std) (C,) that ``feature_norm`` gives the pool5 features of
        ``batches`` (fp32): ``scale``: zeros and the std over everything; ``standardize``:
        each channel's mean and std over examples and cells (a channel with std 0 gets 1)."""
        f = torch.cat([self.net.conv_output(self._input(b), self._start_of(b)).float() for b in batches])
        c = f.shape[1]
        std_all = float(f.std())
        if not std_all > 0:
            raise ValueError(f"feature_norm: the pool5 features of the first training frames have std {std_all}")
        if self.hparams.feature_norm == "scale":
            return torch.zeros(c), torch.full((c,), std_all)
        per = f.transpose(0, 1).reshape(c, -1)
        mean, std = per.mean(1), per.std(1)
        return mean, torch.where(std > 1e-6 * std_all, std, torch.ones_like(std))

    def on_fit_start(self) -> None:
        print(f"FoldNet initialisation: {self.net.init}")  # loud, also in the checkpoint's hyper_parameters

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        dm = getattr(self.trainer, "datamodule", None)
        info = dm.provenance() if dm is not None and hasattr(dm, "provenance") else {}
        checkpoint["laundrylab"] = {**info, "model": "foldnet", "init": self.net.init, **self.run_settings()}
        super().on_save_checkpoint(checkpoint)  # last: the state_dict's hash

    def configure_optimizers(self):
        convs = [p for p in self.net.features.parameters() if p.requires_grad]
        dense = list(self.net.head.parameters())
        groups = [{"params": dense, "lr": self.hparams.lr}]
        if convs:
            groups.append({"params": convs, "lr": self.hparams.conv_lr or self.hparams.lr})
        return torch.optim.Adam(groups, lr=self.hparams.lr, fused=bool(self.hparams.fused_adam))

    def _start_of(self, batch: dict) -> int:
        return self.cache_blocks if "features" in batch else 0

    def _input(self, batch: dict) -> torch.Tensor:
        if "features" in batch:
            x = batch["features"].float()
        else:
            x = preprocess(batch["rgb"], self.net.input_size, self.net.convention)
        if self.hparams.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        return x

    def forward(self, rgb: torch.Tensor) -> torch.Tensor:
        return self.net(self._input({"rgb": rgb}))

    def _step(self, batch: dict, stage: str) -> torch.Tensor:
        net = self.net
        hidden = net.hidden(net.pooled(self._input(batch), self._start_of(batch)))
        pred = net.head[3](hidden).view(-1, *batch["midline"].shape[1:])
        truth = batch["midline"]
        if self.net.output_frame == "camera":  # a rigid map: the loss and eq. 7.8 are the same in either frame
            truth = to_camera_frame(truth.double(), batch["camera_pose"].double())
        truth = truth.to(pred.dtype)
        loss = nn.functional.mse_loss(pred, truth)
        n = len(truth)
        # under DDP every logged number is the mean over all ranks' batches (one scalar all-reduce a
        # step next to the gradients' all-reduce)
        self.log(f"{stage}/loss", loss, prog_bar=stage != "test", on_epoch=True, on_step=stage == "train", batch_size=n, sync_dist=True)
        if stage == "train":
            dead = (hidden.detach().amax(0) <= 0).float().mean()
            self.log("train/dead_relu", dead, on_epoch=True, on_step=False, batch_size=n, sync_dist=True)
        else:
            self.log(f"{stage}/mean_error_m", mean_point_error(pred.float(), truth.float()).mean(), on_epoch=True, batch_size=n,
                     sync_dist=True)  # fmt: skip
        return loss
