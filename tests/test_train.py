"""Compose the real train configs and run them on CPU (fast_dev_run and short fits)."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import lightning as L
import pytest
import torch
from hydra.utils import instantiate

from tests.conftest import CONFIGS, ROOT, compose_train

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


def _fit(data, out, epochs, resume=False, workers=0):
    from train import train

    over = ["experiment=hangnet_classification", f"data.path={data}", f"output_dir={out}", f"data.num_workers={workers}",
            "data.batch_size=4", f"trainer.max_epochs={epochs}", "test=false", "trainer.enable_progress_bar=false"]  # fmt: skip
    if resume:
        over.append("ckpt_path=last")
    return train(compose_train(over))


@pytest.mark.parametrize("workers", [0, 1])
def test_resumed_run_ends_with_the_same_metrics_and_weights(tiny_train_data, tmp_path, workers, caplog):
    import logging

    caplog.set_level(logging.INFO, logger="train")
    caplog.set_level(logging.INFO, logger="lightning.pytorch.utilities.rank_zero")
    full = _fit(tiny_train_data, tmp_path / "full", 2, workers=workers)
    assert not [r for r in caplog.records if "litlogger" in r.getMessage()]  # Lightning's advert filtered
    epochs = [r.getMessage() for r in caplog.records if r.getMessage().startswith("epoch ")]
    assert [e.split(":")[0] for e in epochs] == ["epoch 1/2", "epoch 2/2"] and "val/loss" in epochs[-1]  # one line per epoch, bar off
    assert all(e.count("train/loss ") == 1 for e in epochs)  # the epoch mean, not also the last step's
    _fit(tiny_train_data, tmp_path / "cut", 1, workers=workers)  # stands for a run killed after epoch 1
    resumed = _fit(tiny_train_data, tmp_path / "cut", 2, resume=True, workers=workers)
    assert resumed["metrics"]["val/loss"] == full["metrics"]["val/loss"]
    a = torch.load(tmp_path / "full" / "checkpoints" / "last.ckpt", weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "cut" / "checkpoints" / "last.ckpt", weights_only=True)["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert Path(tmp_path / "full" / "tensorboard").exists()


class SigtermAtEpoch(L.Callback):
    """Sends its own process SIGTERM when epoch ``epoch`` starts (a scheduler stopping the job)."""

    def __init__(self, epoch: int = 1):
        self.epoch = epoch

    def on_train_epoch_start(self, trainer, pl_module):
        if trainer.current_epoch == self.epoch:
            os.kill(os.getpid(), signal.SIGTERM)


def _train_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "train.py", *args], cwd=ROOT, capture_output=True, text=True, timeout=600)


def test_sigterm_exits_non_zero_without_metrics_and_keeps_the_last_finished_epoch(tiny_train_data, tmp_path):
    run = tmp_path / "run"
    r = _train_cli("experiment=hangnet_classification", f"data.path={tiny_train_data}", f"output_dir={run}", "data.num_workers=0",
                   "data.batch_size=4", "trainer.max_epochs=3", "test=false", "trainer.enable_progress_bar=false",
                   "+callbacks.sigterm._target_=tests.test_train.SigtermAtEpoch")  # fmt: skip
    assert r.returncode == 143, r.stderr[-3000:]
    assert not (run / "metrics.json").exists() and "resume with ckpt_path=last" in r.stderr + r.stdout
    assert torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)["epoch"] == 0


def test_a_run_that_fails_before_training_leaves_no_output_folder(tmp_path):
    r = _train_cli("experiment=hangnet_classification", f"data.path={tmp_path / 'missing.h5'}", f"output_dir={tmp_path / 'run'}")
    assert r.returncode != 0 and "missing.h5" in r.stderr
    assert not (tmp_path / "run").exists()


def test_resuming_from_a_checkpoint_that_carries_code_does_not_run_it(tiny_train_data, tmp_path):
    marker = tmp_path / "ran"

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    (tmp_path / "run" / "checkpoints").mkdir(parents=True)
    torch.save({"state_dict": {}, "epoch": Payload()}, tmp_path / "run" / "checkpoints" / "last.ckpt")
    with pytest.raises(Exception, match="weights_only|Weights only"):
        _fit(tiny_train_data, tmp_path / "run", 1, resume=True)
    assert not marker.exists()


@pytest.mark.slow
def test_ddp_on_two_cpu_processes_reduces_validation_writes_once_and_resumes(tiny_train_data, tmp_path):
    """``trainer=ddp trainer.devices=2 trainer.accelerator=cpu`` (gloo): two processes, each a
    half of every global batch of 8. The logged val/loss is the mean over both ranks' batches:
    the best checkpoint validated again in one process gives it back, within the difference
    the DistributedSampler makes by padding the val split to an even count (one example twice,
    at most a 1/len(val) share of the mean). Against a one-process run with the same global
    batch only closeness is asked: the two ranks draw their own shuffles, so the weights
    differ after the first step."""
    from hydra.utils import instantiate
    from lightning import Trainer

    out = tmp_path / "ddp"
    common = ["experiment=hangnet_classification", f"data.path={tiny_train_data}", "data.num_workers=0", "test=false",
              "trainer.enable_progress_bar=false", "trainer.max_epochs=2"]  # fmt: skip
    base = [*common, "data.batch_size=4", f"output_dir={out}", "trainer=ddp", "trainer.devices=2", "trainer.accelerator=cpu"]
    r = _train_cli(*base)
    assert r.returncode == 0, r.stderr[-3000:]
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["best.ckpt", "last.ckpt"]  # written once, by rank 0
    m = json.loads((out / "metrics.json").read_text())["metrics"]  # the last epoch's, as train.py writes them
    assert {"val/loss", "val/f1_fell"} <= set(m)
    # the last epoch's weights validated in one process give back the val/loss logged under DDP
    cfg = compose_train([*common, "data.batch_size=8", f"output_dir={tmp_path / 'check'}"])
    model, dm = instantiate(cfg.model, _convert_="all"), instantiate(cfg.data)
    model.load_state_dict(torch.load(out / "checkpoints" / "last.ckpt", weights_only=True)["state_dict"])
    again = Trainer(accelerator="cpu", devices=1, logger=False, enable_progress_bar=False).validate(model, datamodule=dm, verbose=False)
    n_val = len(dm.split["val"])
    assert again[0]["val/loss"] == pytest.approx(m["val/loss"], rel=1.0 / n_val)
    # resume: a third epoch from last.ckpt, under DDP
    r = _train_cli(*[a if not a.startswith("trainer.max_epochs") else "trainer.max_epochs=3" for a in base], "ckpt_path=last")
    assert r.returncode == 0, r.stderr[-3000:]
    assert torch.load(out / "checkpoints" / "last.ckpt", weights_only=True)["epoch"] == 2
    one = _train_cli(*common, "data.batch_size=8", f"output_dir={tmp_path / 'one'}")
    assert one.returncode == 0, one.stderr[-3000:]
    m1 = json.loads((tmp_path / "one" / "metrics.json").read_text())["metrics"]
    assert abs(m1["val/loss"] - m["val/loss"]) < 0.5 * max(m1["val/loss"], m["val/loss"])
