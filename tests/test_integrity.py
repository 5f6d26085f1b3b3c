"""Checkpoint integrity and safe outputs: the export never removes what is not a previous export
(item 1), a checkpoint carries a content hash of its weights that every load verifies (item 5),
and train.py checks ``ckpt_path`` before fitting and leaves no output folder after a failure
that produced nothing (item 8)."""

from __future__ import annotations

import json
import logging
import subprocess
import sys
from pathlib import Path

import lightning as L
import numpy as np
import pytest
import torch

from models.foldnet import FoldNet
from models.hangnet import HangNet
from models.lit_foldnet import FoldNetModule
from models.lit_hangnet import HangNetModule
from tests.conftest import ROOT, compose_train


def _lightning_ckpt(module: L.LightningModule, batch: dict, path: Path) -> Path:
    """One training step of ``module`` on ``batch``, saved as Lightning saves train.py's checkpoints."""
    trainer = L.Trainer(max_steps=1, accelerator="cpu", devices=1, logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False)  # fmt: skip
    trainer.fit(module, train_dataloaders=torch.utils.data.DataLoader([batch], batch_size=None))
    path.parent.mkdir(parents=True, exist_ok=True)
    trainer.save_checkpoint(path)
    return path


def _hang_batch(n: int = 2) -> dict:
    g = torch.Generator().manual_seed(0)
    depth = torch.full((n, 240, 320), 100.0)
    depth[:, 60:200, 100:220] = 1.0 + torch.rand(n, 1, 1, generator=g)
    return {"depth": depth, "fell": torch.tensor([0.0, 1.0])[:n], "com_trajectory": torch.zeros(n, 51, 3)}


@pytest.fixture(scope="module")
def ckpts(tmp_path_factory) -> dict[str, Path]:
    """Lightning checkpoints as train.py writes them (runs/<run>/checkpoints/best.ckpt): HangNet
    classification and regression, and FoldNet (32 px, channels_last)."""
    root = tmp_path_factory.mktemp("runs")
    torch.manual_seed(0)
    out = {
        "classification": _lightning_ckpt(HangNetModule(HangNet("classification")), _hang_batch(),
                                          root / "cls" / "checkpoints" / "best.ckpt"),
        "regression": _lightning_ckpt(HangNetModule(HangNet("regression"), target_step=25), _hang_batch(),
                                      root / "reg" / "checkpoints" / "best.ckpt"),
    }  # fmt: skip
    fold = {"rgb": torch.randint(0, 255, (2, 32, 32, 3), dtype=torch.uint8), "midline": torch.zeros(2, 241, 3)}
    out["foldnet"] = _lightning_ckpt(FoldNetModule(FoldNet(input_size=32)), fold, root / "fold" / "checkpoints" / "best.ckpt")
    return out


