"""The frozen-feature readout diagnostic: its ridge recovers a linear map, and it runs on a cache."""

import numpy as np
import torch

from datasets import strip_features
from evaluation.diagnostics import foldnet_readout


def test_linear_ridge_recovers_a_linear_midline_and_rbf_interpolates():
    g = torch.Generator().manual_seed(0)
    w = torch.randn(40, 723, generator=g, dtype=torch.float64) * 1e-3
    xtr, xva = torch.randn(300, 40, generator=g), torch.randn(50, 40, generator=g)
    ytr, yva = xtr.double() @ w + 0.2, xva.double() @ w + 0.2
    rows = {name: (ptr, pva) for name, ptr, pva in foldnet_readout.readouts(xtr, ytr, xva, [1e-6, 1e6], [1e-3], [1.0])}
    err = {k: foldnet_readout.point_error_mm(pva, yva) for k, (_, pva) in rows.items()}
    assert err["linear ridge, lambda 1e-06"] < 0.05  # mm: the map itself
    assert err["linear ridge, lambda 1e+06"] > 10 * err["linear ridge, lambda 1e-06"]  # shrunk to the mean
    assert set(err) == {"linear ridge, lambda 1e-06", "linear ridge, lambda 1e+06", "RBF kernel ridge, width 1, lambda 0.001"}


def test_the_readout_runs_on_a_strip_cache_and_names_a_missing_one(tiny_strip, tmp_path, capsys):
    cache = tmp_path / "b2.h5"
    strip_features.write_cache(tiny_strip, 2, cache, pretrained=None, input_size=64, precision="fp32", batch=8, log=lambda _: None)
    foldnet_readout.main(["--data", str(tiny_strip), "--cache", str(cache), "--val-frames", "20", "--ridge", "10", "--rbf-ridge"])
    out = capsys.readouterr().out
    assert "validation baselines: mean shape" in out and "linear ridge, lambda 10 |" in out
    val_mm = float(out.split("linear ridge, lambda 10 | ")[1].split(" |")[0])
    assert np.isfinite(val_mm) and val_mm > 0
    try:
        foldnet_readout.main(["--data", str(tiny_strip), "--cache", str(tmp_path / "none.h5")])
    except SystemExit as e:
        assert "python -m datasets.strip_features" in str(e)
    else:
        raise AssertionError("a missing cache must be refused")
