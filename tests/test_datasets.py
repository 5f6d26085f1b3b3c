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


def _corrupt_chunk(src: Path, dst: Path, row: int) -> None:
    """``dst``: a copy of ``src`` with bytes flipped inside the compressed depth chunk of ``row``."""
    import shutil

    shutil.copy(src, dst)
    with h5py.File(dst, "r") as f:
        info = f["depth"].id.get_chunk_info(row)
    data = bytearray(dst.read_bytes())
    mid = info.byte_offset + info.size // 2
    data[mid : mid + 64] = bytes(b ^ 0xFF for b in data[mid : mid + 64])
    dst.write_bytes(bytes(data))


def test_a_corrupt_chunk_is_named_by_file_and_row_and_readers_validate_content(tiny_hanging, tmp_path):
    bad = tmp_path / "bad.h5"
    _corrupt_chunk(tiny_hanging, bad, 5)
    with pytest.raises(ValueError, match=r"bad.h5 fails validation:\n.*depth rows \[0, \d+\) cannot be read"):
        HangingDataset(bad)
    ds = HangingDataset(bad, validate=False)
    with pytest.raises(OSError, match=r"bad.h5: row 5 cannot be read"):
        ds[5]
    assert ds[4]["depth"].shape == (240, 320)  # the other rows still read


def test_merge_and_summary_refuse_files_that_are_not_valid_datasets(tiny_hanging, tmp_path, capsys):
    from synth.merge import main as merge_main
    from synth.summary import main as summary_main

    text = tmp_path / "notes.h5"
    text.write_text("not a dataset\n")
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.zeros(3)
    bad = tmp_path / "bad.h5"
    _corrupt_chunk(tiny_hanging, bad, 5)
    for path, says in ((text, "not a readable HDF5 file"), (foreign, "not a laundrylab hanging file"), (bad, "cannot be read")):
        assert merge_main([str(path)]) == 1 and says in capsys.readouterr().err
        assert summary_main([str(path)]) == 1 and says in capsys.readouterr().err
    assert summary_main([str(tiny_hanging)]) == 0 and '"num_examples": 6' in capsys.readouterr().out


def _flip(path, name: str, row: int = 0, nbytes: int = 8) -> None:
    """Flip ``nbytes`` bytes of dataset ``name``'s stored data in place (as a disk would)."""
    import h5py

    with h5py.File(path, "r") as f:
        ds = f[name]
        offset = ds.id.get_chunk_info(0).byte_offset if ds.chunks else ds.id.get_offset()
        offset += row * int(np.prod(ds.shape[1:], dtype=int)) * ds.dtype.itemsize
    with open(path, "r+b") as fh:
        fh.seek(offset)
        data = bytearray(fh.read(nbytes))
        fh.seek(offset)
        fh.write(bytes(b ^ 0xFF for b in data))


@pytest.mark.parametrize("name", ["com_trajectory", "params/cloth_mass", "fell", "depth"])
def test_flipped_bytes_in_any_field_fail_validation(tiny_hanging, tmp_path, name):
    import shutil

    import h5py

    from datasets.schema import checksums_on, validate_hanging

    bad = tmp_path / "bad.h5"
    shutil.copy(tiny_hanging, bad)
    with h5py.File(bad, "r") as f:
        assert checksums_on(f) == []  # every field carries its chunks' checksums
        assert validate_hanging(f, bad) == []
    _flip(bad, name, nbytes=64 if name == "depth" else 4)
    with h5py.File(bad, "r") as f:
        problems = validate_hanging(f, bad)
    assert problems and ("corrupt chunk" in " ".join(problems) or "cannot be read" in " ".join(problems)), problems


def test_values_outside_the_scene_or_the_distributions_fail_validation(tiny_hanging, tmp_path):
    """A CoM below the floor or a cloth of 6e22 kg, written with valid checksums (a bug, or
    a file whose config does not describe it), is caught by the value checks."""
    import shutil

    import h5py

    from datasets.schema import validate_hanging

    bad = tmp_path / "bad.h5"
    shutil.copy(tiny_hanging, bad)
    with h5py.File(bad, "r+") as f:
        com = f["com_trajectory"][:]
        com[2, 10] = [0.1, 122.0, -4.0]
        f["com_trajectory"][:] = com
        mass = f["params/cloth_mass"][:]
        mass[1] = 6e22
        f["params/cloth_mass"][:] = mass
    with h5py.File(bad, "r") as f:
        problems = " ".join(validate_hanging(f, bad))
    assert "com_trajectory leaves the scene" in problems and "row 2" in problems
    assert "params/cloth_mass: 1 values outside its distribution's bounds [0.2, 1.0]" in problems and "6e+22" in problems
