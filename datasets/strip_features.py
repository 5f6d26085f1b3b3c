"""A cache of FoldNet's frozen convolutions' output over a strip file, written once.

Training FoldNet with its first k conv blocks frozen (``model.frozen_blocks=k``) repeats the same
forward pass through those blocks for every frame in every epoch: at 224 px blocks 1-4 are 91%
of the conv stack's multiply-adds. This module runs them once and stores their output, row for
row with the strip file, so training runs only block k+1.. and the dense layers
(``data.features=PATH``):

    python -m datasets.strip_features data/strip.h5 --blocks 4            # HED's VGG-16, 224 px
    python -m datasets.strip_features data/strip.h5 --blocks 4 --out F.h5 --precision fp32
    python -m datasets.strip_features data/strip.h5 --blocks 4 5          # both caches, one forward pass

File: ``features`` (N, C, h, w) float16 (N = the strip file's rows; C, h, w = block k's
output at ``input_size``: 512 x 14 x 14 for block 4 at 224 px), attributes naming what made it
(`CACHE_ATTRS`: the strip file's fingerprint and row count, the blocks, input size, input
convention, the initialisation's provenance, the autocast precision, the batch, the code's
generator string). A run writes ``<out>.parts/part-NNNNN.h5`` (`PART_ROWS` rows each, each
written to a temporary name and renamed when whole), then joins them into ``<out>`` (again via a
temporary name) and removes the parts: killed at any moment, a rerun of the same command keeps
the whole parts and continues. Rows are computed in batches of ``batch`` from each part's first
row, so the same command on the same machine and thread count gives the same bytes.

Reading: `StripFeatures` (one row's features as a float16 tensor); `check_cache` refuses a cache
made for another file, other blocks, another input size or other weights.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from pathlib import Path

import h5py
import numpy as np

#: rows per part file (4 trajectories of 251 frames)
PART_ROWS = 1004
#: the attributes that say what a cache holds (all checked by `check_cache` except generator and batch)
CACHE_ATTRS = ("source", "source_fingerprint", "source_rows", "blocks", "input_size", "convention", "init_info", "weights_sha256",
               "precision", "batch", "generator")  # fmt: skip
PRECISIONS = ("bf16", "fp32")


def default_out(data: str | Path, blocks: int, input_size: int, init: str) -> Path:
    """``<data>.<init>-block<k>-<size>px.features.h5`` beside the strip file."""
    data = Path(data)
    return data.with_name(f"{data.name}.{init}-block{blocks}-{input_size}px.features.h5")


def _net(pretrained: str | None, input_size: int, seed: int):
    import torch

    from models.foldnet import FoldNet

    torch.manual_seed(seed)  # a Kaiming init's weights (the cache records their hash either way)
    return FoldNet(pretrained=pretrained, input_size=input_size).eval()


def prefix_sha256(net, blocks: int) -> str:
    """sha256 of the weights of ``net``'s first ``blocks`` conv blocks (float32 bytes, in
    ``state_dict`` order): which weights made a cache, whatever their source."""
    import hashlib

    h = hashlib.sha256()
    for k, v in net.features[: net.block_end(blocks)].state_dict().items():
        h.update(k.encode())
        h.update(v.detach().float().contiguous().numpy().tobytes())
    return h.hexdigest()


def expected_attrs(data: str | Path, net, blocks: int, precision: str) -> dict:
    """The attributes a cache of ``data`` through ``net``'s first ``blocks`` blocks must carry."""
    from datasets.schema import open_checked
    from datasets.splits import fingerprint

    with open_checked(data, kind="strip") as f:
        fp, n = fingerprint(f), int(f["rgb"].shape[0])
    return {"source": Path(data).name, "source_fingerprint": fp, "source_rows": n, "blocks": int(blocks), "input_size": int(net.input_size),
            "convention": net.convention, "init_info": json.dumps(net.init_info, sort_keys=True),
            "weights_sha256": prefix_sha256(net, blocks), "precision": precision}  # fmt: skip


