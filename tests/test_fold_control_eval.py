"""`python evaluate.py task=fold_control`: the baselines and a controller on the same held-out
strips, resumable, with clear errors for bad settings."""

from __future__ import annotations

import json

import pytest
import torch

from evaluation.config import ConfigError
from models.fold_policy import FoldPolicy
from pipelines.fold import FoldingController
from tests.conftest import compose_evaluate

TINY = ["episodes=1", "env.max_steps=10", "env.settle_steps=2", "env.settle_start_steps=2", "workers=2"]


def test_fold_control_runs_baselines_and_a_controller_and_resumes(tmp_path):
    from evaluation.fold_control.trials import run
    from evaluation.report import rebuild

    torch.manual_seed(0)
    policy = tmp_path / "petrik.pt"
    FoldingController(FoldPolicy(3), "petrik").save(policy)
    out = tmp_path / "report"
    cfg = compose_evaluate("fold_control", out, *TINY, f"policy={policy}", "state=petrik")
    m = run(cfg)
    rows = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert sorted(r["method"] for r in rows) == ["circular", "controller", "triangular"]
    assert len({r["seed"] for r in rows}) == 1 and rows[0]["seed"] >= 1_000_000  # the same held-out strip for each
    assert all("shapes_xz" in r and r["steps"] <= 10 for r in rows)
    for meth in ("triangular", "circular", "controller"):
        s = m["methods"][meth]
        assert s["episodes"] == 1 and 0 <= s["contact_rate"] <= 1 and s["fx_max_n"] >= 0
    for f in ("index.html", "tables.md", "metrics.json", "misalignment.png", "shapes.png", "manifest.json", "run.json"):
        assert (out / f).exists(), f
    assert "neural controller (petrik state)" in (out / "tables.md").read_text()
    before = (out / "trials.jsonl").read_text()
    run(cfg)  # nothing left to run: the same rows
    assert (out / "trials.jsonl").read_text() == before
    assert rebuild(out)["headline"] == m["summary"]


@pytest.mark.parametrize(
    "override, key",
    [("methods=[spiral]", "methods"), ("methods=[circular,circular]", "methods"), ("episodes=0", "episodes"),
     ("state=telepathy", "state"), ("env.step_m=-1", "env.step_m")],
)  # fmt: skip
def test_bad_settings_name_the_key(override, key, tmp_path):
    from evaluation.fold_control.trials import run

    with pytest.raises(ConfigError, match=key):
        run(compose_evaluate("fold_control", tmp_path, "methods=[circular]", override))


def test_the_controller_needs_its_policy_and_foldnet_its_checkpoint(tmp_path):
    from evaluation.fold_control.trials import run

    with pytest.raises(ConfigError, match="policy"):
        run(compose_evaluate("fold_control", tmp_path))
    with pytest.raises(ConfigError, match="foldnet"):
        run(compose_evaluate("fold_control", tmp_path, "policy=p.pt", "state=foldnet"))


def test_the_controller_ends_its_first_phase_when_its_state_shows_the_contact(tmp_path):
    """The policy's controller stops (None) on a contact in the midline it sees, and only then."""
    import numpy as np

    from evaluation.fold_control.trials import Spec, make_controller
    from synth.replay.fold import FoldEnvConfig

    torch.manual_seed(0)
    policy = tmp_path / "gt.pt"
    FoldingController(FoldPolicy(723), "ground_truth").save(policy)
    env = FoldEnvConfig()
    act = make_controller(Spec("controller", 0, 1_000_000), None, env, str(policy), "ground_truth", None)
    s = np.linspace(0, 0.4, 241)
    flat = np.stack([s, np.zeros_like(s), np.zeros_like(s)], 1)
    grip = {"grip": np.array([0.4, 0.0, 0.0])}
    phi = act({"midline": flat, **grip})
    assert isinstance(phi, float) and -np.pi <= phi <= np.pi
    folded = flat.copy()  # the outer half laid back over the inner half, 4 mm above it
    folded[121:, 0] = 0.4 - s[121:]
    folded[121:, 2] = 0.004
    assert act({"midline": folded, **grip}) is None


def test_a_resumed_run_never_relabels_rows_it_did_not_make(tmp_path, monkeypatch):
    """The probe: a folder made with one step limit and seed, rerun with another limit and
    seed, ran nothing and rewrote run.json to the new settings; another seed mixed rows."""
    from evaluation.fold_control.trials import run

    monkeypatch.setattr("evaluation.harness.revision", lambda: "0123abcd")  # one revision, whatever the work tree does

    out = tmp_path / "r"
    base = ["methods=[circular]", "episodes=1", "env.settle_steps=2", "env.settle_start_steps=2", "workers=1"]
    run(compose_evaluate("fold_control", out, *base, "env.max_steps=10", "seed=0"))
    before = (out / "run.json").read_text()
    with pytest.raises(ConfigError, match="row config"):
        run(compose_evaluate("fold_control", out, *base, "env.max_steps=8", "seed=1"))
    assert (out / "run.json").read_text() == before
    m = run(compose_evaluate("fold_control", out, *base, "env.max_steps=10", "seed=1"))  # another seed: its own rows
    rows = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert len(rows) == 2 and len({r["seed"] for r in rows}) == 2
    run_json = json.loads((out / "run.json").read_text())
    assert run_json["config"]["seed"] == 1 and run_json["rows"]["reported"] == 1 and run_json["rows"]["in_file"] == 2
    assert m["methods"]["circular"]["episodes"] == 1
    # a spot rerun of each revision's first row marks the committed rows: identical, then a tampered row differs
    from evaluation.diagnostics.rerun import spot

    (v,) = spot(out, 1)
    assert v["identical"] and v["revision"] == "0123abcd" and v["keys"] == [f"circular/0/{rows[0]['seed']}"]
    assert v["same_environment"] and v["same_row_config"] and v["environment"]["cpu"]
    lines = (out / "trials.jsonl").read_text().splitlines()
    tampered = {**json.loads(lines[0]), "misalignment_m": 0.5}
    (out / "trials.jsonl").write_text("\n".join([json.dumps(tampered), *lines[1:]]) + "\n")
    (v,) = spot(out, 1)
    assert not v["identical"] and "misalignment_m: committed 0.5" in v["differences"][0]
    assert [x["identical"] for x in json.loads((out / "manifest.json").read_text())["spot_reruns"]] == [False]  # replaced
