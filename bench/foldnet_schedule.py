"""Which FoldNet training schedule at 224 px learns fastest on this machine: validation error
against CPU time, every option from the same HED init, seed, split and validation frames.

    python bench/foldnet_schedule.py [--data data/strip.h5] [--minutes 8] [--options dense block5 ...] [--out F.json]

Options (`OPTIONS`; all ``experiment=foldnet_hed_cached`` with overrides, bf16 autocast, batch 32,
2,000 training frames an epoch, validation on the experiment's fixed 1,000 frames after each):

- ``dense``: all 13 convolutions frozen (blocks 1-4 from the cache, block 5 run forward), the two
  dense layers trained.
- ``dense_pool5``: the same net, all 13 convolutions read from the block-5 (pool5) cache
  (``experiment=foldnet_hed_dense``'s setting): only the dense layers run.
- ``block5``: blocks 1-4 frozen and cached, block 5 and the dense layers at Adam 1e-5.
- ``block5_lr``: the same with block 5 at ``conv_lr`` 1e-4 (the experiment's setting since this
  table).
- ``block45_lr``: blocks 1-3 frozen and read from the block-3 cache, blocks 4-5 at ``conv_lr``
  1e-4, the dense layers at 1e-5.
- ``full``: nothing frozen, no cache: every layer trained from the pixels at 1e-5 (the
  thesis's fine-tuning).

Each runs ``--minutes`` of wall time (Lightning's ``max_time``) in ``runs/schedule/<option>``;
the table gives the validation error after each epoch with the wall and CPU time so far (CPU
seconds: this process's children, user + system), so options compare per CPU-hour. Needs the
block-4 and block-5 caches (`python -m datasets.strip_features data/strip.h5 --blocks 4 5`), and
for ``block45_lr`` the block-3 one (``--blocks 3``).
"""

from __future__ import annotations

import argparse
import json
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
COMMON = ["experiment=foldnet_hed_cached", "data.frames_per_epoch=2000", "test=false", "trainer.enable_progress_bar=false",
          "trainer.max_epochs=1000"]  # fmt: skip
OPTIONS = {
    "dense": ["model.frozen_blocks=5"],
    "dense_pool5": ["model.frozen_blocks=5", "data.features=${data.path}.hed-block5-224px.features.h5"],
    "block5": ["model.conv_lr=null"],
    "block5_lr": ["model.conv_lr=1e-4"],
    "block45_lr": ["model.frozen_blocks=3", "data.features=${data.path}.hed-block3-224px.features.h5", "model.conv_lr=1e-4"],
    "full": ["model.frozen_blocks=0", "data.features=null", "model.conv_lr=null"],
}
EPOCH = re.compile(r"epoch (\d+)/\d+: (.*) \((\d+) s\)")


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(option: str, data: str, minutes: float) -> dict:
    out = ROOT / "runs" / "schedule" / option
    args = [sys.executable, "train.py", *COMMON, *OPTIONS[option], f"data.path={data}", f"run_name=schedule_{option}",
            f"output_dir={out}", f"+trainer.max_time=00:00:{int(minutes):02d}:{round(60 * (minutes % 1)):02d}"]  # fmt: skip
    c0, t0 = children_cpu(), time.perf_counter()
    proc = subprocess.run(args, cwd=ROOT, capture_output=True, text=True)
    cpu, wall = children_cpu() - c0, time.perf_counter() - t0
    if proc.returncode:
        raise SystemExit(f"{option}: train.py failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    epochs, elapsed = [], 0.0
    for line in (proc.stdout + proc.stderr).splitlines():
        m = EPOCH.search(line)
        if m:
            elapsed += float(m.group(3))
            vals = dict(kv.rsplit(" ", 1) for kv in m.group(2).split(", "))
            epochs.append({"epoch": int(m.group(1)), "wall_s": elapsed, "val_mean_error_m": float(vals["val/mean_error_m"]),
                           "dead_relu": float(vals.get("train/dead_relu", "nan"))})  # fmt: skip
    return {"option": option, "overrides": OPTIONS[option], "wall_s": round(wall, 1), "cpu_s": round(cpu, 1),
            "cpu_per_wall": round(cpu / wall, 2), "epochs": epochs}  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default="data/strip.h5")
    ap.add_argument("--minutes", type=float, default=8.0)
    ap.add_argument("--options", nargs="+", default=list(OPTIONS), choices=list(OPTIONS))
    ap.add_argument("--out", default=None, help="write the rows as JSON here")
    a = ap.parse_args(argv)
    rows = []
    for option in a.options:
        r = run(option, a.data, a.minutes)
        rows.append(r)
        last = r["epochs"][-1] if r["epochs"] else {}
        print(f"{option:10s} {len(r['epochs'])} epochs in {r['wall_s']:.0f} s wall, {r['cpu_s'] / 3600:.3f} CPU-h: "
              f"val {1000 * last.get('val_mean_error_m', float('nan')):.1f} mm, dead ReLUs {last.get('dead_relu', float('nan')):.1%}",
              flush=True)  # fmt: skip
        for e in r["epochs"]:
            print(f"    epoch {e['epoch']:3d} at {e['wall_s']:5.0f} s: {1000 * e['val_mean_error_m']:.2f} mm")
    if a.out:
        Path(a.out).write_text(json.dumps({"data": a.data, "minutes": a.minutes, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
