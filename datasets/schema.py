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
STRIP_SCHEMA_VERSION = 1
KINDS = ("hanging", "strip")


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


def strip_fields(height: int, width: int, points: int, params: tuple[str, ...], diagnostics: tuple[str, ...]) -> list[Field]:
    fields = [
        Field("rgb", (height, width, 3), "uint8", compress=True),
        Field("mask", (height, width), "uint8", compress=True),
        Field("midline", (points, 3), "float32"),
        Field("path_type", (), "uint8"),
        Field("trajectory", (), "int32"),
        Field("frame", (), "int16"),
        Field("camera_pose", (4, 4), "float32"),
        Field("camera_intrinsics", (4,), "float32"),
        Field("seed", (), "int64"),
    ]
    fields += [Field(f"params/{p}", (), "float32") for p in params]
    fields += [Field(f"diagnostics/{d}", (), "float32") for d in ("attempts", *diagnostics)]
    return fields


REQUIRED_STRIP_ATTRS = ("schema_version", "frames_per_trajectory", "fps", "path_types", "config", "generator")
STRIP_DATASETS = ("rgb", "mask", "midline", "path_type", "trajectory", "frame", "camera_pose", "camera_intrinsics", "seed")


#: Rows per chunk of the small (uncompressed) fields; the images are one row per chunk.
SMALL_CHUNK_ROWS = 4096


def create_datasets(f: h5py.File, fields: list[Field], n: int) -> None:
    """Create every field's dataset with N = ``n`` rows, chunked per example where large, and
    every chunk carrying HDF5's Fletcher-32 checksum, so that a flipped byte anywhere in a
    field is a read error (`checksums_on`), never a silently wrong value."""
    for fd in fields:
        shape = (n, *fd.shape)
        kw: dict = {"track_times": False, "fletcher32": True}
        if fd.compress:
            kw.update(chunks=(1, *fd.shape), compression="gzip", compression_opts=4, shuffle=True)
        else:
            kw.update(chunks=(max(1, min(n, SMALL_CHUNK_ROWS)), *fd.shape))
        f.create_dataset(fd.name, shape=shape, dtype=fd.dtype, **kw)


def checksums_on(f: h5py.File) -> list[str]:
    """The per-example datasets of ``f`` written without a per-chunk checksum (files made
    before checksums were written: their fields are still read, but a flipped byte in them
    is caught only where a value check sees it)."""
    out: list[str] = []
    f.visititems(lambda name, obj: out.append(name) if isinstance(obj, h5py.Dataset) and not obj.fletcher32 else None)
    return sorted(out)


def write_attrs(f: h5py.File, attrs: dict) -> None:
    """Attributes in sorted order so that files are byte-identical whatever built them."""
    for key in sorted(attrs):
        f.attrs[key] = attrs[key]


def _fail(path: Path | str, what: str) -> ValueError:
    return ValueError(f"{path}: {what}")


def dataset_kind(f: h5py.File) -> str:
    """The kind of one of our files (its ``dataset`` attribute; files without it are hanging
    files written before the attribute existed)."""
    return str(f.attrs.get("dataset", "hanging"))


