"""Benchmark of hanging synthesis: CPU-s per example by phase, and examples/s end to end.

    python bench/synth_hanging.py [--examples 40] [--skip-cli]

1. In-process profile: the same draws simulated with our configuration and with the baseline
   (the prototype's integration step, dt = 1/240 s; everything else equal), CPU seconds per
   example by phase (setup, hold, render, fall) and the ratio baseline / ours.
2. End to end: `python -m synth` with workers=1 and workers=2 on the same examples: wall
   examples/s and the projected time of the full 15,000 (target: 1 hour on 2 cores, i.e.
   at most ~0.45 CPU-s per example).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def profile(overrides: list[str], n: int, seed: int = 100) -> dict[str, float]:
    from hydra import compose, initialize_config_dir

    from synth.config import register
    from synth.scenes.hanging import HangingScene
    from synth.writer import make_item

    register()
    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base="1.3"):
        cfg = compose(config_name="synth", overrides=overrides)
    scene = HangingScene(cfg.dataset, randomize=False)
    totals: dict[str, float] = {}
    redraws = 0
    t0 = time.process_time()
    for i in range(n):  # the writer's seeds: the same draws for both configurations
        item, reasons = make_item(scene, i, seed, 20)
        redraws += len(reasons)
        for k, v in item.cpu_seconds.items():
            totals[k] = totals.get(k, 0.0) + v
    totals = {k: v / n for k, v in totals.items()}
    totals["total"] = (time.process_time() - t0) / n
    totals["redraws"] = redraws
    return totals


def cli(n: int, workers: int, out: Path) -> float:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t0 = time.perf_counter()
    subprocess.run(
        [
            sys.executable,
            "-m",
            "synth",
            f"num_examples={n}",
            "seed=100",
            f"out={out}",
            f"workers={workers}",
            "progress=false",
            "overwrite=true",
        ],
        cwd=ROOT,
        env=env,
        check=True,
        capture_output=True,
    )
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--examples", type=int, default=40)
    ap.add_argument("--skip-cli", action="store_true")
    args = ap.parse_args()
    n = args.examples

    ours = profile([], n)
    base = profile(["dataset.sim.dt=0.004166666666666667"], n)
    print(f"CPU seconds per example, {n} examples, thesis preset, one process")
    print(f"{'phase':>8} {'baseline dt=1/240':>18} {'ours dt=1/144':>14} {'ratio':>6}")
    for k in ("setup", "hold", "render", "fall", "total"):
        print(f"{k:>8} {base[k]:18.3f} {ours[k]:14.3f} {base[k] / ours[k]:6.2f}")
    print(f"redraws: baseline {base['redraws']}, ours {ours['redraws']}")
    print(f"target: <= 0.45 CPU-s per example -> ours {ours['total']:.3f} ({'met' if ours['total'] <= 0.45 else 'NOT met'})")

    if args.skip_cli:
        return
    with tempfile.TemporaryDirectory() as tmp:
        rates = {}
        small = max(2, n // 4)
        for w in (1, 2):
            wall = cli(n, w, Path(tmp) / f"w{w}.h5")
            wall_small = cli(small, w, Path(tmp) / f"s{w}.h5")
            rates[w] = (n - small) / (wall - wall_small)  # marginal: start-up cancels
            print(
                f"python -m synth workers={w}: {wall:.1f} s wall for {n} examples, {wall_small:.1f} s for {small}: "
                f"{rates[w]:.2f} examples/s marginal, {w / rates[w]:.3f} core-s per example"
            )
        print(f"speed-up workers=2 / workers=1: {rates[2] / rates[1]:.2f}")
        print(f"projected 15,000 examples at workers=2: {15000 / rates[2] / 60:.0f} min (target 60 min)")


if __name__ == "__main__":
    main()
