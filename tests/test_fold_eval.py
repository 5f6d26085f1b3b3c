"""FoldNet's evaluation end to end on a small strip file, and its metrics on known shapes."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from evaluation.fold import metrics as fm
from models.foldnet import FoldNet


def test_point_error_summaries_and_baselines_on_known_shapes():
    truth = np.zeros((4, 241, 3))
    pred = truth.copy()
    pred[1, :, 2] = 0.01  # every point 1 cm off
    pred[2, :120, 0] = 0.02
    err = fm.point_error(pred, truth)
    assert np.allclose(err, [0, 0.01, 0.02 * 120 / 241, 0])
    s = fm.summary(err)
    assert s["num"] == 4 and s["best_m"] == 0 and s["worst_m"] == pytest.approx(0.01)
    bins = fm.by_bins(err, np.array([0, 60, 120, 250]), fm.FRAME_BINS)
    assert [b["num"] for b in bins] == [1, 1, 1, 0, 1] and bins[3] == {"from": 150.0, "to": 200.0, "num": 0}
    train = np.stack([np.full((241, 3), v) for v in (0.0, 0.02, 0.04)])
    base = fm.baselines(train, np.array([0, 0, 1]), np.array([5, 5, 5]), np.zeros((2, 241, 3)), np.array([0, 1]), np.array([5, 9]))
    assert base["mean_shape"]["mean_m"] == pytest.approx(0.02 * np.sqrt(3))  # the mean shape is 2 cm off on each axis
    # type 0 at frame 5 has mean 0.01 per axis; type 1 at frame 9 has no training frame: the overall mean
    assert base["mean_shape_per_path_type_and_frame"]["mean_m"] == pytest.approx((0.01 + 0.02) * np.sqrt(3) / 2)


def test_evaluate_task_fold_writes_the_report(tiny_strip, tmp_path):
    from conftest import compose_evaluate

    from evaluation.fold.trials import run
    from evaluation.report import rebuild

    torch.manual_seed(0)
    net = FoldNet(input_size=64)
    ckpt = tmp_path / "foldnet.ckpt"
    torch.save({"state_dict": {f"net.{k}": v for k, v in net.state_dict().items()},
                "hyper_parameters": {"input_size": 64, "init": net.init}}, ckpt)  # fmt: skip
    frame_ckpt = tmp_path / "foldnet_frame.ckpt"
    torch.save({"state_dict": {f"net.{k}": v for k, v in net.state_dict().items()}, "laundrylab": {"protocol": "frame"},
                "hyper_parameters": {"input_size": 64, "init": net.init}}, frame_ckpt)  # fmt: skip
    out = tmp_path / "report"
    with pytest.raises(ValueError, match="trained under the frame protocol"):
        run(compose_evaluate("fold", tmp_path / "wrong", f"foldnet={frame_ckpt}", f"data_file={tiny_strip}"))
    run(compose_evaluate("fold", out, f"foldnet={ckpt}", f"foldnet_frame={frame_ckpt}", f"data_file={tiny_strip}", "grid=2",
                         "precision=bf16", "precision_check=10"))  # fmt: skip
    m = json.loads((out / "metrics.json").read_text())
    traj, frame = m["protocols"]["trajectory"], m["protocols"]["frame"]
    check = traj["precision_check"]
    assert traj["precision"] == "bf16" and check["frames"] == 10 and check["max_point_shift_m"] > 0
    assert check["mean_error_fp32_m"] == pytest.approx(check["mean_error_m"], rel=0.05)
    assert traj["mean_error_m"] == m["mean_error_m"] and traj["protocol"] == "trajectory" and frame["protocol"] == "frame"
    for p in (traj, frame):
        assert p["num_test"] == sum(b["num"] for b in p["by_distance_m"]) and p["baseline_path_frame_m"] > 0
        assert p["baseline_mean_shape_m"] == p["baselines"]["mean_shape"]["mean_m"]
        errs = {k: [p["extremes"][k][0], p["extremes"][k][-1]] for k in ("best", "median", "worst")}
        assert len(p["extremes"]["worst"]) == 4 and errs
    assert frame["num_test"] == round(0.2 * 496) and set(frame["test_trajectories"]) > set(traj["test_trajectories"])
    assert [s["what"].endswith(f"{p} protocol") for s, p in zip(m["summary"], ("trajectory", "frame"))] == [True, True]
    assert m["num_test"] == sum(b["num"] for b in m["by_frame"]) == sum(s["num"] for s in m["by_path_type"].values()) > 0
    assert 0 < m["mean_error_m"] and m["baseline_mean_error_m"] > 0 and m["thesis"]["mean_error_m"] == 0.008
    assert sum(b["num"] for b in m["by_elevation_deg"]) == m["num_test"] == sum(b["num"] for b in m["by_azimuth_deg"])
    assert "kaiming" in m["initialisation"] and m["summary"][0]["thesis"] == 0.008
    # a hand-saved checkpoint has no training record: the report says it was not trained on this file
    assert m["trained_on_this_file"] is False and m["training"]["epoch"] is None and m["data_fingerprint"]
    assert "NOT the file it was trained on" in (out / "tables.md").read_text()
    assert "Eq. 7.8 by test protocol" in (out / "tables.md").read_text()
    for f in ("index.html", "tables.md", "breakdown.png", "test_frames_trajectory.png", "test_frames_frame.png", "run.json"):
        assert (out / f).exists(), f
    assert rebuild(out)["headline"] == m["summary"]  # make report rebuilds it from metrics.json
