"""Lightning DataModule of the strip-folding dataset: a saved split of one of two protocols
(`datasets.splits`: ``trajectory``, whole held-out strips, frames of one trajectory never on both
sides; ``frame``, 5,712 random test frames as our reading of the thesis), a per-epoch random share
of the training frames as an option (frames of one trajectory are highly correlated), and the
frozen conv blocks' cached output instead of the pixels as another (`datasets.strip_features`)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from datasets.datamodule import SplitDataModule
from datasets.splits import PROTOCOLS
from datasets.strip import StripDataset


class StripDataModule(SplitDataModule):
    """``frames_per_epoch``: training frames visited per epoch, drawn afresh each epoch from
    (seed, epoch) (None: all of them). ``val_frames``: validate on a fixed random subset of that
    many validation frames, drawn once from ``seed`` across every validation trajectory (None:
    all; cheaper than ``trainer.limit_val_batches``, which keeps only the first trajectories).
    ``protocol``: the split (``trajectory`` | ``frame``). ``features``: a feature cache of the
    file; train and val batches then hold its ``features`` (B, C, h, w) float16 instead of the
    pixels; test batches always hold the pixels (the test runs the whole net).
    Batches hold the raw uint8 ``rgb`` (B, H, W, 3) and the
    ``midline`` (B, 241, 3) metres, strip frame; the LightningModule preprocesses."""

    def __init__(self, path: str, batch_size: int = 16, num_workers: int = 1, seed: int = 0, frames_per_epoch: int | None = None,
                 val_frames: int | None = None, protocol: str = "trajectory", features: str | None = None):  # fmt: skip
        super().__init__()
        if val_frames is not None and (not isinstance(val_frames, int) or val_frames < 1):
            raise ValueError(f"val_frames must be an integer >= 1 or None, got {val_frames!r}")
        if protocol not in PROTOCOLS:
            raise ValueError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}")
        self.val_frames, self.protocol = val_frames, protocol
        self.features = None if features is None else Path(features)
        self.path, self.batch_size, self.num_workers, self.seed = Path(path), batch_size, num_workers, seed
        self.frames_per_epoch = self.take = frames_per_epoch

    def setup(self, stage: str | None = None) -> None:
        for part in ("train", "val"):
            if not len(StripDataset(self.path, split=part, protocol=self.protocol)):
                raise ValueError(f"{self.path}: its saved {self.protocol} split has no {part} frame; FoldNet needs train and val frames")

    def check_features(self, net, frozen_blocks: int) -> int:
        """The blocks the feature cache (if any; else 0) ran: ValueError unless it holds the
        output of ``net``'s first k <= ``frozen_blocks`` blocks, as initialised, over this file
        (`datasets.strip_features`)."""
        if self.features is None:
            return 0
        from datasets.strip_features import check_cache, expected_attrs

        with h5py.File(self.features, "r") as f:
            blocks = int(f.attrs.get("blocks", 0))
        if not 1 <= blocks <= frozen_blocks:
            raise ValueError(f"data.features={self.features} holds block {blocks}'s output: needs model.frozen_blocks >= {max(blocks, 1)} "
                             f"(blocks the cache ran are not trained), got {frozen_blocks}")  # fmt: skip
        check_cache(self.features, expected_attrs(self.path, net, blocks, "bf16"))
        return blocks

    def provenance(self) -> dict:
        """What the model was trained on: the file, its content fingerprint, the code, the
        split's protocol, the feature cache (if any)."""
        from datasets.provenance import generator_string
        from datasets.splits import fingerprint

        with h5py.File(self.path, "r") as f:
            info = {"dataset": str(self.path), "dataset_fingerprint": fingerprint(f), "num_examples": int(f["rgb"].shape[0]),
                    "dataset_generator": str(f.attrs.get("generator", "")), "trainer_generator": generator_string(),
                    "protocol": self.protocol}  # fmt: skip
        if self.features is not None:
            with h5py.File(self.features, "r") as f:
                attrs = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in f.attrs.items()}
            info["features"] = {"file": str(self.features), **attrs}
        return info

    def mean_train_midline(self, frame: str = "strip") -> np.ndarray:
        """The training split's mean midline (241, 3) float64, metres, in the strip frame or
        (``frame="camera"``) in each frame's camera frame (OpenCV axes)."""
        from models.foldnet import to_camera_frame

        rows = StripDataset(self.path, split="train", protocol=self.protocol).indices.tolist()
        with h5py.File(self.path, "r") as f:
            mid = f["midline"][rows].astype("float64")
            if frame == "camera":
                mid = to_camera_frame(mid, f["camera_pose"][rows].astype("float64"))
            elif frame != "strip":
                raise ValueError(f"frame must be 'strip' or 'camera', got {frame!r}")
        return mid.mean(0)

    def first_train_batches(self, n: int) -> list[dict]:
        """The first ``n`` training frames (in row order) as batches, as training sees them."""
        import torch

        ds = self.dataset("train")
        ds.indices = ds.indices[:n]
        return list(torch.utils.data.DataLoader(ds, batch_size=self.batch_size))

    def dataset(self, part: str) -> StripDataset:
        ds = StripDataset(self.path, split=part, protocol=self.protocol, features=self.features if part != "test" else None)
        if part == "val" and self.val_frames is not None and self.val_frames < len(ds):
            rng = np.random.default_rng([self.seed, 7])
            ds.indices = np.sort(rng.choice(ds.indices, self.val_frames, replace=False))
        return ds
