"""Compose the real train configs and run them on CPU (fast_dev_run and short fits)."""

import json
from pathlib import Path

import pytest
import torch
from hydra.utils import instantiate

from tests.conftest import CONFIGS, compose_train

EXPERIMENTS = sorted(p.stem for p in (CONFIGS / "experiment").glob("hangnet_*.yaml"))  # FoldNet: tests/test_foldnet_train.py


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_experiment_instantiates(experiment, tiny_train_data, tmp_path):
    cfg = compose_train([f"experiment={experiment}", f"data.path={tiny_train_data}", f"output_dir={tmp_path}"])
    assert cfg.model.lr == 1e-4 and cfg.data.batch_size == 32 and cfg.trainer.max_epochs == 10
    model = instantiate(cfg.model)
    assert model.net.head == experiment.removeprefix("hangnet_")
    instantiate(cfg.data)
    for c in cfg.callbacks.values():
        instantiate(c)
    instantiate(cfg.logger)


@pytest.mark.parametrize("trainer", ["cpu", "gpu", "ddp"])
def test_every_trainer_config_composes(trainer):
    cfg = compose_train([f"trainer={trainer}"])
    assert cfg.trainer._target_ == "lightning.Trainer"
    if trainer == "ddp":
        assert cfg.trainer.strategy == "ddp" and cfg.trainer.accelerator == "gpu"


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_fast_dev_run_on_cpu(experiment, tiny_train_data, tmp_path):
    from train import train

    cfg = compose_train([f"experiment={experiment}", f"data.path={tiny_train_data}", f"output_dir={tmp_path}",
                         "data.num_workers=0", "+trainer.fast_dev_run=true", "target_step=25"])  # fmt: skip
    result = train(cfg)
    assert json.loads((tmp_path / "metrics.json").read_text())["run_name"] == cfg.run_name
    assert "test/loss" in result["metrics"]


def test_bad_target_step_is_refused(tiny_train_data, tmp_path):
    from train import train

    with pytest.raises(ValueError, match="target_step"):
        train(compose_train(["experiment=hangnet_regression", "target_step=51", f"output_dir={tmp_path}"]))


def _fit(data, out, epochs, resume=False):
    from train import train

    over = ["experiment=hangnet_classification", f"data.path={data}", f"output_dir={out}", "data.num_workers=0",
            "data.batch_size=4", f"trainer.max_epochs={epochs}", "test=false", "trainer.enable_progress_bar=false"]  # fmt: skip
    if resume:
        over.append("ckpt_path=last")
    return train(compose_train(over))


def test_resumed_run_ends_with_the_same_metrics_and_weights(tiny_train_data, tmp_path):
    full = _fit(tiny_train_data, tmp_path / "full", 2)
    _fit(tiny_train_data, tmp_path / "cut", 1)  # stands for a run killed after epoch 1
    resumed = _fit(tiny_train_data, tmp_path / "cut", 2, resume=True)
    assert resumed["metrics"]["val/loss"] == full["metrics"]["val/loss"]
    a = torch.load(tmp_path / "full" / "checkpoints" / "last.ckpt", weights_only=False)["state_dict"]
    b = torch.load(tmp_path / "cut" / "checkpoints" / "last.ckpt", weights_only=False)["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert Path(tmp_path / "full" / "tensorboard").exists()
