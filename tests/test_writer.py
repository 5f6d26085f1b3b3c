"""The writer: schema, determinism across worker counts, SIGKILL resume, refusals, multirun."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from datasets.schema import open_checked, validate_hanging
from synth.scenes.hanging import PARAM_NAMES
from tests.conftest import FAST, ROOT, run_synth

BASE = ["num_examples=4", "shard_size=2", "seed=9", *FAST]


def sha(path: Path) -> str:
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def same_bytes_for_one_and_two_workers(args: list[str], tmp_path: Path) -> Path:
    """Render ``args`` with workers=1 and workers=2; assert identical files; return the first."""
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    run_synth([*args, f"out={a}", "workers=1"])
    run_synth([*args, f"out={b}", "workers=2"])
    assert sha(a) == sha(b)
    return a


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "ref.h5"
    run_synth([*BASE, f"out={out}", "workers=1"])
    return out


def test_schema_is_as_published(tiny_hanging):
    with open_checked(tiny_hanging) as f:
        n = 6
        assert f["depth"].shape == (n, 240, 320) and f["depth"].dtype == np.float32
        assert f["com_trajectory"].shape == (n, 51, 3) and f["com_trajectory"].dtype == np.float32
        assert f["fell"].dtype == np.uint8 and f["grasp_vertex"].dtype == np.int32
        assert f["grasp_position"].shape == (n, 3) and f["grasp_position"].dtype == np.float32
        assert f["seed"].dtype == np.int64
        assert sorted(f["params"]) == sorted(PARAM_NAMES)
        assert all(f["params"][p].dtype == np.float32 and f["params"][p].shape == (n,) for p in PARAM_NAMES)
        assert f.attrs["schema_version"] == 1
        assert tuple(f.attrs["camera_intrinsics"]) == (288.6, 288.6, 160.0, 120.0, 320.0, 240.0)
        pose = np.asarray(f.attrs["camera_pose"])
        assert pose.shape == (4, 4) and np.allclose(pose[:3, 3], [0.864, 1.036, 0.873])
        assert f.attrs["t_floor"] == pytest.approx(0.81) and f.attrs["fps"] == 24
        cfg = yaml.safe_load(f.attrs["config"])
        assert cfg["num_examples"] == 6 and cfg["dataset"]["name"] == "hanging" and "workers" not in cfg
        assert "laundrylab" in f.attrs["generator"]
        summary = json.loads(f.attrs["summary"])
        assert summary["num_examples"] == 6 and 0 <= summary["hanged_fraction"] <= 1
        assert f.attrs["summary_hanged_fraction"] == summary["hanged_fraction"]
        depth = f["depth"][:]
        assert np.isfinite(depth).all() and depth.max() == 100.0 and depth.min() > 0.1
        com = f["com_trajectory"][:]
        assert np.array_equal(f["fell"][:], (com[:, -1, 2] < 0.81).astype(np.uint8))
        # row 0 is the moment of release: the held cloth is above the floor, well clear of it
        assert (com[:, 0, 2] > 0.5).all()
        assert validate_hanging(f) == []
    assert not Path(str(tiny_hanging) + ".parts").exists()
    assert Path(str(tiny_hanging) + ".split.json").exists()
    assert (Path(str(tiny_hanging) + ".logs") / "shard-00001.log").read_text().count("example ") == 3


def test_same_bytes_for_any_worker_count(reference, tmp_path):
    out = tmp_path / "w2.h5"
    run_synth([*BASE, f"out={out}", "workers=2"])
    assert sha(out) == sha(reference)


def test_rerun_of_a_complete_file_does_nothing_and_other_config_is_refused(reference):
    before = sha(reference)
    r = run_synth([*BASE, f"out={reference}"])
    assert "nothing to do" in r.stderr + r.stdout
    r = run_synth([*BASE, f"out={reference}", "seed=10"], check=False)
    assert r.returncode != 0 and "overwrite=true" in r.stderr
    assert sha(reference) == before


def test_overwrite_replaces_and_stale_parts_of_another_config_are_refused(tmp_path):
    out = tmp_path / "o.h5"
    parts = Path(str(out) + ".parts")
    parts.mkdir()
    (parts / "manifest.json").write_text(json.dumps({"config_hash": "0123456789abcdef"}))
    r = run_synth([*BASE, f"out={out}"], check=False)
    assert r.returncode != 0 and "another configuration" in r.stderr and not out.exists()
    run_synth([*BASE, f"out={out}", "overwrite=true", "num_examples=2"])
    with h5py.File(out) as f:
        assert f["depth"].shape[0] == 2


def test_sigkill_at_any_moment_then_rerun_ends_identical(reference, tmp_path):
    out = tmp_path / "k.h5"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    # kill once right after the first shard is committed, once in the middle of writing a
    # shard (its .tmp exists); a fixed delay let the resumed run finish first on an idle machine
    killed_running = []
    parts = Path(str(out) + ".parts")
    for trigger in ("shard", "tmp"):
        cmd = [sys.executable, "-m", "synth", *BASE, f"out={out}", "workers=2"]
        proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        t0 = time.time()
        while proc.poll() is None and time.time() - t0 < 120:
            if trigger == "shard" and (parts / "shard-00000.h5").exists():
                break
            if trigger == "tmp" and parts.exists() and any(parts.glob("shard-*.h5.tmp")):
                break
            time.sleep(0.01)
        killed_running.append(proc.poll() is None)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert all(killed_running)
    assert not out.exists()
    r = run_synth([*BASE, f"out={out}", "workers=1"])
    assert sha(out) == sha(reference), r.stderr


def multirun_then_merge(args: list[str], out: Path, launcher: str, shards: int) -> Path:
    """``python -m synth -m`` with two jobs through ``launcher`` (merge=false), then
    ``python -m synth.merge``; returns the merged file."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "synth", "-m", f"hydra/launcher={launcher}", *args, f"out={out}", "job=0,1", "num_jobs=2", "merge=false"]
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    assert not out.exists() and len(list(Path(str(out) + ".parts").glob("shard-*.h5"))) == shards
    r = subprocess.run([sys.executable, "-m", "synth.merge", str(out)], cwd=ROOT, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return out


@pytest.mark.parametrize("launcher", ["joblib", "submitit_local"])
def test_multirun_jobs_then_merge_equal_a_single_run(reference, tmp_path, launcher):
    assert sha(multirun_then_merge(BASE, tmp_path / "m.h5", launcher, 2)) == sha(reference)


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["joblib", "submitit_local"])
def test_the_strip_set_through_a_launcher_then_merge_equals_a_single_run(tmp_path, launcher):
    """The strip scene runs each trajectory in a forkserver child: under the joblib launcher
    (loky workers, whose default start method a forkserver child cannot set up) its workers
    crashed and the pool respawned them for ever."""
    from tests.conftest import TINY_STRIP

    args = [a for a in TINY_STRIP if not a.startswith("num_trajectories")] + ["num_trajectories=4", "shard_size=2"]
    single = tmp_path / "single.h5"
    run_synth([*args, f"out={single}", "workers=1"])
    assert sha(multirun_then_merge(args, tmp_path / "m.h5", launcher, 2)) == sha(single)


