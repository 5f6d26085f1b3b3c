"""Adam's step over FoldNet's dense layers on CPU: torch's default loop against its fused kernel
(``model.fused_adam``), with the forward and backward beside them, same batch, same run.

    python bench/foldnet_adam.py [--batch 32] [--steps 10] [--size 224]

Prints ms a step for forward + backward and for each optimiser step, and the fused step's
speed-up over the loop's (a ratio measured in this run).
"""

from __future__ import annotations

import argparse
import time

import torch
from torch import nn


def timed(head: nn.Module, opt: torch.optim.Optimizer, x: torch.Tensor, y: torch.Tensor, steps: int) -> tuple[float, float]:
    """Mean seconds of (forward + backward, optimiser step) over ``steps`` after 3 warm-up steps."""
    fb = st = 0.0
    for i in range(steps + 3):
        t0 = time.perf_counter()
        loss = nn.functional.mse_loss(head(x), y)
        opt.zero_grad()
        loss.backward()
        t1 = time.perf_counter()
        opt.step()
        t2 = time.perf_counter()
        if i >= 3:
            fb, st = fb + t1 - t0, st + t2 - t1
    return fb / steps, st / steps


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--size", type=int, default=224, help="input side (px): the dense layer has 512 x (size // 32)^2 inputs")
    a = ap.parse_args(argv)
    from models.foldnet import NUM_POINTS

    torch.manual_seed(0)
    inputs = 512 * (a.size // 32) ** 2
    head = nn.Sequential(nn.Linear(inputs, 1024), nn.ReLU(), nn.Linear(1024, NUM_POINTS * 3))
    x, y = torch.randn(a.batch, inputs), torch.randn(a.batch, NUM_POINTS * 3)
    n = sum(p.numel() for p in head.parameters())
    print(f"dense layers {inputs} -> 1024 -> {NUM_POINTS * 3}: {n / 1e6:.1f} M weights, batch {a.batch}, {torch.get_num_threads()} threads")
    res = {}
    for fused in (False, True):
        res[fused] = timed(head, torch.optim.Adam(head.parameters(), 1e-5, fused=fused), x, y, a.steps)
        print(f"  Adam fused={fused!s:5s}: forward + backward {1e3 * res[fused][0]:.0f} ms, step {1e3 * res[fused][1]:.0f} ms")
    print(f"fused step speed-up: {res[False][1] / res[True][1]:.1f}x; whole step {sum(res[False]) / sum(res[True]):.2f}x")


if __name__ == "__main__":
    main()