def open_checked(path: str | Path, kind: str | None = "hanging") -> h5py.File:
    """Open ``path`` read-only after checking it is a complete file of our ``kind``
    (None: whichever kind the file says it is).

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
        _check_layout(f, path, dataset_kind(f) if kind is None else kind)
    except Exception:
        f.close()
        raise
    return f


def _check_layout(f: h5py.File, path: Path, kind: str) -> None:
    if kind not in KINDS:
        raise ValueError(f"unknown dataset kind {kind!r}; expected one of {KINDS}")
    stored = f.attrs.get("dataset")
    if stored is not None and str(stored) != kind:
        raise _fail(path, f"is a {stored} dataset, expected a {kind} dataset")
    if kind == "strip":
        _check_strip_layout(f, path)
        return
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
        try:
            depth = f["depth"][start:stop]
        except OSError as e:  # a corrupt compressed chunk: h5py says only "filter returned failure"
            problems.append(f"depth rows [{start}, {stop}) cannot be read ({e}): a corrupt chunk")
            continue
        if not np.all(np.isfinite(depth)):
            problems.append(f"depth rows [{start}, {stop}) contain NaN or inf")
        elif far is not None and (depth.min() < near * 0.999 or depth.max() > far * 1.001):
            problems.append(f"depth rows [{start}, {stop}) outside [near, far] = [{near}, {far}]")
    config = yaml.safe_load(str(f.attrs["config"])) or {}
    try:
        com, fell = f["com_trajectory"][:], f["fell"][:]
        gp, gv = f["grasp_position"][:], f["grasp_vertex"][:]
        problems += check_params(f, "hanging", config)
    except OSError as e:
        return [f"{path}: {p}" for p in [*problems, f"a field cannot be read ({e}): a corrupt chunk (its checksum fails)"]]
    checks = (config.get("dataset") or {}).get("checks") or {}
    if not np.all(np.isfinite(com)):
        problems.append("com_trajectory contains NaN or inf")
    elif checks:
        # the scene's bounds: the physics checks redraw any example whose cloth leaves them
        reach, floor = float(checks.get("max_coordinate", np.inf)), -float(checks.get("floor_tolerance", np.inf))
        bad = np.flatnonzero((np.abs(com) > reach).any(axis=(1, 2)) | (com[..., 2] < floor).any(axis=1))
        if len(bad):
            i = int(bad[0])
            far_point = com[i][np.abs(com[i]).max(axis=1).argmax()]
            problems.append(f"com_trajectory leaves the scene (|x|, |y|, |z| <= {reach} m, z >= {floor} m) in {len(bad)} examples "
                            f"(row {i}: {np.round(far_point, 3).tolist()} m): a corrupt field")  # fmt: skip
    if not set(np.unique(fell)) <= {0, 1}:
        problems.append("fell holds values other than 0 and 1")
    expected = (com[:, -1, 2] < t_floor).astype(np.uint8)
    bad = np.flatnonzero(expected != fell)
    if len(bad):
        problems.append(f"fell disagrees with com_trajectory[:, -1, 2] < t_floor at rows {bad[:10].tolist()}")
    known = gv >= 0  # -1: unknown (imported public data), position NaN
    if not np.all(np.isfinite(gp[known])):
        problems.append("grasp_position contains NaN where grasp_vertex is known")
    return [f"{path}: {p}" for p in problems]


#: Where each stored parameter's distribution (a bounded normal: mean, std, low, high) sits
#: in the file's ``config`` (under ``dataset``); a hanging name ``<group>_<key>`` not listed is
#: ``dataset.<group>.<key>``. Parameters derived from a draw (``place_x`` = ratio x length) or
#: discrete ones are checked for finiteness only.
PARAM_DISTS = {
    "strip": {
        **{f"strip_{k}": f"cloth.{k}" for k in ("length", "width", "mass", "stiffness", "bending", "damping", "friction", "young")},
        "table_friction": "table.friction",
        "place_y": "fold.place_y",
        **{f"path_{k}": f"fold.{k}" for k in ("height", "apex", "alpha", "beta", "height_ratio")},
        **{f"camera_{k}": f"camera.{k}" for k in ("distance", "elevation_deg", "azimuth_deg", "fov_deg")},
        **{f"light{i}_{k}": f"lights.{k}" for i in range(3) for k in ("distance", "elevation_deg", "azimuth_deg", "intensity")},
        **{f"camera_target_{a}": "camera.target_jitter" for a in "xyz"},
        "ambient": "lights.ambient",
        **{f"{o}_{c}{i}": f"{o}_texture.channel" for o in ("strip", "table") for c in "rgb" for i in (1, 2)},
    },
}
BINARY_PARAMS = ("sensor_enabled", "strip_checker", "table_checker", "table_hidden")


def param_bounds(config: dict, kind: str, name: str) -> tuple[float | None, float | None] | None:
    """(low, high) of parameter ``name``'s distribution in a file's ``config`` (the parsed
    YAML), or None where the config names none."""
    path = PARAM_DISTS.get(kind, {}).get(name)
    if path is None and kind == "hanging" and "_" in name:
        path = name.replace("_", ".", 1)
    node = config.get("dataset") or {}
    for part in path.split(".") if path else ("",):
        node = node.get(part) if isinstance(node, dict) else None
    if not isinstance(node, dict) or not {"low", "high"} <= set(node):
        return None
    return node["low"], node["high"]


def check_params(f: h5py.File, kind: str, config: dict) -> list[str]:
    """Each ``params/`` value finite and inside its distribution's bounds in ``config`` (the
    file's parsed YAML; a float32 rounding of slack, the draws being float64), the binary ones
    0 or 1. OSError where a field's checksum fails."""
    problems = []
    for name, ds in f.get("params", {}).items():
        v = ds[:]
        if not np.all(np.isfinite(v)):
            problems.append(f"params/{name} contains NaN or inf")
            continue
        if name in BINARY_PARAMS:
            if not np.all((v == 0) | (v == 1)):
                problems.append(f"params/{name} holds values other than 0 and 1")
            continue
        bounds = param_bounds(config, kind, name)
        if bounds is None or not len(v):
            continue
        low, high = bounds
        eps = 1e-6 * max([1.0, *(abs(float(b)) for b in bounds if b is not None)])
        bad = np.zeros(len(v), bool)
        if low is not None:
            bad |= v < float(low) - eps
        if high is not None:
            bad |= v > float(high) + eps
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            problems.append(f"params/{name}: {int(bad.sum())} values outside its distribution's bounds [{low}, {high}] "
                            f"(row {i}: {float(v[i]):.6g}): a corrupt field, or a file whose config does not describe it")  # fmt: skip
    return problems


