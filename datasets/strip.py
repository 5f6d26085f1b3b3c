"""A lazy torch `Dataset` over a strip-folding file, with trajectory-level splits."""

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
from datasets.splits import load_split

__all__ = ["StripDataset", "load_split"]


class StripDataset(Dataset):
    """Frames of a strip HDF5 file as dicts of tensors.

    ``rgb`` (H, W, 3) uint8 (raw), ``midline`` (241, 3) float32 metres in the strip frame,
    ``mask`` (H, W) uint8, ``camera_pose`` (4, 4) float32 strip_from_camera (OpenCV axes),
    ``camera_intrinsics`` (4,) float32 (fx, fy, cx, cy) px, ``path_type``, ``trajectory``,
    ``frame`` and ``index`` (the row) as int64. ``split`` = train | val | test selects the
    saved trajectory-level split (`datasets.splits`); ``indices`` selects rows directly.
    The file is opened lazily in each process.
    """

    def __init__(
        self,
        path: str | Path,
        split: str | None = None,
        indices: np.ndarray | list[int] | None = None,
        transform: Callable[[dict], Any] | None = None,
    ):
        self.path = Path(path)
        with open_checked(self.path, kind="strip") as f:
            self._n = f["rgb"].shape[0]
        if split is not None and indices is not None:
            raise ValueError("give split or indices, not both")
        if split is not None:
            parts = load_split(self.path)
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

    def __getitem__(self, i: int) -> dict:
        row = int(self.indices[i])
        f = self._h5()
        item = {k: torch.from_numpy(f[k][row]) for k in ("rgb", "mask", "midline", "camera_pose", "camera_intrinsics")}
        for k in ("path_type", "trajectory", "frame"):
            item[k] = torch.tensor(int(f[k][row]))
        item["index"] = torch.tensor(row)
        return self.transform(item) if self.transform else item

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_file"], state["_pid"] = None, -1
        return state
