"""The strip-folding dataset: determinism, resume, schema, physics checks, labels, splits."""

import json
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import h5py
import numpy as np
import pytest

from datasets.schema import midline_on_mask, open_checked, validate_strip
from datasets.splits import load_split, make_split
from synth import appearance
from synth.config import ConfigError, check
from synth.scenes.strip import FRAME_PARAMS, TRAJECTORY_PARAMS
from tests.conftest import ROOT, compose_synth, run_synth
from tests.test_writer import sha

#: Short trajectories at the same simulated speed (4x the steps per frame), small images.
FAST_STRIP = [
    "dataset=strip",
    "dataset.sim.frames=61",
    "dataset.sim.move_frames=58",
    "dataset.sim.steps_per_frame=32",
    "dataset.camera.width=96",
    "dataset.camera.height=96",
    "progress=false",
]
DONE_WHEN = ["dataset=strip", "num_trajectories=2", "seed=5", "progress=false"]
#: For what does not depend on the strip's physics (backgrounds): PyBullet's strip, a third of MuJoCo's CPU.
PICTURES = [*FAST_STRIP, "dataset.cloth.engine=pybullet"]


@pytest.fixture(scope="module")
def strip2(tmp_path_factory) -> Path:
    """The issue's done-when file: 2 full trajectories, workers=2."""
    out = tmp_path_factory.mktemp("strip") / "x2.h5"
    run_synth([*DONE_WHEN, f"out={out}", "workers=2"])
    return out


def test_done_when_workers_1_and_2_give_identical_files_with_labels_on_the_strip(strip2, tmp_path):
    one = tmp_path / "x1.h5"
    run_synth([*DONE_WHEN, f"out={one}", "workers=1"])
    assert sha(one) == sha(strip2)
    with open_checked(strip2, kind="strip") as f:
        assert f["rgb"].shape == (502, 224, 224, 3) and f["midline"].shape == (502, 241, 3)
        assert validate_strip(f, str(strip2)) == []
        on = inside = 0
        for r in range(502):
            a, b = midline_on_mask(f["midline"][r], f["camera_pose"][r], f["camera_intrinsics"][r], f["mask"][r], dilate=0)
            on, inside = on + a, inside + b
        assert inside > 0.9 * 502 * 241  # the camera keeps the strip in view
        assert on / inside > 0.97


def test_edge_on_points_are_the_strip_seen_within_a_pixel_of_its_plane():
    from pipelines.geometry import Intrinsics, look_at_pose
    from synth.scenes.strip_mesh import edge_on_points, strip_grid

    verts, _, _ = strip_grid((241, 3), 0.4, 0.09)
    mid = verts[241:482]
    intr = Intrinsics(240.0, 240.0, 112.0, 112.0, 224, 224)
    centre = np.array([0.2, 0.0, 0.0])
    above = look_at_pose(centre + [0.0, 0.01, 0.6], centre)
    assert edge_on_points(verts, (241, 3), mid, above, intr) == 0
    beside = look_at_pose(centre + [0.0, -0.6, 0.0], centre)  # in the strip's plane: all of it edge-on
    in_view = edge_on_points(verts, (241, 3), mid, beside, intr)
    assert 200 < in_view <= 241
    low = look_at_pose(centre + [0.0, -0.6, 0.6 * np.tan(np.radians(3))], centre)  # 3 deg up: 90 mm * sin 3 deg * 240 px / 0.6 m ~ 1.9 px
    assert edge_on_points(verts, (241, 3), mid, low, intr) == 0


def test_validation_leaves_edge_on_points_out_and_only_those(strip2, tmp_path):
    """A frame whose mask misses its labels fails validation unless the writer counted those
    points as seen edge-on (drawn under a pixel thick)."""
    import shutil

    bad = tmp_path / "bad.h5"
    shutil.copy(strip2, bad)
    with h5py.File(bad, "r+") as f:
        assert f["diagnostics/edge_on_points"].shape == (502,)
        r = 200
        on, inside = midline_on_mask(f["midline"][r], f["camera_pose"][r], f["camera_intrinsics"][r], f["mask"][r])
        assert inside > 0
        f["mask"][r] = np.zeros_like(f["mask"][r])
        f["diagnostics/edge_on_points"][r] = 0
    with h5py.File(bad) as f:
        problems = validate_strip(f, str(bad))
    assert len(problems) == 1 and "rows [200]" in problems[0], problems
    with h5py.File(bad, "r+") as f:
        f["diagnostics/edge_on_points"][r] = inside
    with h5py.File(bad) as f:
        assert validate_strip(f, str(bad)) == []


