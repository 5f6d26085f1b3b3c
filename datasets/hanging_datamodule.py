"""Lightning DataModule of the hanging dataset with the thesis split saved beside the data."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import torch

from datasets.datamodule import EpochShuffle, SplitDataModule
from datasets.hanging import HangingDataset, load_split

__all__ = ["EpochShuffle", "HangingDataModule"]


class HangingDataModule(SplitDataModule):
    def __init__(self, path: str, batch_size: int = 32, num_workers: int = 2, seed: int = 0, limit_train: int | None = None):
        super().__init__()
        self.path, self.batch_size, self.num_workers, self.seed = Path(path), batch_size, num_workers, seed
        self.limit_train = limit_train
        self.split: dict[str, np.ndarray] | None = None

    def setup(self, stage: str | None = None) -> None:
        if self.split is None:
            self.split = load_split(self.path)
            if self.limit_train:
                self.split["train"] = self.split["train"][: self.limit_train]

    def class_weights(self) -> torch.Tensor:
        """(w_hanged, w_fell) = n / (2 n_c) over the training split."""
        self.setup()
        with h5py.File(self.path, "r") as f:
            fell = f["fell"][:][self.split["train"]]
        counts = np.bincount(fell, minlength=2).astype(np.float64)
        return torch.tensor(len(fell) / (2 * np.maximum(counts, 1)), dtype=torch.float32)

    def provenance(self) -> dict:
        """What the model was trained on: the file, its content fingerprint, the code."""
        from datasets.provenance import generator_string
        from datasets.splits import fingerprint

        with h5py.File(self.path, "r") as f:
            camera = None
            if "camera_intrinsics" in f.attrs and "camera_pose" in f.attrs:  # the exported model card's camera
                camera = {"intrinsics": [float(v) for v in f.attrs["camera_intrinsics"]],
                          "world_from_camera": np.asarray(f.attrs["camera_pose"], float).tolist()}  # fmt: skip
            return {
                "camera": camera,
                "dataset": str(self.path),
                "dataset_fingerprint": fingerprint(f),
                "num_examples": int(f["fell"].shape[0]),
                "dataset_generator": str(f.attrs.get("generator", "")),
                "trainer_generator": generator_string(),
            }

    def dataset(self, part: str) -> HangingDataset:
        return HangingDataset(self.path, indices=self.split[part])