def test_merge_refuses_when_a_shard_is_missing(tmp_path):
    out = tmp_path / "p.h5"
    run_synth([*BASE, f"out={out}", "job=0", "num_jobs=2"])
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-m", "synth.merge", str(out)], cwd=ROOT, env=env, capture_output=True, text=True)
    assert r.returncode != 0 and "not committed" in r.stderr and not out.exists()


def test_physics_failures_are_redrawn_deterministically_and_counted(tmp_path):
    # A floor tolerance below the cloth's resting height turns every fall into a "failure".
    args = ["num_examples=3", "shard_size=3", "seed=2", *FAST, "dataset.checks.floor_tolerance=-0.02"]
    a = same_bytes_for_one_and_two_workers(args, tmp_path)
    with h5py.File(a) as f:
        summary = json.loads(f.attrs["summary"])
        assert summary["redraws_by_reason"].get("below_floor", 0) > 0
        assert (f["fell"][:] == 0).all()  # only draws that stayed up survived
        assert f["diagnostics/attempts"][:].max() > 1


def test_validation_catches_labels_that_disagree(tiny_hanging, tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(Path(tiny_hanging).read_bytes())
    with h5py.File(bad, "r+") as f:
        f["fell"][0] = 1 - f["fell"][0]
        f["com_trajectory"][1, 5, 0] = np.nan
    with h5py.File(bad) as f:
        problems = " ".join(validate_hanging(f, str(bad)))
    assert "fell disagrees" in problems and "NaN" in problems


def test_self_collision_runs_one_process_per_example_and_stays_deterministic(tmp_path):
    # self-collision leaks state between runs of one process (measured): the writer isolates
    # every example in a fresh forkserver child, so worker count and order do not matter.
    same_bytes_for_one_and_two_workers(["num_examples=3", "shard_size=3", "seed=4", *FAST, "dataset.cloth.self_collision=true"], tmp_path)


@pytest.mark.slow
def test_sigkill_at_many_moments_including_the_merge(reference, tmp_path):
    out = tmp_path / "many.h5"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for delay in (0.3, 0.8, 1.6, 2.4, 3.2, 4.0, 4.6, 5.2):
        if out.exists():
            break
        proc = subprocess.Popen(
            [sys.executable, "-m", "synth", *BASE, f"out={out}", "workers=2"],
            cwd=ROOT,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        time.sleep(delay)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        assert not out.exists() or sha(out) == sha(reference)
    run_synth([*BASE, f"out={out}", "workers=1"])
    assert sha(out) == sha(reference)


def test_randomized_preset_draws_and_stores_every_parameter(tiny_randomized, tiny_hanging):
    from tests.conftest import compose_synth

    cfg = compose_synth(["preset=randomized"]).dataset
    bounds = {
        "cloth_side": cfg.cloth.side,
        "cloth_mass": cfg.cloth.mass,
        "cloth_stiffness": cfg.cloth.stiffness,
        "cloth_bending": cfg.cloth.bending,
        "cloth_damping": cfg.cloth.damping,
        "cloth_friction": cfg.cloth.friction,
        "hanger_friction": cfg.hanger.friction,
        "hanger_yaw": cfg.hanger.yaw,
        "camera_dx": cfg.camera.dx,
        "sensor_noise_scale": cfg.sensor.noise_scale,
        "sensor_grazing_deg": cfg.sensor.grazing_deg,
    }
    with h5py.File(tiny_randomized) as f, h5py.File(tiny_hanging) as g:
        for name, d in bounds.items():
            v = f["params"][name][:]
            assert len(np.unique(v)) == len(v), name  # drawn per example
            assert (v >= np.float32(d.low)).all() and (v <= np.float32(d.high)).all(), name
            assert (g["params"][name][:] == np.float32(d.mean)).all(), name  # thesis: nominal
        assert (f["params/sensor_enabled"][:] == 1).all() and (g["params/sensor_enabled"][:] == 0).all()
        # the sensor model drops pixels on the cloth and rack: more far-clip pixels than without
        assert validate_hanging(f) == []


def test_slurm_and_joblib_launcher_configs_compose():
    from hydra import compose, initialize_config_dir

    from tests.conftest import CONFIGS

    with initialize_config_dir(config_dir=str(CONFIGS), version_base="1.3"):
        slurm = compose(config_name="synth", overrides=["hydra/launcher=slurm"], return_hydra_config=True)
        local = compose(config_name="synth", return_hydra_config=True)
    assert "SlurmLauncher" in slurm.hydra.launcher._target_ and slurm.hydra.launcher.cpus_per_task == 1
    assert "JoblibLauncher" in local.hydra.launcher._target_


@pytest.mark.slow
def test_done_when_24_examples_identical_for_workers_1_and_2(tmp_path):
    same_bytes_for_one_and_two_workers(["num_examples=24", "seed=3", "progress=false"], tmp_path)