def test_schema_is_as_published(strip2):
    with open_checked(strip2, kind="strip") as f:
        assert f.attrs["schema_version"] == 1 and f.attrs["dataset"] == "strip" and f.attrs["frames_per_trajectory"] == 251
        assert json.loads(f.attrs["path_types"]) == {"triangular": 0, "circular": 1, "trapezoidal": 2, "polygonal": 3}
        for name, dtype in [("rgb", "uint8"), ("mask", "uint8"), ("midline", "float32"), ("path_type", "uint8"), ("trajectory", "int32"),
                            ("frame", "int16"), ("camera_pose", "float32"), ("camera_intrinsics", "float32")]:  # fmt: skip
            assert f[name].dtype == dtype, name
        assert f["rgb"].chunks == (1, 224, 224, 3) and f["rgb"].compression == "gzip"
        assert f["mask"][:].max() == 1
        np.testing.assert_array_equal(f["frame"][:], np.tile(np.arange(251), 2))
        np.testing.assert_array_equal(f["trajectory"][:], np.repeat([0, 1], 251))
        np.testing.assert_array_equal(f["path_type"][:], np.repeat([0, 1], 251))  # types cycle with the index
        mid = f["midline"][:]
        np.testing.assert_allclose(mid[:, 0], 0.0, atol=1e-6)  # the origin is the fixed end
        flat = mid[[0, 251]]
        assert np.all(np.abs(flat[:, :, 1:]) < 2e-3)  # frame 0: flat along x on the table
        for name in TRAJECTORY_PARAMS:
            v = f[f"params/{name}"][:].reshape(2, 251)
            assert np.all(v == v[:, :1]), name
        for name in FRAME_PARAMS:
            assert f"params/{name}" in f
        assert len(np.unique(f["params/camera_azimuth_deg"][:251])) > 200
        assert 0.05 < f["params/table_hidden"][:].mean() < 0.4
        units = json.loads(f.attrs["param_units"])
        assert set(units) == {n.removeprefix("params/") for n in f["params"]}
        r = f["camera_pose"][:, :3, :3].astype(float)
        np.testing.assert_allclose(r.transpose(0, 2, 1) @ r, np.broadcast_to(np.eye(3), r.shape), atol=1e-5)


def test_physics_checks_hold_and_are_summarised(strip2):
    with open_checked(strip2, kind="strip") as f:
        d = {k: f[f"diagnostics/{k}"][:] for k in f["diagnostics"]}
        summary = json.loads(f.attrs["summary"])
        mid = f["midline"][:]
        length = f["params/strip_length"][:]
    assert np.abs(d["stretch"]).max() <= 0.03
    assert d["fixed_end_offset"].max() <= 0.005
    assert d["tracking_error"].max() <= 0.002
    assert d["layer_crossings"].sum() == 0
    # the visual midline keeps the strip's length too (no stretching in the labels)
    seg = np.linalg.norm(np.diff(mid, axis=1), axis=2).sum(axis=1)
    assert np.abs(seg / length - 1).max() < 0.03
    # the last frames are folded: two layers over each other, apart by at least half a collision margin
    end = [250, 501]
    assert np.all(d["layer_gap"][end] < 0.02) and np.all(d["layer_gap"][end] > 0.0015)
    assert np.all(np.isfinite(d["slip"])) and d["slip"].max() > 0
    assert summary["num_frames"] == 502 and summary["layer_crossings"] == 0
    for key in ("stretch_max_abs", "fixed_end_offset_max_m", "layer_gap_min_m", "slip_max_m", "redraws_by_reason"):
        assert key in summary


def test_sigkill_then_rerun_ends_identical(tmp_path):
    args = [*FAST_STRIP, "num_trajectories=3", "shard_size=1", "seed=2"]
    ref, out = tmp_path / "ref.h5", tmp_path / "k.h5"
    run_synth([*args, f"out={ref}", "workers=1"])
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        [sys.executable, "-m", "synth", *args, f"out={out}", "workers=2"],
        cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    t0 = time.time()
    while proc.poll() is None and time.time() - t0 < 120 and not (Path(str(out) + ".parts") / "shard-00000.h5").exists():
        time.sleep(0.02)
    assert proc.poll() is None
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not out.exists()
    run_synth([*args, f"out={out}", "workers=1"])
    assert sha(out) == sha(ref)


