"""Benchmark of the dataset writer's merge (`synth.writer.merge`) as the shard count grows.

    python bench/merge_cost.py [--examples 64] [--shards 4 16 64] [--workers 2]
    python bench/merge_cost.py --parts OUT.h5     # an unmerged multirun's OUT.h5.parts, as shipped

The same hanging examples (thesis preset, seed 0) are rendered once per shard count with
``merge=false`` (``shard_size`` = examples / shards), then each set of shards is merged from a
copy, timed: wall seconds, milliseconds per example and per shard, and the ratio against the
fewest shards (the baseline, measured in the same run). The merge copies every row through one
process into one HDF5 file, so its cost per example is what bounds a cluster-sized set.
``--parts`` times the merge of an existing set of shards (copied first, left as they are).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def render(out: Path, examples: int, shard_size: int, workers: int) -> None:
    cmd = [sys.executable, "-m", "synth", f"num_examples={examples}", f"shard_size={shard_size}", "seed=0", f"out={out}",
           f"workers={workers}", "merge=false", "progress=false"]  # fmt: skip
    r = subprocess.run(cmd, cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"synthesis failed:\n{r.stderr[-2000:]}")


def timed_merge(parts_of: Path, into: Path) -> float:
    """Merge a copy of ``parts_of``'s shards as ``into``; wall seconds."""
    shutil.copytree(Path(str(parts_of) + ".parts"), Path(str(into) + ".parts"))
    Path(str(into) + ".logs").mkdir()  # the merge logs beside its output
    from synth.writer import merge

    t0 = time.perf_counter()
    merge(str(into))
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--examples", type=int, default=64)
    ap.add_argument("--shards", type=int, nargs="+", default=[4, 16, 64])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--parts", type=Path, help="OUT.h5 whose OUT.h5.parts holds unmerged shards: time their merge")
    a = ap.parse_args(argv)
    if a.parts:
        import json

        manifest = json.loads((Path(str(a.parts) + ".parts") / "manifest.json").read_text())
        with tempfile.TemporaryDirectory(prefix="laundrylab-merge-") as tmp:
            sec = timed_merge(a.parts, Path(tmp) / "merged.h5")
            size = (Path(tmp) / "merged.h5").stat().st_size
        n, k = manifest["num_examples"], manifest["num_shards"]
        print(f"merge of {a.parts}.parts: {n} examples in {k} shards of {manifest['shard_size']}, one process")
        print(f"  {sec:.2f} s wall, {1e3 * sec / n:.2f} ms per example, {1e3 * sec / k:.1f} ms per shard, file {size / 1e6:.1f} MB")
        return
    for s in a.shards:
        if s < 1 or a.examples % s:
            raise SystemExit(f"--shards: each count must divide --examples ({a.examples}), got {s}")
    rows = []
    with tempfile.TemporaryDirectory(prefix="laundrylab-merge-") as tmp:
        for s in sorted(a.shards):
            src = Path(tmp) / f"src{s}.h5"
            render(src, a.examples, a.examples // s, a.workers)
            sec = timed_merge(src, Path(tmp) / f"merged{s}.h5")
            size = (Path(tmp) / f"merged{s}.h5").stat().st_size
            rows.append((s, sec, size))
    base = rows[0][1]
    print(f"merge of {a.examples} hanging examples (thesis preset), one process; baseline {rows[0][0]} shards")
    print("shards | wall s | ms per example | ms per shard | file MB | ratio to baseline")
    for s, sec, size in rows:
        print(f"{s:6d} | {sec:6.2f} | {1e3 * sec / a.examples:14.1f} | {1e3 * sec / s:12.1f} | {size / 1e6:7.1f} | {sec / base:.2f}")


if __name__ == "__main__":
    main()