def check_cache(path: str | Path, want: dict) -> None:
    """ValueError unless the cache at ``path`` is complete and was made as ``want`` says
    (`expected_attrs`; FileNotFoundError naming the command when it is missing)."""
    path = Path(path)
    if not path.is_file():
        cmd = f"python -m datasets.strip_features {want.get('source', 'DATA.h5')} --blocks {want.get('blocks')}"
        raise FileNotFoundError(f"data.features={path}: no such feature cache; make it with `{cmd}`")
    try:
        with h5py.File(path, "r") as f:
            got = {k: f.attrs.get(k) for k in want}
            shape = f["features"].shape if "features" in f else None
    except OSError as e:
        raise ValueError(f"{path}: not a readable feature cache (HDF5): {e}") from None
    for k, v in want.items():
        if k == "precision":
            continue  # either precision serves; the run records which
        g = got[k].item() if isinstance(got[k], np.generic) else got[k]
        if g != v:
            raise ValueError(f"{path}: feature cache made with {k}={g!r}, this run needs {k}={v!r} (remake it)")
    if shape is None or shape[0] != want["source_rows"]:
        raise ValueError(f"{path}: features has shape {shape}, expected {want['source_rows']} rows")


def _compute(data: Path, net, blocks: tuple[int, ...], rows: range, batch: int, precision: str) -> dict[int, np.ndarray]:
    """Each of ``blocks``' outputs over ``rows``, from one forward pass (float16): the same values
    as a pass that stops at that block."""
    import torch

    from models.foldnet import preprocess

    stops = {k: net.block_end(k) for k in blocks}
    out = {k: np.empty((len(rows), *net.block_shape(k)), np.float16) for k in blocks}
    ctx = torch.autocast("cpu", dtype=torch.bfloat16) if precision == "bf16" else contextlib.nullcontext()
    with h5py.File(data, "r") as f, torch.no_grad(), ctx:
        for a in range(0, len(rows), batch):
            b = min(len(rows), a + batch)
            rgb = torch.from_numpy(f["rgb"][rows.start + a : rows.start + b])
            y = preprocess(rgb, net.input_size, net.convention).contiguous(memory_format=torch.channels_last)
            at = 0
            for k in sorted(blocks):
                y = net.features[at : stops[k]](y)
                at = stops[k]
                yk = y.float()
                if not torch.isfinite(yk).all() or float(yk.abs().max()) > 65000:
                    raise ValueError(f"block {k} outputs of rows [{rows.start + a}, {rows.start + b}) do not fit float16")
                out[k][a:b] = yk.numpy().astype(np.float16)
    return out


