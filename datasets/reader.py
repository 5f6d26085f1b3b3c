"""The base of the HDF5 readers: a lazy torch `Dataset` over the rows of one of our files,
selected by a saved split (``split="train" | "val" | "test"``, `datasets.splits`) or by row
``indices``; the file is opened lazily in each process (DataLoader workers included) and never
shared across a fork. Subclasses name their ``kind`` (the schema `open_checked` validates),
the dataset that counts rows, and turn a row into a dict of tensors."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from torch.utils.data import Dataset

from datasets.schema import open_checked, validated
from datasets.splits import load_split


class H5Rows(Dataset):
    """Rows of a ``kind`` file. ``split`` (a saved split's part) or ``indices`` (rows), not
    both; neither: every row (``protocol``: the split's, `datasets.splits.PROTOCOLS`).
    ``transform`` is applied to each item. The file's content is
    validated once per process (`datasets.schema.validated`; ``validate=False`` skips it): a
    file that fails is refused with its problems."""

    kind: str = ""
    count_field: str = ""

    def __init__(
        self,
        path: str | Path,
        split: str | None = None,
        indices: np.ndarray | list[int] | None = None,
        transform: Callable[[dict], Any] | None = None,
        validate: bool = True,
        protocol: str = "trajectory",
    ):
        self.path = Path(path)
        with open_checked(self.path, kind=self.kind) as f:
            self._n = f[self.count_field].shape[0]
        problems = validated(self.path) if validate else []
        if problems:
            raise ValueError(f"{self.path} fails validation:\n  " + "\n  ".join(problems[:10]))
        if split is not None and indices is not None:
            raise ValueError("give split or indices, not both")
        if split is not None:
            parts = load_split(self.path, protocol)
            if split not in parts:
                raise ValueError(f"split must be one of {sorted(parts)}, got {split!r}")
            idx = parts[split]
        else:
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

    def item(self, f: h5py.File, row: int) -> dict:
        """Row ``row`` of the open file ``f`` as a dict of tensors."""
        raise NotImplementedError

    def __getitem__(self, i: int) -> dict:
        row = int(self.indices[i])
        try:
            item = self.item(self._h5(), row)
        except OSError as e:  # h5py names neither the file nor the row of a corrupt chunk
            raise OSError(f"{self.path}: row {row} cannot be read ({e}): the file is corrupt there") from e
        return self.transform(item) if self.transform else item

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_file"], state["_pid"] = None, -1
        return state