def test_backgrounds_mix_pictures_from_the_named_folder_else_bundled_photos_with_procedural(tmp_path):
    bg = tmp_path / "bg"
    (bg / "sub").mkdir(parents=True)
    rng = np.random.default_rng(0)
    for name in ("a.png", "sub/b.jpg"):
        cv2.imwrite(str(bg / name), rng.integers(0, 255, (80, 120, 3), dtype=np.uint8))
    (bg / "notes.txt").write_text("not a picture")
    out = tmp_path / "bg.h5"
    r = run_synth([*PICTURES, "num_trajectories=1", f"backgrounds_dir={bg}", "dataset.photo_probability=1", f"out={out}"])
    assert "2 background pictures" in r.stderr
    with open_checked(out, kind="strip") as f:
        assert json.loads(f.attrs["backgrounds"]) == ["a.png", "sub/b.jpg"]
        assert set(f["params/background_kind"][:]) == {0.0}
        assert set(f["params/background_index"][:]) == {0.0, 1.0}
    r = run_synth([*PICTURES, "num_trajectories=1", f"out={tmp_path / 'p.h5'}"])  # default: bundled photos, half the frames
    assert "bundled photographs" in r.stderr
    with open_checked(tmp_path / "p.h5", kind="strip") as f:
        names = json.loads(f.attrs["backgrounds"])
        assert names == [f"skimage.data.{n}" for n in appearance.SAMPLE_PHOTOS]
        kind, index = f["params/background_kind"][:], f["params/background_index"][:]
        assert 0.0 in kind and (kind > 0).any()  # both pictures and procedural ones
        assert set(index[kind == 0]) <= set(map(float, range(len(names)))) and set(index[kind > 0]) == {-1.0}
    r = run_synth([*PICTURES, "num_trajectories=1", "dataset.photo_probability=0", f"out={tmp_path / 'q.h5'}"])
    assert "procedural backgrounds" in r.stderr
    with open_checked(tmp_path / "q.h5", kind="strip") as f:
        assert (f["params/background_kind"][:] > 0).all() and json.loads(f.attrs["backgrounds"]) == []
    bad = run_synth([*PICTURES, f"backgrounds_dir={tmp_path / 'nope'}", f"out={tmp_path / 'n.h5'}"], check=False)
    assert bad.returncode != 0 and "backgrounds_dir" in bad.stderr and not (tmp_path / "n.h5.parts").exists()
    bad = run_synth([*PICTURES, "dataset.photo_probability=1.5", f"out={tmp_path / 'n.h5'}"], check=False)
    assert bad.returncode != 0 and "photo_probability" in bad.stderr


def _fake_strip_file(path: Path, trajectories: int, frames: int = 3) -> None:
    n = trajectories * frames
    with h5py.File(path, "w") as f:
        f.create_dataset("rgb", data=np.zeros((n, 4, 4, 3), np.uint8))
        f.create_dataset("mask", data=np.zeros((n, 4, 4), np.uint8))
        f.create_dataset("midline", data=np.zeros((n, 241, 3), np.float32))
        f.create_dataset("path_type", data=np.repeat(np.arange(trajectories) % 4, frames).astype(np.uint8))
        f.create_dataset("trajectory", data=np.repeat(np.arange(trajectories), frames).astype(np.int32))
        f.create_dataset("frame", data=np.tile(np.arange(frames), trajectories).astype(np.int16))
        f.create_dataset("camera_pose", data=np.broadcast_to(np.eye(4, dtype=np.float32), (n, 4, 4)))
        f.create_dataset("camera_intrinsics", data=np.ones((n, 4), np.float32))
        f.create_dataset("seed", data=np.zeros(n, np.int64))
        f.attrs.update(schema_version=1, dataset="strip", frames_per_trajectory=frames, fps=60.0, path_types="{}")
        f.attrs.update(config="", generator="test")
        f.attrs["config_hash"] = f"fake{trajectories}"


