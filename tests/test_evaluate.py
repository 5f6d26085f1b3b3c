import json
import subprocess
import sys

import numpy as np
import torch

from evaluation.hang.metrics import class_report, trajectory_errors
from models.hangnet import HangNet
from tests.conftest import ROOT


def test_class_report_matches_hand_counts():
    fell = np.array([0, 0, 0, 1, 1, 1, 1, 1])
    pred = np.array([0, 1, 1, 1, 1, 1, 1, 0])
    r = class_report(fell, pred)
    assert r["confusion"] == [[1, 2], [1, 4]]
    assert r["hanged"]["precision"] == 0.5 and r["hanged"]["recall"] == 1 / 3
    assert r["floor"]["precision"] == 4 / 6 and r["floor"]["recall"] == 0.8 and r["floor"]["support"] == 5


def test_tuned_threshold_maximises_mean_f1():
    from evaluation.hang.metrics import tune_threshold

    prob = np.array([0.1, 0.2, 0.3, 0.35, 0.6, 0.7, 0.8, 0.9])
    fell = np.array([0, 0, 0, 1, 1, 1, 1, 1])
    t = tune_threshold(prob, fell)
    assert 0.3 <= t < 0.35


def test_thesis_table_7_1_implies_its_confusion_matrix():
    from evaluation.hang.metrics import THESIS_TABLE_7_1, thesis_confusion

    m = np.array(thesis_confusion(THESIS_TABLE_7_1))
    assert m.sum() == 3000 and m[0].sum() == 819
    assert abs(m[0, 0] / m[:, 0].sum() - 0.51) <= 0.011 and abs(m[1, 1] / m[:, 1].sum() - 0.78) <= 0.011  # precisions, 2 digits


def test_trajectory_errors_per_step_and_axis():
    truth = np.zeros((2, 51, 3))
    pred = np.zeros((2, 51, 3))
    pred[:, 10, 2] = [0.1, 0.3]
    e = trajectory_errors(pred, truth)
    assert np.isclose(e["mse"][10], (0.01 + 0.09) / 2) and e["mse"][0] == 0
    assert np.isclose(e["mae"][10][2], 0.2) and np.isclose(e["mae_std"][10][2], 0.1)


def test_errors_by_reach_split_by_the_grasp_along_the_rack():
    from evaluation.hang.metrics import errors_by_reach
    from evaluation.hang.report import reach_table

    truth = np.zeros((3, 51, 3))
    pred = np.zeros((3, 51, 3))
    pred[2, 0, 1], pred[2, -1, 2] = 0.5, 0.2  # the far cloth: 50 cm off in y at release
    grasp = np.array([[0, 0.1, 1.5], [0, -0.2, 1.5], [0, -1.2, 1.5]])
    bands = errors_by_reach(pred, truth, grasp, np.array([True, True, False]))
    assert [b["examples"] for b in bands] == [2, 0, 0, 1] and bands[-1]["y_to"] is None
    assert bands[0]["mae_release"] == [0, 0, 0] and bands[0]["in_view"] == 1.0
    assert np.allclose(bands[3]["mae_release"], [0, 0.5, 0]) and np.allclose(bands[3]["mae_last"], [0, 0, 0.2])
    assert bands[3]["in_view"] == 0.0 and bands[1]["mae_release"] is None
    md = reach_table(bands).markdown()
    assert "| >= 0.9 | 1 | 0% | 0.0, 50.0, 0.0 | 0.0, 0.0, 20.0 |" in md


