"""The published HDF5 schemas (see datasets/README.md) and the checks every reader runs.

Writers (`synth`, `datasets.zenodo`) build files from `Field` specs; readers call
`open_checked`, which raises `ValueError` naming the file and what is wrong for a foreign,
truncated or inconsistent file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
import yaml

HANGING_SCHEMA_VERSION = 1


@dataclass(frozen=True)
class Field:
    """One per-example dataset: shape without the leading N axis, dtype, HDF5 chunk rows."""

    name: str
    shape: tuple[int, ...]
    dtype: str
    compress: bool = False


def hanging_fields(height: int, width: int, num_samples: int, params: tuple[str, ...], diagnostics: tuple[str, ...]) -> list[Field]:
    fields = [
        Field("depth", (height, width), "float32", compress=True),
        Field("com_trajectory", (num_samples, 3), "float32"),
        Field("fell", (), "uint8"),
        Field("grasp_vertex", (), "int32"),
        Field("grasp_position", (3,), "float32"),
        Field("seed", (), "int64"),
    ]
    fields += [Field(f"params/{p}", (), "float32") for p in params]
    fields += [Field(f"diagnostics/{d}", (), "float32") for d in diagnostics]
    return fields


REQUIRED_HANGING_ATTRS = ("schema_version", "camera_intrinsics", "camera_pose", "t_floor", "fps", "config", "generator")


def create_datasets(f: h5py.File, fields: list[Field], n: int) -> None:
    """Create every field's dataset with N = ``n`` rows, chunked per example where large."""
    for fd in fields:
        shape = (n, *fd.shape)
        kw: dict = {"track_times": False}
        if fd.compress:
            kw.update(chunks=(1, *fd.shape), compression="gzip", compression_opts=4, shuffle=True)
        f.create_dataset(fd.name, shape=shape, dtype=fd.dtype, **kw)


def write_attrs(f: h5py.File, attrs: dict) -> None:
    """Attributes in sorted order so that files are byte-identical whatever built them."""
    for key in sorted(attrs):
        f.attrs[key] = attrs[key]


def _fail(path: Path | str, what: str) -> ValueError:
    return ValueError(f"{path}: {what}")


def open_checked(path: str | Path, kind: str = "hanging") -> h5py.File:
    """Open ``path`` read-only after checking it is a complete file of our ``kind``.

    Raises FileNotFoundError if it does not exist, ValueError if it is not HDF5, not ours,
    of another schema version, truncated or has inconsistent lengths.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such dataset file")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise _fail(path, f"not a readable HDF5 file ({e})") from None
    try:
        _check_layout(f, path, kind)
    except Exception:
        f.close()
        raise
    return f


def _check_layout(f: h5py.File, path: Path, kind: str) -> None:
    if kind != "hanging":
        raise ValueError(f"unknown dataset kind {kind!r}; expected 'hanging'")
    missing = [a for a in REQUIRED_HANGING_ATTRS if a not in f.attrs]
    if missing:
        raise _fail(path, f"not a laundrylab hanging file: missing attributes {missing}")
    version = int(f.attrs["schema_version"])
    if version != HANGING_SCHEMA_VERSION:
        raise _fail(path, f"schema_version {version}, expected {HANGING_SCHEMA_VERSION}")
    for name in ("depth", "com_trajectory", "fell", "grasp_vertex", "grasp_position", "seed"):
        if name not in f:
            raise _fail(path, f"missing dataset {name!r}")
    n = f["depth"].shape[0]
    w, h = (int(v) for v in np.asarray(f.attrs["camera_intrinsics"])[4:6])
    if f["depth"].shape[1:] != (h, w) or f["depth"].dtype != np.float32:
        raise _fail(path, f"depth must be float32 (N, {h}, {w}), got {f['depth'].dtype} {f['depth'].shape}")
    tr = f["com_trajectory"]
    if tr.ndim != 3 or tr.shape[2] != 3 or tr.dtype != np.float32:
        raise _fail(path, f"com_trajectory must be float32 (N, T, 3), got {tr.dtype} {tr.shape}")
    for name in ("com_trajectory", "fell", "grasp_vertex", "grasp_position", "seed"):
        if f[name].shape[0] != n:
            raise _fail(path, f"{name} has {f[name].shape[0]} rows, depth has {n} (truncated?)")
    for group in ("params", "diagnostics"):
        for name, ds in f.get(group, {}).items():
            if ds.shape != (n,):
                raise _fail(path, f"{group}/{name} has shape {ds.shape}, expected ({n},)")
    if n and f["depth"].id.get_storage_size() == 0 and f["depth"].chunks is not None:
        raise _fail(path, "depth holds no data (truncated write?)")


def validate_hanging(f: h5py.File, path: str | Path = "<file>", chunk: int = 256) -> list[str]:
    """Checks of a complete hanging file: the layout of `open_checked` (shapes, dtypes,
    lengths), then the content: no NaN, depth within [near, far], labels that agree with the
    trajectories. Returns the list of problems (empty when valid)."""
    try:
        _check_layout(f, Path(path), "hanging")
    except ValueError as e:
        return [str(e)]
    problems: list[str] = []
    n = f["depth"].shape[0]
    t_floor = float(f.attrs["t_floor"])
    camera = (yaml.safe_load(str(f.attrs["config"])) or {}).get("dataset", {}).get("camera", {})
    far, near = camera.get("far"), camera.get("near")
    for start in range(0, n, chunk):
        stop = min(n, start + chunk)
        depth = f["depth"][start:stop]
        if not np.all(np.isfinite(depth)):
            problems.append(f"depth rows [{start}, {stop}) contain NaN or inf")
        elif far is not None and (depth.min() < near * 0.999 or depth.max() > far * 1.001):
            problems.append(f"depth rows [{start}, {stop}) outside [near, far] = [{near}, {far}]")
    com = f["com_trajectory"][:]
    if not np.all(np.isfinite(com)):
        problems.append("com_trajectory contains NaN or inf")
    fell = f["fell"][:]
    if not set(np.unique(fell)) <= {0, 1}:
        problems.append("fell holds values other than 0 and 1")
    expected = (com[:, -1, 2] < t_floor).astype(np.uint8)
    bad = np.flatnonzero(expected != fell)
    if len(bad):
        problems.append(f"fell disagrees with com_trajectory[:, -1, 2] < t_floor at rows {bad[:10].tolist()}")
    gp = f["grasp_position"][:]
    known = f["grasp_vertex"][:] >= 0  # -1: unknown (imported public data), position NaN
    if not np.all(np.isfinite(gp[known])):
        problems.append("grasp_position contains NaN where grasp_vertex is known")
    for name, ds in f.get("params", {}).items():
        if not np.all(np.isfinite(ds[:])):
            problems.append(f"params/{name} contains NaN")
    return [f"{path}: {p}" for p in problems]