def validate(f: h5py.File, path: str | Path = "<file>") -> list[str]:
    """The full check of one of our files of whichever kind it says it is (`validate_hanging`,
    `validate_strip`): the list of problems, empty when valid."""
    kind = dataset_kind(f)
    if kind == "strip":
        return validate_strip(f, path)
    return validate_hanging(f, path)


_VALID: dict[tuple[str, int, int], list[str]] = {}


def validated(path: str | Path) -> list[str]:
    """`validate` of the file at ``path``, remembered in this process per (path, size, mtime),
    so that the train / val / test readers of one file read its content once."""
    p = Path(path).resolve()
    st = p.stat()
    key = (str(p), st.st_size, st.st_mtime_ns)
    if key not in _VALID:
        with h5py.File(p, "r") as f:
            _VALID[key] = validate(f, path)
    return _VALID[key]


def _check_strip_layout(f: h5py.File, path: Path) -> None:
    missing = [a for a in REQUIRED_STRIP_ATTRS if a not in f.attrs]
    if missing:
        raise _fail(path, f"not a laundrylab strip file: missing attributes {missing}")
    version = int(f.attrs["schema_version"])
    if version != STRIP_SCHEMA_VERSION:
        raise _fail(path, f"schema_version {version}, expected {STRIP_SCHEMA_VERSION}")
    for name in STRIP_DATASETS:
        if name not in f:
            raise _fail(path, f"missing dataset {name!r}")
    n = f["rgb"].shape[0]
    rgb = f["rgb"]
    if rgb.ndim != 4 or rgb.shape[3] != 3 or rgb.dtype != np.uint8:
        raise _fail(path, f"rgb must be uint8 (N, H, W, 3), got {rgb.dtype} {rgb.shape}")
    expect = {
        "mask": (rgb.shape[1:3], np.uint8),
        "midline": ((241, 3), np.float32),
        "camera_pose": ((4, 4), np.float32),
        "camera_intrinsics": ((4,), np.float32),
    }
    for name, (shape, dtype) in expect.items():
        ds = f[name]
        if ds.shape[1:] != tuple(shape) or ds.dtype != dtype:
            raise _fail(path, f"{name} must be {np.dtype(dtype)} (N, {', '.join(map(str, shape))}), got {ds.dtype} {ds.shape}")
    for name in STRIP_DATASETS:
        if f[name].shape[0] != n:
            raise _fail(path, f"{name} has {f[name].shape[0]} rows, rgb has {n} (truncated?)")
    for group in ("params", "diagnostics"):
        for name, ds in f.get(group, {}).items():
            if ds.shape != (n,):
                raise _fail(path, f"{group}/{name} has shape {ds.shape}, expected ({n},)")
    if n and f["rgb"].id.get_storage_size() == 0:
        raise _fail(path, "rgb holds no data (truncated write?)")