def test_evaluate_writes_the_hanging_report(tiny_train_data, tmp_path):
    ckpts = {}
    for head in ("classification", "trajectory", "regression"):
        torch.manual_seed(0)
        net = HangNet(head)
        ckpts[head] = tmp_path / f"{head}.ckpt"
        torch.save({"state_dict": {f"net.{k}": v for k, v in net.state_dict().items()}, "hyper_parameters": {"head": head}}, ckpts[head])
    out = tmp_path / "report"
    cmd = [sys.executable, "evaluate.py", f"data_file={tiny_train_data}", f"classifier={ckpts['classification']}",
           f"trajectory={ckpts['trajectory']}", f"regression={{25: {ckpts['regression']}}}", f"out={out}",
           "release.episodes=1", "release.candidates=2",
           "seed=0", "label=test"]  # fmt: skip
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stderr[-2000:]
    m = json.loads((out / "metrics.json").read_text())
    test = m["classification"]["test"]
    assert test["hanged"]["support"] + test["floor"]["support"] == m["classification"]["num_test"]
    assert 0.05 <= m["classification"]["tuned_threshold"] <= 0.95 and "test_tuned" in m["classification"]
    assert m["thesis"]["table_7_1"]["hanged"]["f1"] == 0.39
    assert len(m["trajectory"]["mse"]) == 51
    assert sum(b["examples"] for b in m["trajectory"]["by_grasp_y"]) == m["classification"]["num_test"]
    assert set(m["regression_per_step"]) == {"25"} and m["regression_per_step"]["25"]["mse"] > 0
    assert 0 <= m["release"]["random"] <= m["release"]["oracle"] <= 1 and 0 <= m["release"]["model"] <= m["release"]["oracle"]
    page = (out / "index.html").read_text()
    assert "confusion.png" in page and "mse_vs_time.png" in page and "Closing the loop" in page
    hist = m["classification"]["p_fall_histogram"]
    assert len(hist["edges"]) == 21 and sum(hist["hanged"]) == test["hanged"]["support"] and sum(hist["floor"]) == test["floor"]["support"]
    assert "p_fall.png" in page and "preview.png" in page
    data = page.split("<h2>Data</h2>")[1].split("<h2>")[0]
    assert "<table" in data and "hanged" in data and '"params"' not in data and "{" not in data
    for png in ("confusion.png", "mse_vs_time.png", "mae_vs_time.png", "p_fall.png", "preview.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"


def test_evaluate_refuses_unknown_task_and_missing_checkpoint(tmp_path):
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    r = subprocess.run([sys.executable, "evaluate.py", "task=folding"], cwd=ROOT, capture_output=True, text=True, env=env)
    assert r.returncode != 0 and "Could not find 'task/folding'" in r.stderr and "hang" in r.stderr
    r = subprocess.run([sys.executable, "evaluate.py", f"classifier={tmp_path / 'none.ckpt'}", f"out={tmp_path / 'r'}"],
                       cwd=ROOT, capture_output=True, text=True, env=env)  # fmt: skip
    assert r.returncode != 0 and ("no such" in r.stderr or "No such" in r.stderr)


def test_a_failed_evaluation_leaves_no_empty_report_folder_and_keeps_one_with_results(tmp_path, monkeypatch):
    import types

    import pytest

    import evaluate
    from evaluation.harness import discard_unused
    from tests.conftest import compose_evaluate

    def failing_run(cfg):  # what a harness does before its first trial fails: an empty trials.jsonl
        from pathlib import Path

        Path(cfg.out).mkdir(parents=True)
        (Path(cfg.out) / "trials.jsonl").touch()
        raise RuntimeError("the first trial failed")

    out = tmp_path / "report"
    cfg = compose_evaluate("iron", out)
    monkeypatch.setattr(evaluate.importlib, "import_module", lambda name: types.SimpleNamespace(run=failing_run))
    with pytest.raises(RuntimeError, match="first trial"):
        evaluate.evaluate(cfg)
    assert not out.exists()
    kept = tmp_path / "kept"
    (kept / ".hydra").mkdir(parents=True)
    (kept / ".hydra" / "config.yaml").write_text("a: 1\n")
    (kept / "tensorboard").mkdir()
    assert discard_unused(kept) and not kept.exists()  # Hydra's config and an empty log folder only
    kept.mkdir()
    (kept / "trials.jsonl").write_text('{"row": 1}\n')
    assert not discard_unused(kept) and (kept / "trials.jsonl").exists()  # a result stays
