"""The strip-folding environment: a short deterministic episode, the fixed end's force, the
reward's terms, bad actions, and the two baseline paths."""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import pytest

from synth.replay.fold import FoldEnvConfig, FoldingEnv, baseline, check_angle, path_controller, run_episode, run_isolated
from synth.scenes.strip import plain
from tests.conftest import compose_synth

SHORT = FoldEnvConfig(max_steps=20, settle_steps=2, settle_start_steps=2)


@pytest.fixture(scope="module")
def strip_cfg():
    return compose_synth(["dataset=strip"]).dataset


def test_actions_must_be_angles_in_range():
    assert check_angle(np.float32(1.0)) == pytest.approx(1.0) and check_angle(-math.pi) == -math.pi
    for bad in (float("nan"), 4.0, -3.2, "up", None, [0.1]):
        with pytest.raises(ValueError, match=r"\[-pi, pi\]"):
            check_angle(bad)
    with pytest.raises(ValueError, match="max_steps"):
        FoldEnvConfig(max_steps=0).check()


def test_a_short_episode_reads_the_fixed_end_force_and_is_the_same_in_another_process(strip_cfg):
    cfg = plain(strip_cfg)
    sim = FoldingEnv(cfg, SHORT, 0, 3, render=True)
    obs = sim.observe()
    assert obs["midline"].shape == (241, 3) and obs["rgb"].shape == (224, 224, 3) and obs["rgb"].dtype == np.uint8
    assert np.allclose(obs["grip"], [sim.length, 0, 0])
    with pytest.raises(ValueError):
        sim.step(float("nan"))
    for _ in range(16):
        sim.step(math.pi / 2)  # straight up 4 cm: lifts the strip, which pulls the fixed end towards +x
    assert sim.observe()["grip"][2] == pytest.approx(16 * SHORT.step_m)
    assert sim.world.fixed_end_force()[0] < -0.02 and sim.fx_max > 0.02  # MuJoCo strip: -0.039 N
    sim.world.close()
    up = functools.partial(_constant, math.pi / 2)
    here = run_episode(cfg, SHORT, 0, 3, up(cfg, SHORT, 0, 3))
    there = run_isolated(strip_cfg, SHORT, [(0, 3)], up)[0]
    assert not here.contact and here.steps == SHORT.max_steps and here.reward == SHORT.no_contact_reward - SHORT.alpha * here.fx_mean_abs_n
    assert json.dumps(here.row()) == json.dumps(there.row()) and np.array_equal(here.midlines, there.midlines)  # NaN-safe


def _constant(phi, cfg, env, index, seed):
    return lambda obs: phi


@pytest.mark.parametrize("kind", ["triangular", "circular"])
def test_baseline_paths_start_at_the_grasp_point_end_above_the_fixed_end_and_then_stop(kind):
    ctl = path_controller(kind, 0.005, 0.006)
    grip, phis = np.array([0.4, 0.0, 0.0]), []
    while (phi := ctl({"grip": grip})) is not None:
        phis.append(phi)
        grip = grip + 0.005 * np.array([-math.cos(phi), 0, math.sin(phi)])
        assert len(phis) < 400
    assert np.linalg.norm(grip - [0, 0, 0.006]) < 0.01
    expected = (2 * math.hypot(0.2, 0.2) if kind == "triangular" else math.pi * 0.2) / 0.005
    assert abs(len(phis) - expected) <= 2  # one step per 5 mm of the path
    assert phis[0] == pytest.approx(math.pi / 4, abs=0.05) if kind == "triangular" else phis[0] == pytest.approx(math.pi / 2, abs=0.1)
    with pytest.raises(ValueError, match="triangular or circular"):
        path_controller("spiral", 0.005)


def test_the_environment_measures_the_first_contact_and_the_controller_ends_the_phase(strip_cfg):
    """The circular path runs to its end although the strip touched itself on the way (the
    contact is measured, it does not stop the path), and the None at its end starts the straight
    phase; a timeout has none."""
    cfg = plain(strip_cfg)
    env = FoldEnvConfig(settle_steps=2, settle_start_steps=2)
    sim = FoldingEnv(cfg, env, 0, 11)
    ctl = path_controller("circular", env.step_m, env.target_height_m)
    while not sim.step(ctl(sim.observe())):
        pass
    assert sim.ended == "controller" and sim.contact is not None and 0 <= sim.contact_step < sim.steps
    assert sim.steps == pytest.approx(math.pi * sim.length / 2 / env.step_m, abs=3)
    ep = sim.finish()
    assert ep.contact and ep.ended == "controller" and np.allclose(ep.grip[-1], [0, 0, env.target_height_m], atol=1e-3)
    assert ep.reward == pytest.approx(-abs(ep.misalignment_m) - env.alpha * ep.fx_mean_abs_n)
    timeout = run_episode(cfg, SHORT, 0, 11, lambda obs: math.pi / 2)
    assert timeout.ended == "timeout" and timeout.steps == SHORT.max_steps and timeout.grip[-1][2] == pytest.approx(0.05, abs=1e-6)


@pytest.mark.slow
def test_the_circular_path_folds_the_strip_with_contact(strip_cfg):
    ep = run_isolated(strip_cfg, FoldEnvConfig(), [(0, 11)], functools.partial(baseline, "circular"))[0]
    assert ep.failure is None and ep.contact and -0.1 < ep.misalignment_m < 0  # fig. 6.3: the circular path over-extends
    assert ep.reward == pytest.approx(-abs(ep.misalignment_m) - 0.01 * ep.fx_mean_abs_n)


def test_a_strip_unstable_at_rest_is_redrawn_and_none_stable_is_an_error():
    from synth.world import PhysicsFailure

    stiff = plain(compose_synth(["dataset=strip", "dataset.cloth.engine=pybullet", "dataset.cloth.stiffness.mean=3000",
                                 "dataset.cloth.stiffness.low=2900", "dataset.cloth.stiffness.high=3100",
                                 "dataset.checks.max_attempts=2"]).dataset)  # fmt: skip
    with pytest.raises(PhysicsFailure, match="no stable strip in 2 draws"):
        FoldingEnv(stiff, SHORT, 0, 5)
    ep = run_episode(stiff, SHORT, 0, 5, lambda obs: 0.0)
    assert ep.failure == "unstable" and not ep.contact and ep.steps == 0 and ep.reward == SHORT.no_contact_reward


def test_a_failure_after_contact_keeps_the_contact_and_closes_once(strip_cfg, monkeypatch):
    from synth.world import PhysicsFailure

    cfg = plain(strip_cfg)
    sim = FoldingEnv(cfg, SHORT, 0, 3)
    sim.contact, sim.d_contact = (0, 200), 0.004

    def boom(target):
        raise PhysicsFailure("stretch", "test")

    monkeypatch.setattr(sim, "_frame", boom)
    with pytest.raises(PhysicsFailure):
        sim.finish()  # closes the world
    ep = sim.fail(PhysicsFailure("stretch", "test"))  # closes it again: nothing happens
    assert ep.contact and ep.misalignment_m == 0.004 and ep.failure == "stretch"
