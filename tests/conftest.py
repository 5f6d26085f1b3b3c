"""Fixtures that compose the real Hydra configs and make their own tiny data."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

from synth.config import register

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
register()

#: Overrides that make a hanging example cheap (shorter hold) without changing its nature.
FAST = ["dataset.sim.settle_max_time=1.0", "dataset.sim.settle_min_time=0.3", "progress=false"]


def compose_synth(overrides: list[str] | None = None) -> DictConfig:
    with initialize_config_dir(config_dir=str(CONFIGS), version_base="1.3"):
        return compose(config_name="synth", overrides=overrides or [])


def compose_evaluate(task: str, out, *overrides: str) -> DictConfig:
    """The real evaluate config for ``task`` writing to ``out``, with test name and label."""
    from evaluation.config import register as register_evaluate

    register_evaluate()
    with initialize_config_dir(config_dir=str(CONFIGS), version_base="1.3"):
        return compose(config_name="evaluate", overrides=[f"task={task}", f"out={out}", "name=t", "label=test", *overrides])


def run_synth(args: list[str], check: bool = True, **kw) -> subprocess.CompletedProcess:
    """`python -m synth ARGS` in a subprocess, from the repository root."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-m", "synth", *args], cwd=ROOT, env=env, capture_output=True, text=True, **kw)
    if check and r.returncode != 0:
        raise AssertionError(f"python -m synth {' '.join(args)} failed ({r.returncode}):\n{r.stderr[-3000:]}")
    return r


@pytest.fixture(scope="session")
def tiny_hanging(tmp_path_factory) -> Path:
    """A 6-example hanging file made by the real CLI (thesis preset, shortened hold)."""
    out = tmp_path_factory.mktemp("data") / "tiny.h5"
    run_synth(["num_examples=6", "shard_size=3", "seed=5", f"out={out}", *FAST])
    return out


@pytest.fixture(scope="session")
def tiny_randomized(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data") / "tiny_dr.h5"
    run_synth(["num_examples=4", "shard_size=2", "seed=7", "preset=randomized", f"out={out}", *FAST])
    return out


def compose_train(overrides: list[str] | None = None) -> DictConfig:
    from models.config import register as register_train

    register_train()
    with initialize_config_dir(config_dir=str(CONFIGS), version_base="1.3"):
        return compose(config_name="train", overrides=overrides or [])


@pytest.fixture(scope="session")
def tiny_train_data(tmp_path_factory) -> Path:
    """16 hanging examples with both labels present, for training tests."""
    out = tmp_path_factory.mktemp("data") / "train16.h5"
    run_synth(["num_examples=16", "shard_size=8", "seed=1", f"out={out}", "workers=2", *FAST])
    return out


#: A small strip file: 16 short trajectories (4 per path type, so the trajectory-level split has
#: train, val and test), 64 x 64 frames, on PyBullet's strip: the FoldNet tests that read it need
#: frames and labels, not the default MuJoCo strip's physics, at a third of its CPU.
TINY_STRIP = ["dataset=strip", "dataset.cloth.engine=pybullet", "dataset.sim.frames=31", "dataset.sim.move_frames=28",
              "dataset.sim.steps_per_frame=64",
              "dataset.camera.width=64", "dataset.camera.height=64", "num_trajectories=16", "seed=3", "progress=false"]  # fmt: skip


@pytest.fixture(scope="session")
def tiny_strip(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data") / "strip16.h5"
    run_synth([*TINY_STRIP, f"out={out}", "workers=2"])
    return out
