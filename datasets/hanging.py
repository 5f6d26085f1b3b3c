"""A lazy torch `Dataset` over a hanging file (the split lives in `datasets.splits`)."""

from __future__ import annotations

import h5py
import torch

from datasets.reader import H5Rows
from datasets.splits import load_split, make_split, split_path, stratified_split

__all__ = ["HangingDataset", "load_split", "make_split", "split_path", "stratified_split"]


class HangingDataset(H5Rows):
    """Examples of a hanging HDF5 file as dicts of tensors.

    ``depth`` (240, 320) float32 metres (raw, unprocessed), ``com_trajectory`` (51, 3) float32
    metres (world frame), ``fell`` float32 scalar (1 fell, 0 hanged), ``index`` int64 row.
    ``split`` = train | val | test selects the saved split (stratified on ``fell``,
    `datasets.splits`); ``indices`` selects rows directly (`datasets.reader.H5Rows`).
    """

    kind = "hanging"
    count_field = "depth"

    def item(self, f: h5py.File, row: int) -> dict:
        return {
            "depth": torch.from_numpy(f["depth"][row]),
            "com_trajectory": torch.from_numpy(f["com_trajectory"][row]),
            "fell": torch.tensor(float(f["fell"][row])),
            "index": torch.tensor(row),
        }
