import json
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from datasets.hanging import HangingDataset, load_split, make_split, split_path, stratified_split
from datasets.schema import open_checked


def test_stratified_split_has_thesis_proportions_per_class():
    labels = np.r_[np.zeros(819 * 5), np.ones(2181 * 5)].astype(np.uint8)  # 15,000, thesis ratio
    s = stratified_split(labels, seed=0)
    assert (len(s["test"]), len(s["val"]), len(s["train"])) == (3000, 2400, 9600)
    allidx = np.concatenate(list(s.values()))
    assert len(np.unique(allidx)) == len(labels)
    for part in s.values():
        assert labels[part].mean() == pytest.approx(labels.mean(), abs=0.002)
    assert all(np.array_equal(s[k], stratified_split(labels, seed=0)[k]) for k in s)
    assert not np.array_equal(s["test"], stratified_split(labels, seed=1)["test"])


def test_split_is_saved_next_to_the_data_and_checked(tiny_hanging, tmp_path):
    copy = tmp_path / "c.h5"
    copy.write_bytes(Path(tiny_hanging).read_bytes())
    s = make_split(copy)
    assert split_path(copy).exists()
    doc = json.loads(split_path(copy).read_text())
    assert doc["stratify"] == "fell" and doc["num_examples"] == 6
    assert all(np.array_equal(load_split(copy)[k], s[k]) for k in s)
    doc["num_examples"] = 7
    split_path(copy).write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="another dataset"):
        load_split(copy)


def test_dataset_reads_lazily_in_each_worker(tiny_hanging):
    ds = HangingDataset(tiny_hanging, indices=[0, 2, 4, 5])
    assert ds._file is None and len(ds) == 4
    item = ds[1]
    assert item["depth"].shape == (240, 320) and item["depth"].dtype == torch.float32
    assert item["com_trajectory"].shape == (51, 3) and int(item["index"]) == 2
    batches = list(DataLoader(HangingDataset(tiny_hanging), batch_size=3, num_workers=2))
    rows = torch.cat([b["index"] for b in batches]).tolist()
    assert rows == list(range(6))
    with h5py.File(tiny_hanging) as f:
        assert torch.equal(batches[1]["fell"], torch.from_numpy(f["fell"][3:6].astype(np.float32)))


def test_readers_refuse_foreign_and_truncated_files(tiny_hanging, tmp_path):
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.zeros(3)
    with pytest.raises(ValueError, match="foreign.h5.*not a laundrylab"):
        HangingDataset(foreign)
    text = tmp_path / "text.h5"
    text.write_text("hello")
    with pytest.raises(ValueError, match="text.h5.*not a readable HDF5"):
        open_checked(text)
    trunc = tmp_path / "trunc.h5"
    data = Path(tiny_hanging).read_bytes()
    trunc.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="trunc.h5"):
        HangingDataset(trunc)
    short = tmp_path / "short.h5"
    short.write_bytes(data)
    with h5py.File(short, "r+") as f:
        del f["fell"]
        f["fell"] = np.zeros(5, np.uint8)
    with pytest.raises(ValueError, match="fell has 5 rows"):
        HangingDataset(short)
    with pytest.raises(FileNotFoundError):
        HangingDataset(tmp_path / "missing.h5")
    with pytest.raises(ValueError, match="indices"):
        HangingDataset(tiny_hanging, indices=[0, 6])


def test_hanging_reader_selects_a_saved_split_like_the_strip_reader(tiny_hanging):
    split = load_split(tiny_hanging)
    for part in ("train", "val", "test"):
        ds = HangingDataset(tiny_hanging, split=part)
        assert ds.indices.tolist() == split[part].tolist()
        assert [int(ds[i]["index"]) for i in range(len(ds))] == split[part].tolist()
    with pytest.raises(ValueError, match="split must be one of"):
        HangingDataset(tiny_hanging, split="holdout")
    with pytest.raises(ValueError, match="not both"):
        HangingDataset(tiny_hanging, split="train", indices=[0])