def _flip(src: Path, dst: Path, name: str, n: int = 64) -> torch.Tensor:
    """Copy ``src`` to ``dst`` with ``n`` bytes flipped inside the stored bytes of tensor
    ``name`` (a 2-D, contiguous weight): the third byte of n float32s, mantissa bits only, so
    the weights stay finite (a corruption no range check sees). Returns the original tensor."""
    t = torch.load(src, map_location="cpu", weights_only=True)["state_dict"][name]
    raw = t.contiguous().numpy().tobytes()
    data = bytearray(src.read_bytes())
    at = data.find(raw)  # torch.save stores a tensor's storage uncompressed in its zip
    assert at >= 0 and data.find(raw, at + 1) < 0
    start = at + (len(raw) // 2) // 4 * 4
    for k in range(n):
        data[start + 4 * k + 2] ^= 0x7F
    dst.write_bytes(bytes(data))
    return t


# ---- item 5: the content hash ----------------------------------------------------------------


def test_a_checkpoint_records_a_hash_of_its_weights_and_a_flipped_byte_is_refused_naming_the_file(ckpts, tmp_path):
    from export import export
    from pipelines.fold import StripStateEstimator
    from pipelines.hang import HangPredictor

    good = HangPredictor.from_checkpoint(ckpts["classification"])  # unmodified: loads
    bad = tmp_path / "flipped.ckpt"
    orig = _flip(ckpts["classification"], bad, _big_linear(ckpts["classification"]))
    changed = torch.load(bad, weights_only=True)["state_dict"]
    assert all(torch.isfinite(v).all() for v in changed.values() if v.is_floating_point())  # no NaN for a range check to see
    assert sum(int((a != b).sum()) for a, b in zip(changed.values(), torch.load(ckpts["classification"], weights_only=True)
                                                       ["state_dict"].values()) if a.shape == b.shape) >= 1  # fmt: skip
    assert orig.numel() > 64
    with pytest.raises(ValueError, match=f"{bad}.*(hash|SHA-256)"):
        HangPredictor.from_checkpoint(bad)
    with pytest.raises(ValueError, match=f"{bad}.*(hash|SHA-256)"):
        export(bad, tmp_path / "exp")
    assert not (tmp_path / "exp").exists()
    assert good.predict(_hang_batch(1)["depth"].numpy()[0]) >= 0

    StripStateEstimator.from_checkpoint(ckpts["foldnet"])  # channels_last weights: the hash is of the logical tensor
    bad_fold = tmp_path / "flipped_fold.ckpt"
    _flip(ckpts["foldnet"], bad_fold, "net.head.3.weight")
    with pytest.raises(ValueError, match=f"{bad_fold}.*(hash|SHA-256)"):
        StripStateEstimator.from_checkpoint(bad_fold)


def _big_linear(path: Path) -> str:
    sd = torch.load(path, weights_only=True)["state_dict"]
    return max((k for k, v in sd.items() if v.ndim == 2 and v.is_contiguous()), key=lambda k: sd[k].numel())


def test_a_policy_file_records_the_hash_and_a_flipped_byte_is_refused(tmp_path):
    from models.fold_policy import FoldPolicy
    from pipelines.fold import FoldingController

    torch.manual_seed(0)
    path = tmp_path / "policy.pt"
    FoldingController(FoldPolicy(723), "ground_truth").save(path, note="test")
    FoldingController.from_file(path)
    bad = tmp_path / "flipped.pt"
    _flip(path, bad, "hidden.weight")
    with pytest.raises(ValueError, match=f"{bad}.*(hash|SHA-256)"):
        FoldingController.from_file(bad)


def test_the_hash_covers_names_dtypes_and_shapes():
    from pipelines.checkpoint import state_hash

    w = torch.arange(6, dtype=torch.float32)
    base = state_hash({"a": w, "b": torch.ones(2)})
    assert base == state_hash({"b": torch.ones(2), "a": w.clone()})  # canonical order, not insertion order
    assert base == state_hash({"a": w.reshape(2, 3).t().contiguous().t().reshape(6), "b": torch.ones(2)})  # strides do not count
    assert base != state_hash({"a2": w, "b": torch.ones(2)})
    assert base != state_hash({"a": w.reshape(2, 3), "b": torch.ones(2)})
    assert base != state_hash({"a": w.view(torch.int32), "b": torch.ones(2)})
    assert base != state_hash({"a": w, "b": torch.full((2,), 2.0)})


def test_a_checkpoint_without_a_hash_loads_with_a_warning_and_can_be_restamped(tmp_path, caplog):
    from pipelines.checkpoint import HASH_KEY, stamp_file
    from pipelines.fold import FoldingController
    from pipelines.hang import HangPredictor

    torch.manual_seed(0)
    net = HangNet("classification")
    old = tmp_path / "old.ckpt"
    torch.save({"state_dict": {f"net.{k}": v for k, v in net.state_dict().items()}, "hyper_parameters": {"head": "classification"}},
               old)  # fmt: skip
    caplog.set_level(logging.WARNING)
    HangPredictor.from_checkpoint(old)
    assert any("no content hash" in r.getMessage() and str(old) in r.getMessage() for r in caplog.records)
    for state in ("petrik", "ground_truth", "foldnet"):  # the committed policies, written before the hash: still load
        committed = ROOT / "reports" / "fold_control" / "policies" / state / "policy.pt"
        before = committed.read_bytes()
        assert FoldingController.from_file(committed).state == state
        assert committed.read_bytes() == before
    stamped = stamp_file(old, tmp_path / "stamped.ckpt")
    assert HASH_KEY in torch.load(stamped, weights_only=True) and HASH_KEY not in torch.load(old, weights_only=True)
    caplog.clear()
    HangPredictor.from_checkpoint(stamped)
    assert not [r for r in caplog.records if "no content hash" in r.getMessage()]
    bad = tmp_path / "flipped.ckpt"
    _flip(stamped, bad, _big_linear(stamped))
    with pytest.raises(ValueError, match=f"{bad}.*(hash|SHA-256)"):
        HangPredictor.from_checkpoint(bad)


# ---- item 1: what export may replace ---------------------------------------------------------


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_export_never_replaces_the_checkpoints_folder_or_one_above_it(ckpts, tmp_path, monkeypatch):
    import shutil

    from export import export

    run = tmp_path / "run"
    shutil.copytree(ckpts["classification"].parent.parent, run)
    (run / "metrics.json").write_text("{}")
    ckpt = run / "checkpoints" / "best.ckpt"
    before = _tree(tmp_path)
    for out in (run / "checkpoints", run, tmp_path):
        with pytest.raises(ValueError, match="checkpoint"):
            export(ckpt, out, formats=["onnx"])
        assert _tree(tmp_path) == before
    monkeypatch.chdir(run / "checkpoints")  # cd some_dir && python export.py ckpt=best.ckpt out=.
    with pytest.raises(ValueError, match="checkpoint"):
        export("best.ckpt", ".", formats=["onnx"])
    assert _tree(tmp_path) == before and not [p for p in tmp_path.rglob(".*") if p.name.startswith(".run") or ".tmp" in p.name]


def test_export_refuses_a_folder_that_is_not_a_previous_export_of_the_same_kind(ckpts, tmp_path):
    from export import export

    cases = {
        "notes": {"notes.txt": b"mine"},
        "no_card": {"model.onnx": b"x"},
        "foldnet_export": {"model.json": json.dumps({"model": "FoldNet"}).encode(), "model.onnx": b"x"},
        "export_plus_more": {"model.json": json.dumps({"model": "HangNet"}).encode(), "model.onnx": b"x", "data.h5": b"y"},
        "bad_card": {"model.json": b"not json", "model.onnx": b"x"},
    }
    for name, files in cases.items():
        out = tmp_path / name
        out.mkdir()
        for f, b in files.items():
            (out / f).write_bytes(b)
        with pytest.raises((FileExistsError, ValueError), match=str(out)):
            export(ckpts["classification"], out, formats=["onnx"])
        assert _tree(out) == files, name
    (tmp_path / "a_file").write_text("keep")
    with pytest.raises((FileExistsError, ValueError), match="a_file"):
        export(ckpts["classification"], tmp_path / "a_file", formats=["onnx"])
    assert (tmp_path / "a_file").read_text() == "keep"
    with pytest.raises((FileExistsError, ValueError), match="FoldNet"):
        export(ckpts["regression"], tmp_path / "foldnet_export", formats=["onnx"])


def test_export_replaces_a_previous_export_of_the_same_kind_and_writes_into_a_new_or_empty_folder(ckpts, tmp_path):
    from export import export

    out = export(ckpts["classification"], tmp_path / "exp", formats=["onnx", "pt2"])
    assert sorted(p.name for p in out.iterdir()) == ["model.json", "model.onnx", "model.pt2"]
    export(ckpts["regression"], out, formats=["onnx"])  # a re-export: the old files go, atomically
    assert sorted(p.name for p in out.iterdir()) == ["model.json", "model.onnx"]
    assert json.loads((out / "model.json").read_text())["head"] == "regression"
    (tmp_path / "empty").mkdir()
    assert (export(ckpts["classification"], tmp_path / "empty", formats=["onnx"]) / "model.onnx").is_file()
    fold = export(ckpts["foldnet"], tmp_path / "fold")
    export(ckpts["foldnet"], fold)
    assert json.loads((fold / "model.json").read_text())["model"] == "FoldNet"
    with pytest.raises((FileExistsError, ValueError), match="FoldNet"):
        export(ckpts["classification"], fold, formats=["onnx"])
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging dir left


# ---- item 8: train.py's ckpt_path and its output folder ---------------------------------------


def _cfg(data, out, *extra):
    return compose_train(["experiment=hangnet_classification", f"data.path={data}", f"output_dir={out}", "data.num_workers=0",
                          "data.batch_size=4", "trainer.max_epochs=1", "test=false", "trainer.enable_progress_bar=false",
                          *extra])  # fmt: skip


def test_ckpt_path_is_checked_before_fitting_and_the_error_says_what_the_file_is(ckpts, tiny_train_data, tmp_path):
    from train import train

    plain = tmp_path / "plain.ckpt"
    torch.save({"state_dict": HangNet("classification").state_dict(), "hyper_parameters": {"head": "classification"}}, plain)
    text = tmp_path / "notes.ckpt"
    text.write_text("not a checkpoint")
    flipped = tmp_path / "flipped.ckpt"
    _flip(ckpts["classification"], flipped, _big_linear(ckpts["classification"]))
    cases = [
        (ckpts["foldnet"], rf"{ckpts['foldnet']} is a FoldNet checkpoint, this run trains HangNet classification"),
        (ckpts["regression"], r"is a HangNet regression checkpoint, this run trains HangNet classification"),
        (plain, rf"{plain}.*not a Lightning checkpoint"),
        (text, rf"{text}.*weights_only=True"),
        (flipped, rf"{flipped}.*(hash|SHA-256)"),
    ]
    for path, match in cases:
        out = tmp_path / f"run_{path.stem}"
        with pytest.raises(ValueError, match=match):
            train(_cfg(tiny_train_data, out, f"ckpt_path={path}"))
        assert not (out / "tensorboard").exists() and not (out / "checkpoints").exists()  # refused before the trainer started
    with pytest.raises(ValueError, match="is a HangNet classification checkpoint, this run trains FoldNet"):
        train(compose_train(["experiment=foldnet", f"data.path={tiny_train_data}", f"output_dir={tmp_path / 'f'}",
                             f"ckpt_path={ckpts['classification']}"]))  # fmt: skip
    # a checkpoint of the same kind resumes (the hash key does not disturb Lightning)
    result = train(_cfg(tiny_train_data, tmp_path / "resumed", f"ckpt_path={ckpts['classification']}", "trainer.max_epochs=2"))
    assert np.isfinite(result["metrics"]["val/loss"])
    last = torch.load(tmp_path / "resumed" / "checkpoints" / "last.ckpt", weights_only=True)
    from pipelines.checkpoint import HASH_KEY, state_hash

    assert last[HASH_KEY] == state_hash(last["state_dict"])


class FailAtTrainStart(L.Callback):
    """Fails once the trainer has started its logger (TensorBoard's event file written)."""

    def on_train_start(self, trainer, pl_module):
        raise RuntimeError("failing on purpose at train start")


def _train_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "train.py", *args], cwd=ROOT, capture_output=True, text=True, timeout=600)


