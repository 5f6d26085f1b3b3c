"""Benchmark of HangNet training input and inference.

    python bench/hangnet_throughput.py DATA.h5 [--steps 30] [--workers 2]

1. Training throughput (images/s, forward + backward + Adam step, batch 32) fed by the real
   DataLoader (lazy h5py per worker) against the same steps on an in-memory batch, measured
   in the same run; the ratio must be >= 0.90 (the loader is never the bottleneck).
   The loader alone (batches drawn and dropped) gives the images/s ceiling of the input path at
   that worker count: the rate a faster accelerator could be fed at.
2. Inference latency, PyTorch vs ONNX Runtime, batch 1 and 32 (CPU).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import torch
from timing import latency, throughput

from datasets.hanging_datamodule import HangingDataModule
from models.hangnet import INPUT_SHAPE, HangNet
from models.lit_hangnet import HangNetModule


def train_steps(module: HangNetModule, opt, batches, steps: int) -> float:
    """images/s over ``steps`` optimisation steps drawn from the iterable ``batches``."""

    def step(batch: dict) -> int:
        loss = module.loss(module(batch["depth"]), batch["fell"])
        opt.zero_grad()
        loss.backward()
        opt.step()
        return len(batch["fell"])

    return throughput(step, batches, steps, warmup=3)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("data")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()

    torch.manual_seed(0)
    dm = HangingDataModule(args.data, batch_size=32, num_workers=args.workers)
    dm.setup()
    module = HangNetModule(HangNet("classification"))
    opt = torch.optim.Adam(module.parameters(), lr=1e-4)

    def loader_batches():
        while True:
            yield from dm.train_dataloader()

    first = next(iter(dm.train_dataloader()))
    mem = {"depth": first["depth"].clone(), "fell": first["fell"].clone()}

    def memory_batches():
        while True:
            yield mem

    mem_rate = train_steps(module, opt, memory_batches(), args.steps)
    load_rate = train_steps(module, opt, loader_batches(), args.steps)
    print(f"training, batch 32, {args.steps} steps, torch threads {torch.get_num_threads()}, loader workers {args.workers}")
    print(f"  in-memory tensors: {mem_rate:7.1f} images/s")
    print(f"  real DataLoader  : {load_rate:7.1f} images/s")
    print(f"  ratio            : {load_rate / mem_rate:7.2f} (target >= 0.90)")
    alone = throughput(lambda b: len(b["fell"]), loader_batches(), 4 * args.steps, warmup=3)
    print(f"  DataLoader alone : {alone:7.1f} images/s (no training step: the input path's ceiling)")

    import onnxruntime as ort

    net = HangNet("classification").eval()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.onnx"
        torch.onnx.export(net, (torch.zeros(2, *INPUT_SHAPE),), str(path), input_names=["input"], output_names=["logit"],
                          dynamic_axes={"input": {0: "batch"}, "logit": {0: "batch"}}, dynamo=False)  # fmt: skip
        sess = ort.InferenceSession(str(path))
        print("inference latency (ms per batch, CPU)")
        for b in (1, 32):
            x = torch.randn(b, *INPUT_SHAPE)
            reps = 50 if b == 1 else 5
            with torch.no_grad():
                t_torch = latency(net, x, reps)
            xn = x.numpy()
            t_ort = latency(lambda a: sess.run(None, {"input": a}), xn, reps)
            print(f"  batch {b:2d}: PyTorch {t_torch:8.2f}  ONNX Runtime {t_ort:8.2f}  ratio torch/ort {t_torch / t_ort:5.2f}")


if __name__ == "__main__":
    main()
