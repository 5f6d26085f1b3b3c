from pathlib import Path

import numpy as np
import OpenEXR
import pytest

from datasets.hanging import load_split
from datasets.schema import open_checked
from datasets.zenodo import import_dataset, main


def _write_exr(path: Path, depth: np.ndarray, extra: bool = True) -> None:
    channels = {"R": depth}
    if extra:
        channels.update(G=depth * 0.5, B=depth * 0.25, A=np.ones_like(depth))
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, channels) as f:
        f.write(str(path))


@pytest.fixture
def public(tmp_path) -> tuple[Path, dict]:
    src = tmp_path / "zenodo"
    src.mkdir()
    rng = np.random.default_rng(0)
    truth = {}
    for i in (3, 7, 12):  # ids need not be contiguous
        depth = rng.uniform(0.5, 3.0, (240, 320)).astype(np.float32)
        depth[:10] = 1e10  # Blender's background
        traj = np.c_[rng.normal(0, 0.1, (51, 2)), np.linspace(1.4, 0.05 if i != 7 else 0.9, 51)]
        _write_exr(src / f"img-{i}.exr0200.exr", depth, extra=(i != 12))
        np.savetxt(src / f"img-{i}.csv", traj, fmt="%.6f")
        (src / f"img-{i}.png").write_bytes(b"preview")
        truth[i] = (depth, traj)
    return src, truth


def test_import_reads_the_public_layout(public, tmp_path):
    src, truth = public
    out = tmp_path / "imported.h5"
    assert main([str(src), str(out)]) == 0
    with open_checked(out) as f:
        assert f["source_id"][:].tolist() == [3, 7, 12]
        for row, i in enumerate([3, 7, 12]):
            depth, traj = truth[i]
            assert np.array_equal(f["depth"][row][10:], depth[10:])
            assert (f["depth"][row][:10] == 100.0).all()
            assert np.allclose(f["com_trajectory"][row], traj, atol=1e-6)
        assert f["fell"][:].tolist() == [1, 0, 1]
        assert (f["grasp_vertex"][:] == -1).all() and np.isnan(f["grasp_position"][:]).all()
    assert sum(len(v) for v in load_split(out).values()) == 3
    with pytest.raises(FileExistsError, match="--overwrite"):
        main([str(src), str(out)])
    assert main([str(src), str(out), "--overwrite"]) == 0


def test_import_refuses_bad_input_and_leaves_nothing(public, tmp_path):
    src, _ = public
    out = tmp_path / "x.h5"
    (src / "img-7.csv").write_text("1 2 3\n" * 50)
    with pytest.raises(ValueError, match="img-7.csv.*51 lines"):
        import_dataset(src, out)
    np.savetxt(src / "img-7.csv", np.zeros((51, 3)))
    exr = src / "img-12.exr0200.exr"
    exr.write_bytes(exr.read_bytes()[:200])
    with pytest.raises(ValueError, match="img-12.exr0200.exr"):
        import_dataset(src, out)
    (src / "img-12.csv").unlink()
    with pytest.raises(ValueError, match="csv missing for ids \\[12\\]"):
        import_dataset(src, out)
    assert not out.exists() and not list(tmp_path.glob("x.h5*"))
    with pytest.raises(ValueError, match="no img"):
        import_dataset(tmp_path, out)
