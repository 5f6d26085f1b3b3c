"""The folding controller's training world: a batched planar chain of balls (XPBD)."""

from __future__ import annotations

import numpy as np
import pytest

from synth.replay.chain import Chain, ChainProperties


def _props(stiffness, B=None):
    stiffness = np.atleast_1d(np.asarray(stiffness, float))
    B = len(stiffness)
    return ChainProperties(np.full(B, 0.4), np.full(B, 0.02), stiffness, np.full(B, 1e-5))


def _lift(ch, steps=80, dx=-0.00125, dz=0.0025, hold=30):
    for k in range(steps + hold):
        fx = ch.step(ch.grip + (np.array([dx, dz]) if k < steps else 0.0))
    return fx


def test_a_flat_chain_rests_and_a_lifted_one_hangs_inextensible_with_the_pull_on_its_fixed_end():
    ch = Chain(_props([1e-3, 1e-1]), substeps=10)
    for _ in range(10):
        fx = ch.step(ch.grip)
    assert np.abs(ch.x[..., 1]).max() < 1e-9 and np.abs(fx).max() < 1e-4  # at rest on the table, nothing pulls
    fx = _lift(ch, steps=40, hold=20)  # the end to (0.35, 0.1)
    seg = np.linalg.norm(np.diff(ch.x, axis=1), axis=-1)
    assert np.abs(seg - ch.seg[:, None]).max() < 0.02 * ch.seg.max()  # each segment within 2%
    assert np.abs(seg.sum(1) - 0.4).max() < 0.002  # the whole strip within 0.5%
    assert np.allclose(ch.grip, [[0.35, 0.1]] * 2) and (ch.x[..., 1] >= 0).all()
    assert fx[0] < -0.01  # the soft chain's hanging part pulls its fixed end towards +x
    lift_off = [ch.x[b][ch.x[b, :, 1] < 1e-4][:, 0].max() for b in range(2)]
    assert lift_off[1] < lift_off[0]  # a stiffer chain leaves the table earlier


def test_the_chain_is_deterministic_and_refuses_bad_input():
    a, b = Chain(_props([1e-3, 1e-2]), substeps=5), Chain(_props([1e-3, 1e-2]), substeps=5)
    _lift(a, steps=10, hold=2)
    _lift(b, steps=10, hold=2)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.fx, b.fx)
    mid = a.midline()
    assert mid.shape == (2, 241, 3) and np.allclose(mid[:, 0], 0) and np.allclose(mid[:, -1, [0, 2]], a.grip)
    with pytest.raises(ValueError, match="grip_target"):
        a.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="positive finite"):
        ChainProperties(np.array([0.4]), np.array([0.02]), np.array([-1.0]), np.array([1e-5]))


def test_a_batch_of_chains_folds_along_a_path_to_first_contact_and_scores_it():
    from synth.replay.chain import fold_batch, path_policy

    props = _props([1e-3, 5e-3])
    out = fold_batch(props, path_policy(["circular"] * 2, 0.005, 0.006), step_m=0.005, max_steps=200, substeps=5)
    assert out["contact"].all() and (out["steps"] < 200).all() and np.isfinite(out["misalignment_m"]).all()
    assert np.abs(out["misalignment_m"]).max() < 0.2
    assert np.allclose(out["reward"], -0.01 * out["fx_mean_abs_n"] - np.abs(out["misalignment_m"]))
    none = fold_batch(props, lambda ch: np.full(2, np.pi / 2), step_m=0.0005, max_steps=5, substeps=2)  # straight up: no contact
    assert not none["contact"].any() and np.allclose(none["reward"], -1.0 - 0.01 * none["fx_mean_abs_n"])
    with pytest.raises(ValueError, match=r"\[-pi, pi\]"):
        fold_batch(props, lambda ch: np.array([0.0, np.nan]), max_steps=2, substeps=2)
    # a path that ends without contact ends its chain's phase; a gripper pulled past the strip's reach ends it too
    ended = fold_batch(props, lambda ch: (np.full(2, np.pi / 2), np.array([False, True])), step_m=0.0005, max_steps=5, substeps=2)
    assert list(ended["steps"]) == [5, 0] and not ended["contact"][0]  # up 5 steps: a timeout, no contact
    assert ended["contact"][1]  # ended at once: pushed straight to the fixed end, the strip buckles onto itself
    pulled = fold_batch(props, lambda ch: np.full(2, np.pi), step_m=0.005, max_steps=50, substeps=2)  # away from the fixed end
    assert (pulled["steps"] == 3).all() and not pulled["contact"].any()  # 0.4 m x 1.03 = 0.412 m: out of reach at the 3rd step


def test_contact_is_ball_to_segment_and_d_follows_the_arc_lengths():
    """The outer half laid back over the inner half 4 mm above it, each ball between two of the
    lower layer (10.8 mm from them, 4 mm from their segment), its end 1 cm short of the fixed
    end: a contact, d = +1 cm; raised to 8 mm, none."""
    from synth.replay.chain import first_contacts

    seg, n = 0.02, 25
    x = np.zeros((2, n, 2))
    x[:, :13, 0] = np.arange(13) * seg
    k = np.arange(1, 13)
    x[:, 12 + k, 0] = 0.25 - seg * k
    x[0, 13:, 1], x[1, 13:, 1] = 0.004, 0.008
    hit, s_lower, s_upper = first_contacts(x, np.full(2, seg), 0.006, 0.3)
    assert list(hit) == [True, False]
    assert s_lower[0] - ((n - 1) * seg - s_upper[0]) == pytest.approx(0.01, abs=1e-9)



def test_the_calibration_probe_folds_the_report_strips_on_the_chain(tmp_path, capsys):
    import json

    from evaluation.diagnostics.fold_chain import main

    rows = [{"method": m, "episode": 0, "seed": 1_000_000, "attempts": 1, "contact": True, "misalignment_m": 0.02}
            for m in ("triangular", "circular")]  # fmt: skip
    (tmp_path / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    main(["--report", str(tmp_path), "--stiffness", "0.01", "--damping", "0.1"])
    out = capsys.readouterr().out
    assert "2 strips with contact" in out and out.strip().splitlines()[-1].split()[:2] == ["0.01", "0.1"]