def test_a_run_that_fails_before_a_result_leaves_no_output_folder_but_an_earlier_run_stays(tiny_train_data, tmp_path):
    run = tmp_path / "run"
    common = ["experiment=hangnet_classification", f"data.path={tiny_train_data}", f"output_dir={run}", "data.num_workers=0",
              "data.batch_size=4", "trainer.max_epochs=1", "test=false", "trainer.enable_progress_bar=false"]  # fmt: skip
    fail = "+callbacks.fail._target_=tests.test_integrity.FailAtTrainStart"
    r = _train_cli(*common, fail)
    assert r.returncode != 0 and "failing on purpose" in r.stderr
    assert not run.exists(), sorted(str(p.relative_to(run)) for p in run.rglob("*"))
    r = _train_cli(*common, f"ckpt_path={tmp_path / 'nope.ckpt'}")
    assert r.returncode != 0 and "nope.ckpt" in r.stderr and not run.exists()
    # an earlier run's results are never removed
    (run / "checkpoints").mkdir(parents=True)
    (run / "checkpoints" / "last.ckpt").write_bytes(b"earlier")
    (run / "metrics.json").write_text("{}")
    r = _train_cli(*common, fail)
    assert r.returncode != 0 and (run / "checkpoints" / "last.ckpt").read_bytes() == b"earlier" and (run / "metrics.json").exists()
