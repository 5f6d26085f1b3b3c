"""Benchmark of a replay trial's cost on each cloth model: the same unfolding trials (garment,
folds, seeds) on PyBullet's mass-spring cloth (the baseline) and on MuJoCo's flex, one after
the other in fresh processes on one core, and, with ``--iron``, one ironing trial each.

    python bench/replay_cost.py [--trials 4] [--iron]

Prints each trial's wall seconds (the row's ``seconds.total``; the ironing rows' perception and
ironing seconds), the medians and the ratio MuJoCo / PyBullet. The target (the cloth-model
issue): no slower than PyBullet, or the slowdown stated.
"""

from __future__ import annotations

import argparse
import dataclasses
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np


def unfold_seconds(engine: str, specs) -> list[float]:
    from evaluation.harness import pool_map
    from evaluation.unfold.trials import run_one
    from synth.replay.unfold import SceneConfig

    scene = dataclasses.replace(SceneConfig(), engine=engine)
    rows = pool_map(run_one, [(s, scene, False, "trapezoidal", 3) for s in specs], 1)
    return [float(r["seconds"]["total"]) for r in rows]


def iron_seconds(engine: str) -> float:
    """Wall seconds of ironing trial 0 (scan, plan, one pass, settle, rescan) in a fresh process."""
    from evaluation.harness import pool_map
    from evaluation.iron.trials import IronSpec
    from pipelines.iron import ControllerConfig
    from pipelines.iron.path import BAND
    from synth.replay.iron import IroningSceneConfig

    scene = dataclasses.replace(IroningSceneConfig(), engine=engine)
    (t,) = pool_map(_iron_one, [(IronSpec("ironing", 0, 1, 0, BAND), scene, ControllerConfig(approach_height=0.03))], 1)
    return float(t)


def _iron_one(args) -> float:
    import time

    from evaluation.iron.trials import ironing_trial
    from pipelines.iron.path import BAND

    spec, scene, ctl = args
    t = time.perf_counter()
    ironing_trial(spec, scene, 1, ctl, BAND)
    return time.perf_counter() - t


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=4, help="unfolding trials (skirt and jacket, 3D variant, ours)")
    ap.add_argument("--iron", action="store_true", help="also one ironing trial (one pass) per engine")
    a = ap.parse_args(argv)
    if a.trials < 1:
        raise SystemExit(f"--trials must be >= 1, got {a.trials}")
    from evaluation.unfold.trials import TrialSpec

    specs = [TrialSpec(("skirt", "jacket")[k % 2], k // 2, "3d", "ours", 0, 1 + k % 2) for k in range(a.trials)]
    med = {}
    for engine in ("pybullet", "mujoco"):
        s = unfold_seconds(engine, specs)
        med[engine] = float(np.median(s))
        print(f"unfolding, {engine:8s}: " + ", ".join(f"{v:.1f}" for v in s) + f" s; median {med[engine]:.1f} s")
    print(f"unfolding trial, MuJoCo / PyBullet: {med['mujoco'] / med['pybullet']:.2f}")
    if a.iron:
        t = {e: iron_seconds(e) for e in ("pybullet", "mujoco")}
        print(f"ironing trial 0 (scan, plan, one pass, settle, rescan): PyBullet {t['pybullet']:.0f} s, MuJoCo {t['mujoco']:.0f} s, "
              f"ratio {t['mujoco'] / t['pybullet']:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
