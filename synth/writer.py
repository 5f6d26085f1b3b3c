"""The sharded, resumable, deterministic dataset writer shared by every scene.

Layout while a run is in progress (``out = data/hanging.h5``)::

    data/hanging.h5.parts/manifest.json     the content config and its hash
    data/hanging.h5.parts/shard-00003.h5    committed shards (written to .tmp, fsynced, renamed)
    data/hanging.h5.logs/shard-00003.log    one log per committed shard, and run.log

Guarantees:

- Example i is made from its own seed (run seed, i, attempt), so the bytes do not depend on
  the worker count or on which job made it. Physics failures are redrawn with the next
  attempt's seed, deterministically, and counted.
- A shard is either committed whole or absent: a run killed at any moment and rerun with the
  same command renders only the missing shards and ends byte-identical.
- The merge writes ``out`` to a temporary file, validates it, and renames it into place; the
  parts are removed only after that. An existing ``out`` or ``.parts`` written with another
  configuration is refused unless ``overwrite=true``.
"""

from __future__ import annotations

import hashlib
import json
import logging
import multiprocessing as mp
import os
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import h5py
import numpy as np
from omegaconf import DictConfig, OmegaConf

from datasets.provenance import generator_string
from datasets.schema import Field, create_datasets, write_attrs
from synth.randomization import example_seed
from synth.world import PhysicsFailure

log = logging.getLogger("synth")


@dataclass
class Item:
    """What a scene returns for one example: arrays keyed by field name (leading axis = rows),
    a one-line description for the shard log, and non-deterministic timings (never stored)."""

    arrays: dict[str, np.ndarray]
    note: str = ""
    cpu_seconds: dict[str, float] = field(default_factory=dict)


class Scene(Protocol):
    """A synthesis scene as the writer sees it. Class attributes: ``count_key`` (the config
    key that counts items: ``num_examples``, ``num_trajectories``), ``default_shard_size``
    (items per shard when ``shard_size`` is null) and ``rows_per_item`` (rows of the file
    one item fills)."""

    name: str
    count_key: str
    default_shard_size: int
    rows_per_item: int
    isolate: bool  # True: one fresh process per item (PyBullet state leaks between runs)
    notes: list[str]  # optional: lines for the run log (e.g. where backgrounds come from)

    def fields(self) -> list[Field]: ...
    def make(self, index: int, seed: int, attempt: int) -> Item: ...
    def file_attrs(self) -> dict[str, Any]: ...
    def validate(self, f: h5py.File, path: str) -> list[str]: ...
    def summary(self, f: h5py.File) -> dict[str, Any]: ...
    def finalize(self, path: Path) -> None: ...


SceneFactory = Callable[[DictConfig, bool], Scene]


COUNT_KEYS = ("num_examples", "num_trajectories")
ITEM_NAMES = {"num_examples": "example", "num_trajectories": "trajectory"}


def content_config(cfg: DictConfig, factory: SceneFactory) -> DictConfig:
    """The part of the config that determines the bytes: execution keys removed, the count
    key of the other scenes removed, ``shard_size`` resolved to the scene's default, and the
    top-level ``backgrounds_dir`` removed (a scene that uses it holds it in ``dataset``)."""
    from synth.config import EXECUTION_KEYS

    c = OmegaConf.to_container(cfg, resolve=True, enum_to_str=True)
    for key in (*EXECUTION_KEYS, "backgrounds_dir", *(k for k in COUNT_KEYS if k != factory.count_key)):
        c.pop(key, None)
    if c.get("shard_size") is None:
        c["shard_size"] = int(factory.default_shard_size)
    return OmegaConf.create(c)


def config_hash(content: DictConfig) -> str:
    return hashlib.sha256(OmegaConf.to_yaml(content, sort_keys=True).encode()).hexdigest()[:16]


# ---------------------------------------------------------------------------------------
# One item with redraws (runs in worker processes)

_SCENE: Scene | None = None


def _init_worker(factory: SceneFactory, dataset_yaml: str, randomize: bool) -> None:
    global _SCENE
    _SCENE = factory(OmegaConf.create(dataset_yaml), randomize)


def make_item(scene: Scene, index: int, seed: int, max_attempts: int) -> tuple[Item, list[str]]:
    """Item ``index``, redrawn after each physics failure; returns it and the failure reasons."""
    reasons: list[str] = []
    for attempt in range(max_attempts):
        try:
            item = scene.make(index, example_seed(seed, index, attempt), attempt)
            return item, reasons
        except PhysicsFailure as e:
            reasons.append(e.reason)
    what = ITEM_NAMES.get(getattr(scene, "count_key", ""), "item")
    raise RuntimeError(f"{what} {index}: physics failed {max_attempts} times in a row ({reasons}); check the scene parameters")


