"""Speed of the folding worlds: control steps per second of the strip scene's environment
(`synth.replay.fold`, one episode in this process, without and with the camera frame a
FoldNet-state controller needs) and of the batched chain of balls (`synth.replay.chain`, the
training world) at several batch sizes, the ratio being chain strip-steps per second over the
environment's; then the wall time of one generation of the policy search
(`models.fold_search`, its default population and 16 strips) per state.

    python bench/fold_env.py [--steps 120]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np


def env_rate(steps: int, render: bool) -> float:
    from omegaconf import OmegaConf

    from synth.config import StripConfig
    from synth.replay.fold import FoldEnvConfig, FoldingEnv
    from synth.scenes.strip import plain

    cfg = plain(OmegaConf.structured(StripConfig))
    sim = FoldingEnv(cfg, FoldEnvConfig(max_steps=10 * steps), 0, 1_000_000, render=render)
    t0 = time.perf_counter()
    for k in range(steps):
        sim.observe()
        sim.step(math.radians(45) if k < steps // 2 else 0.0)  # up towards the fixed end, then towards it
    rate = steps / (time.perf_counter() - t0)
    sim.world.close()
    return rate


def chain_rate(steps: int, batch: int) -> float:
    from synth.replay.chain import Chain, ChainProperties

    props = ChainProperties(np.full(batch, 0.4), np.full(batch, 0.02), np.full(batch, 5e-3), np.full(batch, 1e-5))
    ch = Chain(props)
    move = np.array([-0.0018, 0.0018])
    ch.step(ch.grip)  # compiles the kernel (numba caches it on disk)
    t0 = time.perf_counter()
    for _ in range(steps):
        ch.step(ch.grip + move)
        ch.midline()
    return batch * steps / (time.perf_counter() - t0)


def search_generation(state: str) -> tuple[float, int]:
    """Seconds of one search generation (the default population on 16 strips) and its population."""
    from pathlib import Path

    from hydra import compose, initialize_config_dir

    from models.config import register
    from models.fold_policy import STATE_DIMS, num_params
    from models.fold_search import Problem
    from models.sep_cmaes import SepCMAES

    register()
    with initialize_config_dir(config_dir=str(Path(__file__).resolve().parent.parent / "configs"), version_base="1.3"):
        cfg = compose("train", ["experiment=fold_policy", f"state={state}", "output_dir=/tmp/bench_fold_search"])
    es = SepCMAES(np.zeros(num_params(STATE_DIMS[state])), 1.0)
    t0 = time.perf_counter()
    Problem(cfg, [np.random.default_rng([0, 0, s]) for s in range(16)], None).rewards(es.ask())
    return time.perf_counter() - t0, es.lam


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=120)
    a = ap.parse_args()
    base = env_rate(a.steps, False)
    print(f"strip-scene environment: {base:.1f} control steps/s (midline state)")
    print(f"strip-scene environment with the camera frame: {env_rate(a.steps, True):.1f} control steps/s")
    for b in (1, 64, 256):
        r = chain_rate(max(10, a.steps // 4), b)
        print(f"chain of balls, batch {b}: {r:.0f} strip-steps/s, {r / base:.1f}x the environment")
    for state in ("petrik", "ground_truth"):
        sec, lam = search_generation(state)
        print(f"policy search, {state} state: {sec:.1f} s per generation ({lam} candidates x 16 strips)")


if __name__ == "__main__":
    main()
