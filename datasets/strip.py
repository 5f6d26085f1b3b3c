"""A lazy torch `Dataset` over a strip-folding file, with trajectory-level splits."""

from __future__ import annotations

import h5py
import torch

from datasets.reader import H5Rows
from datasets.splits import load_split

__all__ = ["StripDataset", "load_split"]


class StripDataset(H5Rows):
    """Frames of a strip HDF5 file as dicts of tensors.

    ``rgb`` (H, W, 3) uint8 (raw), ``midline`` (241, 3) float32 metres in the strip frame,
    ``mask`` (H, W) uint8, ``camera_pose`` (4, 4) float32 strip_from_camera (OpenCV axes),
    ``camera_intrinsics`` (4,) float32 (fx, fy, cx, cy) px, ``path_type``, ``trajectory``,
    ``frame`` and ``index`` (the row) as int64. ``split`` = train | val | test selects the
    saved split of ``protocol`` (`datasets.splits`: ``trajectory`` or ``frame``); ``indices``
    selects rows directly. ``features``: a `datasets.strip_features` cache of this file; its
    row's ``features`` (C, h, w) float16 replace ``rgb`` and ``mask`` in the items.
    """

    kind = "strip"
    count_field = "rgb"

    def __init__(self, *args, features=None, **kwargs):
        super().__init__(*args, **kwargs)
        from datasets.strip_features import StripFeatures

        self.features = None if features is None else StripFeatures(features)
        self._small: dict | None = None

    def small(self, f: h5py.File) -> dict:
        """`SMALL_FIELDS` of every row, read whole once (about 3 KB a row: 84 MB for 29,116
        frames; a forked DataLoader worker inherits them, a pickled copy reads its own): h5py's
        per-row reads of these chunked fields (4,096 rows a chunk) cost more than the training
        step itself when training from a feature cache."""
        if self._small is None:
            self._small = {k: f[k][:] for k in SMALL_FIELDS}
        return self._small

    def item(self, f: h5py.File, row: int) -> dict:
        small = self.small(f)
        item = {k: torch.from_numpy(small[k][row].copy()) for k in ("midline", "camera_pose", "camera_intrinsics")}
        if self.features is not None:
            item["features"] = self.features[row]
        else:
            item.update({k: torch.from_numpy(f[k][row]) for k in ("rgb", "mask")})
        for k in ("path_type", "trajectory", "frame"):
            item[k] = torch.tensor(int(small[k][row]))
        item["index"] = torch.tensor(row)
        return item

    def __getstate__(self) -> dict:
        state = super().__getstate__()
        state["_small"] = None
        return state


#: the per-row fields `StripDataset` holds in memory
SMALL_FIELDS = ("midline", "camera_pose", "camera_intrinsics", "path_type", "trajectory", "frame")
