"""The committed weights/: the README's example runs on them, their model cards match the files,
and the example images come from `datasets.examples`."""

from __future__ import annotations

import hashlib
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
WEIGHTS = ROOT / "weights"


def readme_example() -> str:
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Using the shipped weights") :]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_example_runs_on_the_shipped_weights():
    r = subprocess.run([sys.executable, "-c", readme_example()], cwd=ROOT, capture_output=True, text=True,
                       env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}, timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.strip().splitlines()
    line = re.compile(r"P\(fall\) = [01]\.\d\d \((falls|hangs); truth: (fell|hanged)\), CoM at 2\.08 s: \[")
    assert len(lines) == 2 and all(line.match(x) for x in lines)
    assert {"truth: fell" in x for x in lines} == {True, False}  # one example of each class


@pytest.mark.parametrize("head", ["classification", "trajectory"])
def test_the_shipped_model_cards_match_their_files_and_carry_test_metrics(head):
    folder = WEIGHTS / f"hangnet_{head}"
    card = json.loads((folder / "model.json").read_text())
    assert card["head"] == head and set(card["files_sha256"]) == {"model.onnx"}
    assert hashlib.sha256((folder / "model.onnx").read_bytes()).hexdigest() == card["files_sha256"]["model.onnx"]
    assert isinstance(card["test_metrics"], dict) and card["test_metrics"], card["test_metrics"]
    assert all(k.startswith("test/") and np.isfinite(v) for k, v in card["test_metrics"].items())
    assert card["camera"]["intrinsics_px"]["fx"] > 0 and len(card["camera"]["world_from_camera"]) == 4
    doc = (WEIGHTS / "README.md").read_text()
    for k, v in card["test_metrics"].items():  # the page quotes the card's numbers, not others
        assert f"`{k}` {v:.3f}" in doc, (k, v)


def test_examples_hold_one_of_each_class_from_the_test_split(tiny_train_data, tmp_path, monkeypatch):
    import h5py

    from datasets.examples import main, write_examples
    from datasets.splits import load_split

    out = write_examples(tiny_train_data, tmp_path / "ex.npz", n=2)
    ex = np.load(out)
    assert ex["depth"].shape == (2, 240, 320) and ex["depth"].dtype == np.float32
    assert sorted(ex["fell"].tolist()) == [0, 1] and set(ex["row"].tolist()) <= set(load_split(tiny_train_data)["test"].tolist())
    with h5py.File(tiny_train_data) as f:
        assert np.array_equal(ex["depth"][1], f["depth"][int(ex["row"][1])])
        assert np.array_equal(ex["com_trajectory"][0], f["com_trajectory"][int(ex["row"][0])])
    with h5py.File(tiny_train_data) as f:
        fell = f["fell"][:]
    late_hanged = max(np.flatnonzero(fell == 0))  # a test split whose hanged row comes after its fell row
    rows = [int(np.flatnonzero(fell == 1)[0]), int(late_hanged)]
    assert rows[0] < rows[1], "the tiny set's labels no longer give such a pair"
    monkeypatch.setattr("datasets.examples.load_split", lambda path: {"test": np.asarray(rows[::-1])})
    swapped = np.load(write_examples(tiny_train_data, tmp_path / "swapped.npz", n=2))
    assert swapped["row"].tolist() == rows[::-1] and swapped["fell"].tolist() == [0, 1]
    with h5py.File(tiny_train_data) as f:
        assert np.array_equal(swapped["depth"][0], f["depth"][rows[1]])
    assert main([str(tiny_train_data), str(tmp_path / "bad.txt")]) == 2
    with pytest.raises(ValueError, match="n must be >= 1, got 0"):
        write_examples(tiny_train_data, tmp_path / "none.npz", n=0)
    assert not (tmp_path / "none.npz").exists() and not list(tmp_path.glob(".*tmp*"))
