"""Benchmark of FoldNet training input and inference.

    python bench/foldnet_throughput.py DATA.h5 [--size 112] [--steps 12] [--workers 1] [--batch 16]

1. Training throughput (images/s, forward + backward + Adam step) fed by the real DataLoader
   (lazy h5py per worker, uint8 frames, preprocessing in the step) against the same steps on
   one in-memory batch, measured in the same run, in fp32 and under bf16 autocast; the ratio
   must be >= 0.90 (the loader is never the bottleneck).
2. Inference latency, PyTorch vs ONNX Runtime, batch 1 and 32 (CPU, fp32).
"""

from __future__ import annotations

import argparse
import contextlib
import tempfile
from pathlib import Path

import torch
from timing import latency, throughput

from datasets.strip_datamodule import StripDataModule
from models.foldnet import FoldNet, preprocess
from models.lit_foldnet import FoldNetModule


def train_steps(module: FoldNetModule, opt, batches, steps: int, bf16: bool) -> float:
    """images/s over ``steps`` optimisation steps drawn from the iterable ``batches``."""

    def step(batch: dict) -> int:
        ctx = torch.autocast("cpu", dtype=torch.bfloat16) if bf16 else contextlib.nullcontext()
        with ctx:
            loss = torch.nn.functional.mse_loss(module(batch["rgb"]).float(), batch["midline"])
        opt.zero_grad()
        loss.backward()
        opt.step()
        return len(batch["rgb"])

    return throughput(step, batches, steps, warmup=2)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("data")
    ap.add_argument("--size", type=int, default=112, help="network input side, px (224: the thesis)")
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--batch", type=int, default=16)
    a = ap.parse_args(argv)

    torch.manual_seed(0)
    dm = StripDataModule(a.data, batch_size=a.batch, num_workers=a.workers)
    dm.setup()
    module = FoldNetModule(FoldNet(input_size=a.size))
    opt = torch.optim.Adam(module.parameters(), lr=1e-4)
    fixed = next(iter(dm.train_dataloader()))
    print(f"training images/s, FoldNet at {a.size} px, batch {a.batch}, {a.steps} steps, DataLoader workers={a.workers}, "
          f"torch threads={torch.get_num_threads()}")  # fmt: skip
    for bf16 in (False, True):
        mem = train_steps(module, opt, iter(lambda: fixed, None), a.steps, bf16)
        real = train_steps(module, opt, dm.train_dataloader(), a.steps, bf16)
        print(f"  {'bf16' if bf16 else 'fp32'}: in-memory {mem:.1f}, real DataLoader {real:.1f}, ratio {real / mem:.2f} (target >= 0.90)")

    import onnxruntime as ort

    net = module.net.eval().to(memory_format=torch.contiguous_format)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.onnx"
        torch.onnx.export(net, (torch.zeros(1, 3, a.size, a.size),), str(path), input_names=["input"], output_names=["midline"],
                          dynamic_axes={"input": {0: "batch"}, "midline": {0: "batch"}}, opset_version=17, dynamo=False)  # fmt: skip
        sess = ort.InferenceSession(str(path))
        for b in (1, 32):
            x = preprocess(fixed["rgb"][:1].repeat(b, 1, 1, 1), a.size)
            with torch.no_grad():
                t_pt = latency(net, x, 5 if b == 1 else 2)
            t_ox = latency(lambda v: sess.run(None, {"input": v}), x.numpy(), 5 if b == 1 else 2)
            print(f"inference batch {b}: PyTorch {t_pt:.1f} ms, ONNX Runtime {t_ox:.1f} ms ({t_pt / t_ox:.2f}x)")


if __name__ == "__main__":
    main()
