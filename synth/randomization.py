"""Seeds and bounded-normal draws shared by every scene.

Each example owns a seed derived from (run seed, example index, attempt), so an example's
content never depends on which worker made it or in which order.
"""

from __future__ import annotations

import numpy as np
from omegaconf import DictConfig

MAX_REDRAWS = 10_000


def example_seed(seed: int, index: int, attempt: int = 0) -> int:
    """A 63-bit seed for example ``index`` (attempt ``attempt``) of a run seeded ``seed``."""
    state = np.random.SeedSequence([int(seed), int(index), int(attempt)]).generate_state(2, np.uint32)
    return int((int(state[0]) << 31) ^ int(state[1])) & ((1 << 63) - 1)


def draw(dist: DictConfig, rng: np.random.Generator, randomize: bool) -> float:
    """One value of a bounded normal ``dist`` (mean, std, low, high); its mean when not
    ``randomize``. Out-of-bounds draws are redrawn (truncated normal)."""
    if not randomize or dist.std == 0:
        return float(dist.mean)
    for _ in range(MAX_REDRAWS):
        x = float(rng.normal(dist.mean, dist.std))
        if (dist.low is None or x >= dist.low) and (dist.high is None or x <= dist.high):
            return x
    raise ValueError(f"could not draw within [{dist.low}, {dist.high}] from N({dist.mean}, {dist.std})")
