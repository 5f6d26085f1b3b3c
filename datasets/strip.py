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
    saved trajectory-level split (`datasets.splits`); ``indices`` selects rows directly.
    """

    kind = "strip"
    count_field = "rgb"

    def item(self, f: h5py.File, row: int) -> dict:
        item = {k: torch.from_numpy(f[k][row]) for k in ("rgb", "mask", "midline", "camera_pose", "camera_intrinsics")}
        for k in ("path_type", "trajectory", "frame"):
            item[k] = torch.tensor(int(f[k][row]))
        item["index"] = torch.tensor(row)
        return item
