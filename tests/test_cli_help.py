"""Every command's help opens with its own options, not Hydra's boilerplate; small tools take -h."""

from __future__ import annotations

import subprocess
import sys

import pytest

HYDRA_APPS = {  # command -> options its help must list before Hydra's flags
    ("-m", "synth"): ["num_examples=N", "num_trajectories=T", "workers=K", "job=J num_jobs=N"],
    ("train.py",): ["experiment=NAME", "ckpt_path=last|PATH", "trainer=cpu|gpu|ddp"],
    ("evaluate.py",): ["task=hang|unfold|iron|fold|fold_control", "name=NAME", "resume=same|any|rerun"],
    ("export.py",): ["ckpt=PATH", "out=DIR", "opset=N", "formats=[onnx,pt2]"],
}


@pytest.mark.parametrize("app", list(HYDRA_APPS), ids=lambda a: a[-1])
def test_hydra_apps_help_lists_their_own_options_first(app):
    out = subprocess.run([sys.executable, *app, "--help"], capture_output=True, text=True, timeout=120, check=True).stdout
    lines = out.splitlines()
    assert "powered by Hydra" not in out and len(lines) < 40
    assert lines[0].startswith(f"python {' '.join(app)}:")  # what the command does, first
    for opt in HYDRA_APPS[app]:
        assert opt in out, opt
    assert out.index(HYDRA_APPS[app][0]) < out.index("--hydra-help")
    assert "dataset: hanging, strip" not in out  # no other app's config groups


@pytest.mark.parametrize("module", ["synth.preview", "synth.summary", "synth.merge", "datasets.zenodo", "datasets.examples",
                                    "evaluation.report"])
@pytest.mark.parametrize("flag", ["-h", "--help"])
def test_small_tools_take_h_and_print_their_usage(module, flag, capsys):
    import importlib

    mod = importlib.import_module(module)
    assert mod.main([flag]) == 0
    out = capsys.readouterr().out
    assert f"python -m {module}" in out


def test_synthesis_ends_with_a_short_summary(tmp_path):
    from synth.writer import short_summary

    text = short_summary(tmp_path / "d.h5", {"num_examples": 300, "hanged_fraction": 0.41234567, "params": {"mass": {"mean": 1}},
                                             "redraws": {"tunnelling": 2}})  # fmt: skip
    lines = text.splitlines()
    assert lines[1:3] == ["  hanged_fraction: 0.4123", "  num_examples: 300"] and len(lines) == 4
    assert "params, redraws: python -m synth.summary" in lines[3]