def midline_on_mask(midline: np.ndarray, pose: np.ndarray, intrinsics: np.ndarray, mask: np.ndarray, dilate: int = 1) -> tuple[int, int]:
    """How many of a frame's midline points (241, 3) (strip frame, m) that project inside the
    image fall on strip pixels of ``mask`` (H, W) (grown by ``dilate`` px): (on, inside)."""
    fx, fy, cx, cy = (float(v) for v in intrinsics)
    cam = (midline - pose[:3, 3]) @ pose[:3, :3]
    z = cam[:, 2]
    front = z > 1e-6
    u = np.floor(fx * cam[front, 0] / z[front] + cx).astype(int)
    v = np.floor(fy * cam[front, 1] / z[front] + cy).astype(int)
    h, w = mask.shape
    ok = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    if dilate:
        k = 2 * dilate + 1
        import cv2

        mask = cv2.dilate(mask.astype(np.uint8), np.ones((k, k), np.uint8))
    return int(mask[v[ok], u[ok]].astype(bool).sum()), int(ok.sum())


def validate_strip(f: h5py.File, path: str | Path = "<file>", chunk: int = 251, min_on_mask: float = 0.9) -> list[str]:
    """Checks of a complete strip file: layout, then content: finite labels and cameras,
    rotations orthonormal, binary masks, whole trajectories with frames 0..F-1 and one path
    type each, and labels that project onto the strip's pixels (at least ``min_on_mask`` of
    the in-image midline points of every frame, 1 px tolerance). Points where the strip is seen
    edge-on (``diagnostics/edge_on_points``: drawn under a pixel thick, no pixel of the mask)
    leave the count of points that must land; files without that field count none."""
    try:
        _check_layout(f, Path(path), "strip")
    except ValueError as e:
        return [f"{path}: {e}" if not str(e).startswith(str(path)) else str(e)]
    problems: list[str] = []
    n = f["rgb"].shape[0]
    frames = int(f.attrs["frames_per_trajectory"])
    try:
        traj, frame, pt = f["trajectory"][:], f["frame"][:], f["path_type"][:]
        mid, poses, intr = f["midline"][:], f["camera_pose"][:], f["camera_intrinsics"][:]
        problems += check_params(f, "strip", yaml.safe_load(str(f.attrs["config"])) or {})
    except OSError as e:
        return [f"{path}: a field cannot be read ({e}): a corrupt chunk (its checksum fails)"]
    if n % frames:
        problems.append(f"{n} rows is not a whole number of {frames}-frame trajectories")
    else:
        t = traj.reshape(-1, frames)
        if not np.all(t == t[:, :1]) or len(np.unique(t[:, 0])) != len(t):
            problems.append("trajectory ids are not contiguous blocks of frames_per_trajectory rows")
        if not np.all(frame.reshape(-1, frames) == np.arange(frames)):
            problems.append(f"frame numbers are not 0..{frames - 1} within each trajectory")
        p = pt.reshape(-1, frames)
        if not np.all(p == p[:, :1]) or pt.max(initial=0) > 3:
            problems.append("path_type must be one value in 0..3 per trajectory")
    for name, a in (("midline", mid), ("camera_pose", poses), ("camera_intrinsics", intr)):
        if not np.all(np.isfinite(a)):
            problems.append(f"{name} contains NaN or inf")
    r = poses[:, :3, :3].astype(np.float64)
    if np.abs(r.transpose(0, 2, 1) @ r - np.eye(3)).max() > 1e-4:
        problems.append("camera_pose rotations are not orthonormal")
    edge_on = f["diagnostics/edge_on_points"][:] if "diagnostics/edge_on_points" in f else np.zeros(n)
    bad_frames = []
    for start in range(0, n, chunk):
        stop = min(n, start + chunk)
        try:
            masks = f["mask"][start:stop]
            f["rgb"][start:stop]  # read to check its chunks' checksums (and that they decompress)
        except OSError as e:
            problems.append(f"mask or rgb rows [{start}, {stop}) cannot be read ({e}): a corrupt chunk")
            continue
        if masks.max(initial=0) > 1:
            problems.append(f"mask rows [{start}, {stop}) hold values other than 0 and 1")
        for k in range(stop - start):
            on, inside = midline_on_mask(mid[start + k], poses[start + k], intr[start + k], masks[k])
            if inside and on < min_on_mask * (inside - edge_on[start + k]):
                bad_frames.append(start + k)
    if bad_frames:
        problems.append(f"midline does not project onto the strip mask in {len(bad_frames)} frames, e.g. rows {bad_frames[:10]}")
    return [f"{path}: {p}" for p in problems]