def _work(args: tuple[int, int, int]) -> tuple[int, Item, list[str]]:
    index, seed, max_attempts = args
    assert _SCENE is not None
    item, reasons = make_item(_SCENE, index, seed, max_attempts)
    return index, item, reasons


# ---------------------------------------------------------------------------------------
# Files


def _fsync_replace(tmp: Path, final: Path) -> None:
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, final)
    dfd = os.open(final.parent, os.O_RDONLY)
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)


def _write_text_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    _fsync_replace(tmp, path)


@dataclass
class Paths:
    out: Path

    @property
    def parts(self) -> Path:
        return self.out.with_name(self.out.name + ".parts")

    @property
    def logs(self) -> Path:
        return self.out.with_name(self.out.name + ".logs")

    @property
    def manifest(self) -> Path:
        return self.parts / "manifest.json"

    def shard(self, k: int) -> Path:
        return self.parts / f"shard-{k:05d}.h5"

    def shard_log(self, k: int) -> Path:
        return self.logs / f"shard-{k:05d}.log"


def _stored_hash(path: Path) -> str | None:
    try:
        with h5py.File(path, "r") as f:
            return str(f.attrs.get("config_hash", "")) or None
    except OSError:
        return None


#: The shards' storage layout (chunking and filters). The merge copies compressed chunks as
#: stored, so a shard of another layout (2: every field checksummed) is rendered again.
SHARD_LAYOUT = 2


def _shard_ok(path: Path, chash: str, start: int, stop: int) -> bool:
    try:
        with h5py.File(path, "r") as f:
            return (
                f.attrs.get("config_hash") == chash
                and int(f.attrs.get("layout", 1)) == SHARD_LAYOUT
                and int(f.attrs.get("start", -1)) == start
                and int(f.attrs.get("stop", -1)) == stop
                and bool(f.attrs.get("complete", False))
            )
    except OSError:
        return False


class _ShardWriter:
    """Writes one shard's items as they arrive (memory: one item), then commits it
    atomically with `commit`; `abort` removes the partial file."""

    def __init__(self, path: Path, fields: list[Field], rows: int):
        self.path, self.fields = path, fields
        self.tmp = path.with_name(path.name + ".tmp")
        self.f = h5py.File(self.tmp, "w")
        create_datasets(self.f, fields, rows)
        self.row = 0
        self.redraws: list = []

    def add(self, index: int, item: Item, reasons: list[str]) -> None:
        k = len(next(iter(item.arrays.values())))
        for fd in self.fields:
            self.f[fd.name][self.row : self.row + k] = item.arrays[fd.name]
        self.row += k
        if reasons:
            self.redraws.append([index, reasons])

    def commit(self, start: int, stop: int, chash: str) -> None:
        write_attrs(self.f, {"config_hash": chash, "start": start, "stop": stop, "redraws": json.dumps(self.redraws), "complete": True,
                              "layout": SHARD_LAYOUT})
        self.f.close()
        _fsync_replace(self.tmp, self.path)

    def abort(self) -> None:
        if self.f.id.valid:
            self.f.close()
        self.tmp.unlink(missing_ok=True)


# ---------------------------------------------------------------------------------------
# The run


