"""How much of the strip's midline frozen FoldNet convolutions carry, before any network is
trained: closed-form ridge readouts of a feature cache (`datasets.strip_features`), fitted on a
protocol's training frames and scored on its validation frames (never its test frames).

    python -m evaluation.diagnostics.foldnet_readout [--data data/strip.h5] [--blocks 5] [--protocol trajectory]
        [--val-frames 1000] [--ridge 1e2 1e3 1e4 1e5] [--rbf-ridge 1e-2 1e-1] [--rbf-width 0.5 1]

Features: the cache's block output flattened, standardised per feature by the training frames'
mean and std. Readouts (both in the dual, one n x n system per setting, n the training frames):

- linear ridge: midline = W x + b, penalty ``lambda`` |W|^2;
- RBF kernel ridge: k(x, x') = exp(-|x - x'|^2 / (width x the median training |x - x'|^2)).

Each prints the validation error (eq. 7.8, the mean over the 241 points, mm) beside the training
error, and both baselines of the same validation frames (the mean training shape; the mean
training shape of the same path type and frame index). The validation frames are the ones
training validates on (``data.val_frames``: drawn from seed 0 as `datasets.strip_datamodule`
draws them). What a readout reaches on validation bounds what a network on frozen convolutions
learns from them only loosely (a network is not a kernel machine), but a readout far above the
goal says the convolutions, not the head's optimisation, are what limits it. Memory: n x
features float32 plus a few n x n float64 (18,072 training frames of pool5: about 6 GB).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import h5py
import numpy as np


def load(cache: Path, rows: np.ndarray, chunk: int = 1004):
    """Rows of the cache as a float32 tensor (n, features)."""
    import torch

    with h5py.File(cache, "r") as f:
        feats = f["features"]
        return torch.cat([torch.from_numpy(feats[rows[a : a + chunk]]).float().flatten(1) for a in range(0, len(rows), chunk)])


def point_error_mm(pred, truth) -> float:
    """Mean eq. 7.8 error (mm) of (n, 723) predictions (`evaluation.fold.metrics.point_error`)."""
    from evaluation.fold.metrics import point_error

    return 1000.0 * float(point_error(pred.numpy().reshape(len(truth), -1, 3), truth.numpy().reshape(len(truth), -1, 3)).mean())


def readouts(xtr, ytr, xva, ridge: list[float], rbf_ridge: list[float], rbf_width: list[float]):
    """Yield (name, train prediction, validation prediction) for every setting (float64)."""
    import torch

    mu, sd = xtr.mean(0), xtr.std(0).clamp_min(1e-3)
    xtr, xva = (xtr - mu) / sd, (xva - mu) / sd
    ym = ytr.mean(0)
    k, kva = (xtr @ xtr.T).double(), (xva @ xtr.T).double()
    eye = torch.eye(len(k), dtype=k.dtype)
    for lam in ridge:
        a = torch.linalg.solve(k + lam * eye, ytr - ym)
        yield f"linear ridge, lambda {lam:g}", k @ a + ym, kva @ a + ym
    if not rbf_ridge:
        return
    sq_tr, sq_va = k.diagonal(), (xva.double() ** 2).sum(1)
    d_tr = (sq_tr[:, None] + sq_tr[None] - 2 * k).clamp_min(0)
    d_va = (sq_va[:, None] + sq_tr[None] - 2 * kva).clamp_min(0)
    med = float(d_tr.median())
    for w in rbf_width:
        g_tr, g_va = torch.exp(-d_tr / (w * med)), torch.exp(-d_va / (w * med))
        for lam in rbf_ridge:
            a = torch.linalg.solve(g_tr + lam * eye, ytr - ym)
            yield f"RBF kernel ridge, width {w:g}, lambda {lam:g}", g_tr @ a + ym, g_va @ a + ym


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m evaluation.diagnostics.foldnet_readout")
    ap.add_argument("--data", default="data/strip.h5")
    ap.add_argument("--cache", default=None, help="the feature cache (default: HED's, beside the data, of --blocks at 224 px)")
    ap.add_argument("--blocks", type=int, default=5)
    ap.add_argument("--protocol", default="trajectory")
    ap.add_argument("--val-frames", type=int, default=1000)
    ap.add_argument("--ridge", type=float, nargs="*", default=[1e2, 1e3, 1e4, 1e5])
    ap.add_argument("--rbf-ridge", type=float, nargs="*", default=[1e-2, 1e-1])
    ap.add_argument("--rbf-width", type=float, nargs="*", default=[0.5, 1.0])
    a = ap.parse_args(argv)
    import torch

    from datasets.splits import PROTOCOLS
    from datasets.strip_datamodule import StripDataModule
    from datasets.strip_features import default_out
    from evaluation.fold.metrics import baselines

    if a.protocol not in PROTOCOLS:
        raise SystemExit(f"--protocol must be one of {PROTOCOLS}, got {a.protocol!r}")
    cache = Path(a.cache) if a.cache else default_out(a.data, a.blocks, 224, "hed")
    if not cache.is_file():
        raise SystemExit(f"{cache}: no feature cache (python -m datasets.strip_features {a.data} --blocks {a.blocks})")
    dm = StripDataModule(a.data, protocol=a.protocol, val_frames=a.val_frames)
    tr, va = dm.dataset("train").indices, dm.dataset("val").indices
    t0 = time.perf_counter()
    xtr, xva = load(cache, tr), load(cache, va)
    with h5py.File(a.data, "r") as f:
        mid, ptype, frame = f["midline"][:].astype(np.float64), f["path_type"][:], f["frame"][:]
    ytr, yva = torch.from_numpy(mid[tr].reshape(len(tr), -1)), torch.from_numpy(mid[va].reshape(len(va), -1))
    base = baselines(mid[tr], ptype[tr], frame[tr], mid[va], ptype[va], frame[va])
    print(f"{cache.name}: {a.protocol} protocol, {len(tr)} training frames x {xtr.shape[1]} features, {len(va)} validation frames "
          f"(loaded in {time.perf_counter() - t0:.0f} s)")  # fmt: skip
    print(f"validation baselines: mean shape {1000 * base['mean_shape']['mean_m']:.1f} mm, "
          f"mean shape of the path type and frame {1000 * base['mean_shape_per_path_type_and_frame']['mean_m']:.1f} mm")
    print("readout | validation mm | training mm")
    for name, ptr, pva in readouts(xtr, ytr, xva, a.ridge, a.rbf_ridge, a.rbf_width):
        print(f"{name} | {point_error_mm(pva, yva):.1f} | {point_error_mm(ptr, ytr):.1f}", flush=True)


if __name__ == "__main__":
    main()
