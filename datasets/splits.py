"""The split of a dataset file, saved next to it (no torch needed).

Hanging (thesis 7.1.1.2): stratified on ``fell``, 20% test, then 20% of the rest validation,
fixed seed. Strip: the same fractions over whole trajectories, stratified on the path type,
never over frames (frames of one trajectory are nearly identical); the thesis's test set was
5,712 of 29,120 frames (19.6%). The split is saved next to the data as ``<file>.split.json``
(row indices per part, and for strip files the trajectory ids) and checked against the file it
was made for (number of rows and content hash) when loaded.

Protocols (strip files): ``trajectory`` (the split above: whole held-out strips, what a robot
meets) and ``frame`` (`FRAME_TEST_FRAMES` frames drawn at random as the test set, or 20% of a smaller
file's, whichever is fewer; 20% of the rest
validation: our reading of the thesis's 5,712 test frames, which is not a whole number of
251-frame trajectories; near-identical frames of one trajectory fall on both sides), saved as
``<file>.frame_split.json``.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import h5py
import numpy as np

from datasets.schema import dataset_kind, open_checked

SPLIT_SEED = 0
TEST_FRACTION = 0.2
VAL_FRACTION = 0.2
PROTOCOLS = ("trajectory", "frame")
#: the thesis's strip test set, in frames
FRAME_TEST_FRAMES = 5712


def _check_protocol(protocol: str) -> None:
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}")


def split_path(path: str | Path, protocol: str = "trajectory") -> Path:
    _check_protocol(protocol)
    path = Path(path)
    return path.with_name(path.name + (".split.json" if protocol == "trajectory" else ".frame_split.json"))


def frame_split(n: int, seed: int = SPLIT_SEED, test: int | None = None, val: float = VAL_FRACTION) -> dict[str, np.ndarray]:
    """Rows of train / val / test for the ``frame`` protocol: ``test`` rows at random (None: the
    thesis's `FRAME_TEST_FRAMES`, or `TEST_FRACTION` of a smaller file's rows, whichever is
    fewer), then ``val`` of the rest (rounded) to validation; sorted within each part."""
    if test is None:
        test = min(FRAME_TEST_FRAMES, int(round(TEST_FRACTION * n)))
    if not 0 < test < n:
        raise ValueError(f"the frame protocol's {test} test frames need a file of more rows, got {n}")
    idx = np.random.default_rng([seed, 1]).permutation(n)
    rest = idx[test:]
    n_val = int(round(val * len(rest)))
    return {"train": np.sort(rest[n_val:]), "val": np.sort(rest[:n_val]), "test": np.sort(idx[:test])}


def stratified_split(
    labels: np.ndarray, seed: int = SPLIT_SEED, test: float = TEST_FRACTION, val: float = VAL_FRACTION
) -> dict[str, np.ndarray]:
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


def fingerprint(f: h5py.File) -> str:
    """Content identity of a file: its config hash, else a hash of the labels."""
    if "config_hash" in f.attrs:
        return str(f.attrs["config_hash"])
    return hashlib.sha256(f["fell"][:].tobytes() + f["com_trajectory"][:, -1].tobytes()).hexdigest()[:16]


def _rows(f: h5py.File) -> int:
    return f["rgb" if dataset_kind(f) == "strip" else "fell"].shape[0]


def make_split(path: str | Path, seed: int = SPLIT_SEED, protocol: str = "trajectory") -> dict[str, np.ndarray]:
    """Compute the split of ``path`` and write it next to it (atomically)."""
    _check_protocol(protocol)
    with open_checked(path, kind=None) as f:
        kind, fp, n = dataset_kind(f), fingerprint(f), _rows(f)
        if kind == "strip":
            traj, path_type = f["trajectory"][:], f["path_type"][:]
        else:
            fell = f["fell"][:]
    doc: dict = {"dataset": Path(path).name, "kind": kind, "fingerprint": fp, "num_examples": int(n), "seed": seed, "protocol": protocol}
    if protocol == "frame":
        if kind != "strip":
            raise ValueError(f"{path}: the frame protocol is for strip files, this one is {kind}")
        split = frame_split(n, seed)
        doc.update(unit="frame", test_frames=len(split["test"]))
    elif kind == "strip":
        ids, first = np.unique(traj, return_index=True)
        by_traj = stratified_split(path_type[first], seed)
        split = {k: np.flatnonzero(np.isin(traj, ids[v])).astype(np.int64) for k, v in by_traj.items()}
        doc.update(
            stratify="path_type per trajectory", unit="trajectory", **{f"{k}_trajectories": ids[v].tolist() for k, v in by_traj.items()}
        )
    else:
        split = stratified_split(fell, seed)
        doc.update(stratify="fell", unit="example")
    doc.update(test_fraction=TEST_FRACTION, val_fraction=VAL_FRACTION, **{k: v.tolist() for k, v in split.items()})
    if protocol == "frame":
        doc["test_fraction"] = round(len(split["test"]) / n, 6)
    out = split_path(path, protocol)
    tmp = out.with_name(out.name + f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(doc))
    os.replace(tmp, out)
    return split


def load_split(path: str | Path, protocol: str = "trajectory") -> dict[str, np.ndarray]:
    """The saved split of ``path`` under ``protocol`` (made on first use); ValueError if it
    belongs to another file."""
    sp = split_path(path, protocol)
    if not sp.exists():
        return make_split(path, protocol=protocol)
    doc = json.loads(sp.read_text())
    with open_checked(path, kind=None) as f:
        n, fp = _rows(f), fingerprint(f)
    if doc.get("num_examples") != n or doc.get("fingerprint") != fp:
        raise ValueError(
            f"{sp}: split made for another dataset (n={doc.get('num_examples')}, fingerprint {doc.get('fingerprint')}); "
            f"{path} has n={n}, fingerprint {fp}. Delete the split file to remake it."
        )
    return {k: np.asarray(doc[k], np.int64) for k in ("train", "val", "test")}