def run(cfg: DictConfig, factory: SceneFactory) -> Path | None:
    """Render (the missing shards of) the dataset described by ``cfg`` and merge it.

    Returns the path of the merged file, or None when this job only rendered shards
    (multirun job, or ``merge=false``).
    """
    from synth.config import Preset

    paths = Paths(Path(cfg.out))
    content = content_config(cfg, factory)
    chash = config_hash(content)
    cfg_yaml = OmegaConf.to_yaml(content, sort_keys=True)
    randomize = Preset(cfg.preset) is Preset.randomized
    n = int(content[factory.count_key])
    size = int(content.shard_size)
    num_shards = (n + size - 1) // size

    if paths.out.exists():
        existing = _stored_hash(paths.out)
        if existing == chash and not cfg.overwrite:
            log.info("%s is complete for this configuration; nothing to do", paths.out)
            _print_summary(paths.out)
            return paths.out
        if not cfg.overwrite:
            what = "another configuration" if existing else "something that is not a laundrylab dataset"
            raise FileExistsError(f"{paths.out} exists and was written with {what}; pass overwrite=true to replace it")
    if cfg.overwrite:  # single runs only (synth.config.check)
        for p in (paths.out, paths.parts, paths.logs):
            if p.is_dir():
                shutil.rmtree(p)
            elif p.exists():
                p.unlink()
    paths.parts.mkdir(parents=True, exist_ok=True)
    paths.logs.mkdir(parents=True, exist_ok=True)
    if paths.manifest.exists():
        old = json.loads(paths.manifest.read_text())
        if old.get("config_hash") != chash:
            raise FileExistsError(
                f"{paths.parts} holds shards of another configuration (hash {old.get('config_hash')}, this is {chash}); "
                "rerun that command to finish it, or pass overwrite=true"
            )
    else:
        manifest = {"config_hash": chash, "num_shards": num_shards, "shard_size": size, "num_examples": n, "config": cfg_yaml}
        _write_text_atomic(paths.manifest, json.dumps(manifest, indent=1, sort_keys=True))

    scene = factory(content.dataset, randomize)
    mine = [k for k in range(num_shards) if cfg.job == -1 or k % cfg.num_jobs == cfg.job]
    bounds = {k: (k * size, min(n, (k + 1) * size)) for k in mine}
    for k in mine:  # only this job's: other multirun jobs may be writing theirs right now
        paths.shard(k).with_name(paths.shard(k).name + ".tmp").unlink(missing_ok=True)
    todo = [k for k in mine if not _shard_ok(paths.shard(k), chash, *bounds[k])]
    done_items = sum(bounds[k][1] - bounds[k][0] for k in mine if k not in todo)
    total_items = sum(bounds[k][1] - bounds[k][0] for k in mine)
    run_log = _run_logger(paths)
    run_log.info(
        "start %s: %d examples in %d shards, %d of this job's shards already committed, workers=%d, config %s",
        paths.out,
        n,
        num_shards,
        len(mine) - len(todo),
        cfg.workers,
        chash,
    )
    for note in getattr(scene, "notes", []):
        run_log.info(note)
    if todo:
        _render(cfg, scene, factory, OmegaConf.to_yaml(content.dataset), randomize, todo, bounds, paths, chash, done_items, total_items)
    if cfg.job != -1 or not cfg.merge:
        run_log.info("job %d done (%d shards); merge with: python -m synth.merge %s", cfg.job, len(mine), paths.out)
        return None
    return merge(paths.out)


def _render(cfg, scene, factory, dataset_yaml, randomize, todo, bounds, paths, chash, done_items, total_items) -> None:
    from tqdm import tqdm

    max_attempts = int(cfg.dataset.checks.max_attempts)
    tasks = [(i, int(cfg.seed), max_attempts) for k in todo for i in range(*bounds[k])]
    fields = scene.fields()
    bar = tqdm(
        total=total_items,
        initial=done_items,
        unit="ex",
        desc=f"synth {scene.name}",
        disable=not cfg.progress,
        dynamic_ncols=True,
        smoothing=0.1,
    )
    pool = None
    if cfg.workers > 1 or scene.isolate:
        if mp.get_start_method(allow_none=True) not in (None, "fork", "spawn", "forkserver"):
            # a job of Hydra's joblib launcher runs in a loky worker, which makes "loky" the default
            # start method; a forkserver child cannot set that up ("cannot find context for 'loky'")
            # and the pool would respawn crashing workers for ever
            mp.set_start_method("forkserver", force=True)
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["synth.writer", type(scene).__module__])
        pool = ctx.Pool(
            int(cfg.workers),
            initializer=_init_worker,
            initargs=(factory, dataset_yaml, randomize),
            maxtasksperchild=1 if scene.isolate else None,
        )
        results = pool.imap(_work, tasks, chunksize=1)
    else:
        _init_worker(factory, dataset_yaml, randomize)
        results = map(_work, tasks)
    try:
        it = iter(results)
        for k in todo:
            start, stop = bounds[k]
            lines, t0 = [], time.perf_counter()
            shard = _ShardWriter(paths.shard(k), fields, (stop - start) * scene.rows_per_item)
            try:
                for _ in range(start, stop):
                    index, item, reasons = next(it)
                    shard.add(index, item, reasons)
                    cpu = ", ".join(f"{key} {v:.3f}" for key, v in item.cpu_seconds.items())
                    redo = f" redrawn after {reasons}" if reasons else ""
                    lines.append(f"{ITEM_NAMES[scene.count_key]} {index}: {item.note}{redo} cpu s: {cpu}")
                    bar.update(1)
                shard.commit(start, stop, chash)
            except BaseException:
                shard.abort()
                raise
            lines.append(f"shard {k} [{start}, {stop}) committed in {time.perf_counter() - t0:.1f}s wall")
            _write_text_atomic(paths.shard_log(k), "\n".join(lines) + "\n")
    finally:
        bar.close()
        if pool is not None:
            pool.terminate()
            pool.join()


def _copy_rows(src: h5py.Dataset, dst: h5py.Dataset, row: int, chunked_per_row: bool) -> None:
    """Copy ``src`` into ``dst`` from ``row`` on. One-row chunks are copied as their stored
    (compressed) bytes: both files use the same filters, so the result is the same as a
    decompress-recompress, without the cost."""
    if not chunked_per_row:
        dst[row : row + len(src)] = src[:]
        return
    zeros = (0,) * (src.ndim - 1)
    for i in range(len(src)):
        mask, data = src.id.read_direct_chunk((i, *zeros))
        dst.id.write_direct_chunk((row + i, *zeros), data, mask)


