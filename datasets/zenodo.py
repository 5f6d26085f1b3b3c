"""Import the public hanging dataset (Zenodo, doi 10.5281/zenodo.3932102) into our schema.

``python -m datasets.zenodo SRC_DIR OUT.h5 [--overwrite]``

The public layout holds, per example id i (ids need not be contiguous):
``img-{i}.exr0200.exr`` (float32 depth in channel R, 240 x 320; Blender may also write G, B,
A), ``img-{i}.png`` (a preview, ignored) and ``img-{i}.csv`` (51 lines ``x y z``, metres, world
frame). Examples are written in increasing id order; the id is kept in ``source_id``.

What the public data does not have is marked, never invented: ``grasp_vertex`` = -1,
``grasp_position`` = NaN, ``seed`` = -1, no ``params/``. Depth values beyond the far clip
(Blender writes 1e10 for the background) are set to the far clip, as in our files.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import h5py
import numpy as np
import yaml

from datasets.schema import HANGING_SCHEMA_VERSION, Field, create_datasets, validate_hanging, write_attrs
from pipelines.geometry import Intrinsics, pose_from_blender

CAMERA = Intrinsics(288.6, 288.6, 160.0, 120.0, 320, 240)
CAMERA_POSITION = (0.864, 1.036, 0.873)
CAMERA_EULER_XYZ = (1.793, 0.005, 2.331)
NEAR, FAR = 0.1, 100.0
T_FLOOR = 0.81
FPS = 24.0
NUM_SAMPLES = 51
_EXR = re.compile(r"^img-(\d+)\.exr0200\.exr$")


def _read_depth(path: Path) -> np.ndarray:
    import OpenEXR

    try:
        with OpenEXR.File(str(path), separate_channels=True) as f:
            channels = {name: ch.pixels for name, ch in f.channels().items()}
    except Exception as e:  # OpenEXR raises plain exceptions for foreign or truncated files
        raise ValueError(f"{path}: not a readable EXR image ({e})") from None
    names = [n for n in channels if n == "R" or n.endswith(".R")]
    if not names:
        raise ValueError(f"{path}: no R channel (channels: {sorted(channels)}); expected depth in R")
    depth = np.asarray(channels[names[0]], np.float32)
    if depth.shape != (CAMERA.height, CAMERA.width):
        raise ValueError(f"{path}: depth shape {depth.shape}, expected ({CAMERA.height}, {CAMERA.width})")
    if np.isnan(depth).any():
        raise ValueError(f"{path}: depth contains NaN")
    low = ~(depth >= NEAR)  # -inf, 0, negatives: no camera sees them; a corrupt EXR holds them
    if low.any():
        raise ValueError(f"{path}: depth below the near clip {NEAR} m at {int(low.sum())} pixels (min {float(depth.min()):.3g}): "
                         "a corrupt or foreign EXR")  # fmt: skip
    return np.minimum(depth, FAR)


def _read_trajectory(path: Path) -> np.ndarray:
    try:
        rows = [line.split() for line in path.read_text().splitlines() if line.strip()]
        traj = np.array(rows, dtype=np.float64)
    except OSError as e:  # a folder or an unreadable file under the CSV's name
        raise ValueError(f"{path}: not a readable trajectory file ({e.strerror or e})") from None
    except (ValueError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: expected {NUM_SAMPLES} lines 'x y z' of numbers ({e})") from None
    if traj.shape != (NUM_SAMPLES, 3):
        raise ValueError(f"{path}: expected {NUM_SAMPLES} lines 'x y z', got shape {traj.shape}")
    if not np.all(np.isfinite(traj)):
        raise ValueError(f"{path}: trajectory contains NaN or inf")
    return traj.astype(np.float32)


def scan(src: str | Path) -> list[int]:
    """Sorted ids of the examples in ``src``; ValueError if one lacks its CSV or none exist."""
    src = Path(src)
    if not src.is_dir():
        raise FileNotFoundError(f"{src}: not a directory")
    ids = sorted(int(m.group(1)) for p in src.iterdir() if (m := _EXR.match(p.name)))
    huge = [i for i in ids if i > np.iinfo(np.int64).max]
    if huge:
        raise ValueError(f"{src}: example ids must fit int64 (source_id), got {huge[:3]}")
    if not ids:
        raise ValueError(f"{src}: no img-{{i}}.exr0200.exr files; is this the public hanging dataset?")
    lonely = [i for i in ids if not (src / f"img-{i}.csv").exists()]
    if lonely:
        raise ValueError(f"{src}: img-{{i}}.csv missing for ids {lonely[:10]}")
    return ids


def import_dataset(src: str | Path, out: str | Path, overwrite: bool = False, progress: bool = True) -> Path:
    """Write ``out`` (our hanging schema, version 1) from the public layout in ``src``.
    An existing ``out`` is refused unless ``overwrite``."""
    from tqdm import tqdm

    src, out = Path(src), Path(out)
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out} exists; pass --overwrite to replace it")
    if out.suffix != ".h5":
        raise ValueError(f"output must be an .h5 file, got {out}")
    ids = scan(src)
    fields = [
        Field("depth", (CAMERA.height, CAMERA.width), "float32", compress=True),
        Field("com_trajectory", (NUM_SAMPLES, 3), "float32"),
        Field("fell", (), "uint8"),
        Field("grasp_vertex", (), "int32"),
        Field("grasp_position", (3,), "float32"),
        Field("seed", (), "int64"),
        Field("source_id", (), "int64"),
    ]
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + f".{os.getpid()}.tmp")
    try:
        with h5py.File(tmp, "w") as f:
            create_datasets(f, fields, len(ids))
            for row, i in enumerate(tqdm(ids, unit="ex", desc="import", disable=not progress)):
                f["depth"][row] = _read_depth(src / f"img-{i}.exr0200.exr")
                traj = _read_trajectory(src / f"img-{i}.csv")
                f["com_trajectory"][row] = traj
                f["fell"][row] = np.uint8(traj[-1, 2] < T_FLOOR)
            f["grasp_vertex"][:] = -1
            f["grasp_position"][:] = np.nan
            f["seed"][:] = -1
            f["source_id"][:] = np.asarray(ids, np.int64)
            config = {
                "source": "zenodo:10.5281/zenodo.3932102",
                "source_dir": str(src.resolve()),
                "num_examples": len(ids),
                "dataset": {"camera": {"near": NEAR, "far": FAR}},
            }
            write_attrs(
                f,
                {
                    "schema_version": HANGING_SCHEMA_VERSION,
                    "dataset": "hanging",
                    "camera_intrinsics": CAMERA.as_array(),
                    "camera_pose": pose_from_blender(CAMERA_POSITION, CAMERA_EULER_XYZ),
                    "t_floor": T_FLOOR,
                    "fps": FPS,
                    "config": yaml.safe_dump(config, sort_keys=True),
                    "generator": "laundrylab datasets.zenodo importer",
                },
            )
        with h5py.File(tmp, "r") as f:
            problems = validate_hanging(f, out)
        if problems:
            raise ValueError("the imported file fails validation:\n  " + "\n  ".join(problems))
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return out


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if {"-h", "--help"} & set(args):
        print(__doc__)
        return 0
    overwrite = "--overwrite" in args
    args = [a for a in args if a != "--overwrite"]
    if len(args) != 2:
        print("usage: python -m datasets.zenodo SRC_DIR OUT.h5 [--overwrite]", file=sys.stderr)
        return 2
    try:
        out = import_dataset(args[0], args[1], overwrite=overwrite)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    from datasets.splits import make_split

    make_split(out)
    with h5py.File(out, "r") as f:
        fell = f["fell"][:]
    print(f"imported {len(fell)} examples into {out} ({int((fell == 0).sum())} hanged, {int(fell.sum())} fell)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
