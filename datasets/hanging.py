"""Readers of the hanging dataset: a lazy torch `Dataset` and the thesis split.

The split (thesis 7.1.1.2): stratified on ``fell``, 20% test, then 20% of the rest validation,
fixed seed. It is saved next to the data as ``<file>.split.json`` and checked against the file
it was made for (number of examples and content hash) when loaded.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any, Callable

import h5py
import numpy as np
import torch
from torch.utils.data import Dataset

from datasets.schema import open_checked

SPLIT_SEED = 0
TEST_FRACTION = 0.2
VAL_FRACTION = 0.2


def split_path(path: str | Path) -> Path:
    path = Path(path)
    return path.with_name(path.name + ".split.json")


def stratified_split(labels: np.ndarray, seed: int = SPLIT_SEED, test: float = TEST_FRACTION, val: float = VAL_FRACTION) -> dict[str, np.ndarray]:
    """Indices of train / val / test: per class, ``test`` of the examples go to test, then
    ``val`` of the remaining to validation (rounded per class); sorted within each part."""
    labels = np.asarray(labels)
    if labels.ndim != 1 or len(labels) == 0:
        raise ValueError(f"labels must be a non-empty 1-D array, got shape {labels.shape}")
    rng = np.random.default_rng(seed)
    parts: dict[str, list[np.ndarray]] = {"train": [], "val": [], "test": []}
    for c in np.unique(labels):
        idx = rng.permutation(np.flatnonzero(labels == c))
        n_test = int(round(test * len(idx)))
        rest = idx[n_test:]
        n_val = int(round(val * len(rest)))
        parts["test"].append(idx[:n_test])
        parts["val"].append(rest[:n_val])
        parts["train"].append(rest[n_val:])
    return {k: np.sort(np.concatenate(v)).astype(np.int64) for k, v in parts.items()}


def _fingerprint(f: h5py.File) -> str:
    """Content identity of a hanging file: its config hash, else a hash of the labels."""
    if "config_hash" in f.attrs:
        return str(f.attrs["config_hash"])
    return hashlib.sha256(f["fell"][:].tobytes() + f["com_trajectory"][:, -1].tobytes()).hexdigest()[:16]


def make_split(path: str | Path, seed: int = SPLIT_SEED) -> dict[str, np.ndarray]:
    """Compute the thesis split of ``path`` and write it next to it (atomically)."""
    with open_checked(path) as f:
        fell = f["fell"][:]
        fp = _fingerprint(f)
    split = stratified_split(fell, seed)
    doc = {
        "dataset": Path(path).name,
        "fingerprint": fp,
        "num_examples": int(len(fell)),
        "stratify": "fell",
        "seed": seed,
        "test_fraction": TEST_FRACTION,
        "val_fraction": VAL_FRACTION,
        **{k: v.tolist() for k, v in split.items()},
    }
    out = split_path(path)
    tmp = out.with_name(out.name + f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(doc))
    os.replace(tmp, out)
    return split


def load_split(path: str | Path) -> dict[str, np.ndarray]:
    """The saved split of ``path`` (made on first use); ValueError if it belongs to another file."""
    sp = split_path(path)
    if not sp.exists():
        return make_split(path)
    doc = json.loads(sp.read_text())
    with open_checked(path) as f:
        n, fp = f["fell"].shape[0], _fingerprint(f)
    if doc.get("num_examples") != n or doc.get("fingerprint") != fp:
        raise ValueError(f"{sp}: split made for another dataset (n={doc.get('num_examples')}, fingerprint {doc.get('fingerprint')}); "
                         f"{path} has n={n}, fingerprint {fp}. Delete the split file to remake it.")
    return {k: np.asarray(doc[k], np.int64) for k in ("train", "val", "test")}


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