def _run_logger(paths: Paths) -> logging.Logger:
    lg = logging.getLogger(f"synth.run.{paths.out}")
    if not lg.handlers:
        h = logging.FileHandler(paths.logs / "run.log")
        h.setFormatter(logging.Formatter("%(asctime)s %(message)s"))
        lg.addHandler(h)
        lg.addHandler(logging.StreamHandler(sys.stderr))
        lg.setLevel(logging.INFO)
        lg.propagate = False
    return lg


def merge(out: str | Path) -> Path:
    """Merge the committed shards of ``out`` into ``out`` (validated), then remove the parts."""
    from synth import scenes

    paths = Paths(Path(out))
    if not paths.manifest.exists():
        if paths.out.exists():
            _check_merged(paths.out)
            return paths.out
        raise FileNotFoundError(f"{paths.manifest}: no shards to merge for {paths.out}")
    manifest = json.loads(paths.manifest.read_text())
    chash, size, n = manifest["config_hash"], manifest["shard_size"], manifest["num_examples"]
    content = OmegaConf.create(manifest["config"])
    missing = [k for k in range(manifest["num_shards"]) if not _shard_ok(paths.shard(k), chash, k * size, min(n, (k + 1) * size))]
    if missing:
        raise RuntimeError(
            f"{paths.parts}: shards {missing[:20]} are not committed yet; render them first (same command, or the missing multirun jobs)"
        )
    from synth.config import Preset

    scene = scenes.factory(content.dataset.name)(content.dataset, Preset(content.preset) is Preset.randomized)
    fields = scene.fields()
    rows = n * scene.rows_per_item
    log.info("merging %d shards of %s", manifest["num_shards"], paths.out)
    tmp = paths.out.with_name(paths.out.name + ".tmp")
    redraws: list = []
    try:
        with h5py.File(tmp, "w") as f:
            create_datasets(f, fields, rows)
            r = 0
            for k in range(manifest["num_shards"]):
                with h5py.File(paths.shard(k), "r") as s:
                    m = s[fields[0].name].shape[0]
                    for fd in fields:
                        _copy_rows(s[fd.name], f[fd.name], r, fd.compress)
                    redraws += json.loads(s.attrs["redraws"])
                    r += m
            attrs = dict(scene.file_attrs())
            attrs.update(config=manifest["config"], config_hash=chash, generator=generator_string())
            write_attrs(f, attrs)
            f.attrs["redraws"] = json.dumps(redraws)
            problems = scene.validate(f, str(paths.out))
            if problems:
                raise ValueError("validation failed:\n  " + "\n  ".join(problems))
            summary = scene.summary(f)
            f.attrs["summary"] = json.dumps(summary, sort_keys=True)
            for key, value in summary.items():
                if isinstance(value, (int, float)):
                    f.attrs[f"summary_{key}"] = value
        _fsync_replace(tmp, paths.out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    shutil.rmtree(paths.parts)
    scene.finalize(paths.out)
    _run_logger(paths).info("merged %d shards into %s (validated)", manifest["num_shards"], paths.out)
    _print_summary(paths.out)
    return paths.out


def _check_merged(out: Path) -> None:
    """``out`` with no shards beside it: one of the project's datasets, valid (then its summary
    is printed), or ValueError saying what it is instead."""
    from datasets.schema import open_checked, validate

    try:
        f = open_checked(out, kind=None)
    except ValueError as e:
        raise ValueError(f"{e}; and no shards to merge beside it") from None
    with f:
        problems = validate(f, str(out))
    if problems:
        raise ValueError("validation failed:\n  " + "\n  ".join(problems))
    log.info("%s: already merged (validated)", out)
    _print_summary(out)


def _print_summary(out: Path) -> None:
    with h5py.File(out, "r") as f:
        summary = json.loads(f.attrs.get("summary", "{}"))
    print(short_summary(out, summary))


def short_summary(out: Path, summary: dict) -> str:
    """The summary's scalars, one per line, and how to see the rest (per-parameter statistics
    and the like: ``python -m synth.summary FILE``)."""
    lines = [f"summary of {out}:"]
    rest = []
    for k, v in sorted(summary.items()):
        if isinstance(v, (int, float, str, bool)):
            lines.append(f"  {k}: {v:.4g}" if isinstance(v, float) else f"  {k}: {v}")
        else:
            rest.append(k)
    if rest:
        lines.append(f"  ({', '.join(rest)}: python -m synth.summary {out})")
    return "\n".join(lines)
