"""A lazy torch `Dataset` over a hanging file (the split lives in `datasets.splits`)."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import torch
from torch.utils.data import Dataset

from datasets.schema import open_checked
from datasets.splits import load_split, make_split, split_path, stratified_split

__all__ = ["HangingDataset", "load_split", "make_split", "split_path", "stratified_split"]


class HangingDataset(Dataset):
    """Examples of a hanging HDF5 file as dicts of tensors.

    ``depth`` (240, 320) float32 metres (raw, unprocessed), ``com_trajectory`` (51, 3) float32
    metres (world frame), ``fell`` float32 scalar (1 fell, 0 hanged), ``index`` int64 row.
    The file is opened lazily in each process (DataLoader workers included) and never shared
    across a fork.
    """

    def __init__(self, path: str | Path, indices: np.ndarray | list[int] | None = None, transform: Callable[[dict], Any] | None = None):
        self.path = Path(path)
        with open_checked(self.path) as f:
            self._n = f["depth"].shape[0]
        idx = np.arange(self._n) if indices is None else np.asarray(indices, np.int64)
        if idx.ndim != 1 or (len(idx) and (idx.min() < 0 or idx.max() >= self._n)):
            raise ValueError(f"indices must be a 1-D array within [0, {self._n}) for {self.path}")
        self.indices = idx
        self.transform = transform
        self._file: h5py.File | None = None
        self._pid = -1

    def _h5(self) -> h5py.File:
        if self._file is None or self._pid != os.getpid():
            self._file = h5py.File(self.path, "r")
            self._pid = os.getpid()
        return self._file

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, i: int) -> dict:
        row = int(self.indices[i])
        f = self._h5()
        item = {
            "depth": torch.from_numpy(f["depth"][row]),
            "com_trajectory": torch.from_numpy(f["com_trajectory"][row]),
            "fell": torch.tensor(float(f["fell"][row])),
            "index": torch.tensor(row),
        }
        return self.transform(item) if self.transform else item

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_file"], state["_pid"] = None, -1
        return state