def write_cache(data: str | Path, blocks: int | tuple[int, ...] | list[int], out: str | Path | None = None,
                pretrained: str | None = "hed", input_size: int = 224, precision: str = "bf16", batch: int = 16, seed: int = 0,
                log=print) -> Path | list[Path]:  # fmt: skip
    """Write (or finish) the cache of ``data`` through the first ``blocks`` conv blocks of a
    `FoldNet` initialised by ``pretrained`` (None: Kaiming after ``torch.manual_seed(seed)``,
    as train.py seeds); returns its path (see the module docstring). ``blocks`` may list several
    blocks: one cache each (at `default_out`; ``out`` must then be None), all from one forward
    pass, each the same bytes as its own run; returns their paths."""
    from datasets.provenance import generator_string

    data = Path(data)
    many = not isinstance(blocks, int)
    wanted = tuple(blocks) if many else (blocks,)
    if not wanted or len(set(wanted)) != len(wanted) or not all(isinstance(k, int) and 1 <= k <= 5 for k in wanted):
        raise ValueError(f"blocks must be an integer in 1..5 or distinct ones, got {blocks!r}")
    if many and out is not None:
        raise ValueError(f"out names one cache; with several blocks {list(wanted)} each goes to its default name (give out=None)")
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    if not isinstance(batch, int) or batch < 1:
        raise ValueError(f"batch must be an integer >= 1, got {batch!r}")
    net = _net(pretrained, input_size, seed)
    gen = generator_string()
    jobs = {}  # block -> (out, parts folder, attrs)
    paths, n = [], 0
    for k in wanted:
        want = expected_attrs(data, net, k, precision)
        path = Path(out) if out is not None else default_out(data, k, input_size, pretrained or "kaiming")
        paths.append(path)
        n = want["source_rows"]
        if path.exists():
            check_cache(path, want)
            log(f"{path}: already complete")
            continue
        attrs = {**want, "batch": batch, "generator": gen}
        parts = path.with_name(path.name + ".parts")
        parts.mkdir(parents=True, exist_ok=True)
        manifest = parts / "manifest.json"
        fixed = {a: v for a, v in attrs.items() if a != "generator"}
        if manifest.exists() and json.loads(manifest.read_text()) != fixed:
            raise ValueError(f"{parts}: parts of another cache (its manifest.json differs from this command's); remove the folder")
        manifest.write_text(json.dumps(fixed, sort_keys=True))
        jobs[k] = (path, parts, attrs)
    starts = range(0, n, PART_ROWS)
    for i, start in enumerate(starts):
        todo = tuple(k for k, (_, parts, _) in jobs.items() if not (parts / f"part-{i:05d}.h5").exists())
        if not todo:
            continue
        rows = range(start, min(n, start + PART_ROWS))
        feats = _compute(data, net, todo, rows, batch, precision)
        for k in todo:
            part = jobs[k][1] / f"part-{i:05d}.h5"
            tmp = part.with_name(part.name + f".{os.getpid()}.tmp")
            with h5py.File(tmp, "w") as f:
                f.create_dataset("features", data=feats[k])
            os.replace(tmp, part)
        log(f"features rows [{rows.start}, {rows.stop}) of {n} -> part-{i:05d}.h5 of block(s) {', '.join(map(str, todo))}")
    for k, (path, parts, attrs) in jobs.items():
        shape = net.block_shape(k)
        tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
        with h5py.File(tmp, "w") as f:
            ds = f.create_dataset("features", shape=(n, *shape), dtype=np.float16, chunks=(1, *shape))
            for i, start in enumerate(starts):
                with h5py.File(parts / f"part-{i:05d}.h5", "r") as p:
                    ds[start : start + p["features"].shape[0]] = p["features"][:]
            for a, v in attrs.items():
                f.attrs[a] = v
        os.replace(tmp, path)
        for p in parts.iterdir():
            p.unlink()
        parts.rmdir()
        log(f"{path}: {n} rows of block {k} outputs {shape} float16 ({precision} autocast)")
    return paths if many else paths[0]


class StripFeatures:
    """Row-wise reader of a cache: ``cache[row]`` -> float16 tensor (C, h, w). Opens the file
    lazily per process (DataLoader workers)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._file: h5py.File | None = None
        self._pid = -1

    def __getitem__(self, row: int):
        import torch

        if self._file is None or self._pid != os.getpid():
            self._file = h5py.File(self.path, "r")
            self._pid = os.getpid()
        return torch.from_numpy(self._file["features"][row])

    def __getstate__(self) -> dict:
        return {"path": self.path, "_file": None, "_pid": -1}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m datasets.strip_features", description=__doc__.split("\n\n")[0])
    ap.add_argument("data", help="the strip HDF5 file")
    ap.add_argument("--blocks", type=int, nargs="+", required=True,
                    help="conv blocks to run and cache (1..5); several (--blocks 4 5): one cache each, from one forward pass")
    ap.add_argument("--out", default=None, help="the cache file (default: beside the data, named by init, blocks and size)")
    ap.add_argument("--pretrained", default="hed", help="FoldNet's conv init: hed (default) | none | a VGG-16 state_dict path")
    ap.add_argument("--input-size", type=int, default=224)
    ap.add_argument("--precision", default="bf16", choices=PRECISIONS)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0, help="the seed of a Kaiming init (--pretrained none)")
    a = ap.parse_args(argv)
    try:
        blocks = a.blocks[0] if len(a.blocks) == 1 else a.blocks
        write_cache(a.data, blocks, a.out, None if a.pretrained == "none" else a.pretrained, a.input_size, a.precision, a.batch, a.seed)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
