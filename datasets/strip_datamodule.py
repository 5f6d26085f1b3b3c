"""Lightning DataModule of the strip-folding dataset: the trajectory-level split saved beside
the file (frames of one trajectory never on both sides), a per-epoch random share of the
training frames as an option (frames of one trajectory are highly correlated)."""

from __future__ import annotations

from pathlib import Path

import h5py

from datasets.datamodule import SplitDataModule
from datasets.strip import StripDataset


class StripDataModule(SplitDataModule):
    """``frames_per_epoch``: training frames visited per epoch, drawn afresh each epoch from
    (seed, epoch) (None: all of them). Batches hold the raw uint8 ``rgb`` (B, H, W, 3) and the
    ``midline`` (B, 241, 3) metres, strip frame; the LightningModule preprocesses."""

    def __init__(self, path: str, batch_size: int = 16, num_workers: int = 1, seed: int = 0, frames_per_epoch: int | None = None):
        super().__init__()
        self.path, self.batch_size, self.num_workers, self.seed = Path(path), batch_size, num_workers, seed
        self.frames_per_epoch = self.take = frames_per_epoch

    def setup(self, stage: str | None = None) -> None:
        for part in ("train", "val"):
            if not len(StripDataset(self.path, split=part)):
                raise ValueError(f"{self.path}: its saved split has no {part} trajectory; FoldNet needs train and val frames")

    def provenance(self) -> dict:
        """What the model was trained on: the file, its content fingerprint, the code."""
        from datasets.provenance import generator_string
        from datasets.splits import fingerprint

        with h5py.File(self.path, "r") as f:
            return {"dataset": str(self.path), "dataset_fingerprint": fingerprint(f), "num_examples": int(f["rgb"].shape[0]),
                    "dataset_generator": str(f.attrs.get("generator", "")), "trainer_generator": generator_string()}  # fmt: skip

    def dataset(self, part: str) -> StripDataset:
        return StripDataset(self.path, split=part)