def test_split_is_by_trajectory_and_stratified_on_path_type(tmp_path):
    path = tmp_path / "fake.h5"
    _fake_strip_file(path, 40)
    split = make_split(path)
    with h5py.File(path) as f:
        traj, pt = f["trajectory"][:], f["path_type"][:]
    sets = {k: set(traj[v]) for k, v in split.items()}
    assert not (sets["train"] & sets["test"]) and not (sets["train"] & sets["val"]) and not (sets["val"] & sets["test"])
    assert sum(len(v) for v in split.values()) == len(traj)
    assert len(sets["test"]) == 8 and all(np.sum(pt[split["test"]] == k) == 2 * 3 for k in range(4))
    assert all(len(v) % 3 == 0 for v in split.values())  # whole trajectories only
    np.testing.assert_array_equal(load_split(path)["test"], split["test"])
    doc = json.loads(Path(str(path) + ".split.json").read_text())
    assert doc["unit"] == "trajectory" and sorted(doc["test_trajectories"]) == sorted(sets["test"])


def test_reader_returns_frames_of_the_split(strip2, tiny_hanging):
    from datasets.strip import StripDataset

    ds = StripDataset(strip2)
    item = ds[260]
    assert item["rgb"].shape == (224, 224, 3) and item["midline"].shape == (241, 3)
    assert int(item["trajectory"]) == 1 and int(item["frame"]) == 9 and int(item["index"]) == 260
    with h5py.File(strip2) as f:  # the per-row fields held in memory are the file's row, as a copy
        for k in ("rgb", "mask", "midline", "camera_pose", "camera_intrinsics", "path_type", "trajectory", "frame"):
            assert np.array_equal(item[k].numpy(), f[k][260]), k
    item["midline"] += 1.0
    assert np.array_equal(ds[260]["midline"].numpy(), h5py.File(strip2)["midline"][260])
    assert pickle.loads(pickle.dumps(ds))._small is None  # a DataLoader worker reads its own
    train = StripDataset(strip2, split="train")
    assert len(train) == 502  # two trajectories, one per path type: both stay in train
    with pytest.raises(ValueError, match="split"):
        StripDataset(strip2, split="holdout")
    with pytest.raises(ValueError, match="not a readable HDF5"):
        StripDataset(ROOT / "tests" / "conftest.py")
    with pytest.raises(ValueError, match="is a hanging dataset, expected a strip dataset"):
        StripDataset(tiny_hanging)


def test_preview_draws_the_grid_and_projected_labels(strip2, tmp_path):
    from synth.preview import main

    out = tmp_path / "p.png"
    assert main([str(strip2), f"out={out}", "n=8"]) == 0
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] > 600


def test_tiny_renderer_row_shift_makes_the_table_plane_exact():
    """Backprojected table pixels lie on the table plane within 50 um (without the shift of
    `pipelines.geometry.TINY_RENDERER_ROW_SHIFT` they were off by 0.5-2.5 mm)."""
    from pipelines.geometry import backproject
    from synth.scenes import strip

    cfg = strip.plain(compose_synth(["dataset=strip"]).dataset)
    td = strip.sample_trajectory(cfg, 0, np.random.default_rng(0))
    world = strip.StripWorld(cfg, td)
    try:
        fd = strip.sample_frame(cfg, td, 0, 0, [])
        centre = np.array([td.params["strip_length"] / 2, 0, 0])
        pose = strip.look_at_pose(strip.spherical(centre, 0.6, 35.0, 60.0), centre)
        intr = strip.frame_intrinsics(cfg, 50.0)
        _, depth = world.render(pose, intr, fd)
    finally:
        world.close()
    pts = backproject(depth, intr) @ pose[:3, :3].T + pose[:3, 3]
    z = pts[..., 2][depth < cfg.camera.far * 0.999]
    table = z[z < -strip.TABLE_DEPTH + 2e-4]
    assert len(table) > 0.5 * z.size
    np.testing.assert_allclose(table, -strip.TABLE_DEPTH, atol=5e-5)


def test_bad_values_name_the_key(tmp_path):
    cfg = compose_synth(["dataset=strip"])
    check(cfg)
    for override, key in [
        ("dataset.cloth.visual_nodes=[240,3]", "visual_nodes"),
        ("dataset.sim.move_frames=251", "move_frames"),
        ("dataset.fold.path_types=[zigzag]", "path_types"),
        ("dataset.table.hidden_probability=1.5", "hidden_probability"),
        ("num_trajectories=0", "num_trajectories"),
        (f"backgrounds_dir={tmp_path / 'missing'}", "backgrounds_dir"),
    ]:
        with pytest.raises(ConfigError, match=key):
            check(compose_synth(["dataset=strip", override]))
