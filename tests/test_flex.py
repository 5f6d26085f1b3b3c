"""The MuJoCo flex cloth (`synth.flex`): determinism, the pinch grasp, a fold two radii thick,
the heat-set (`set_rest`) and blow-ups as failures, on small meshes."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from synth.flex import FlexCloth, FlexConfig
from synth.replay.garments import mesh_outline
from synth.world import PhysicsFailure

pytest.importorskip("mujoco")

BOARD = '<geom name="board" type="plane" size="1 1 0.01" condim="3" priority="1" friction="1.0 0.005 0.0001"/>'


def square(side: float, edge: float, ridge: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    v2, tris = mesh_outline(np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * side / 2, edge)
    return np.c_[v2, ridge * np.exp(-(v2[:, 0] ** 2) / (2 * 0.015**2))], tris


def cloth(rest, tris, **kw) -> FlexCloth:
    cfg = FlexConfig(**kw)
    return FlexCloth(rest + [0, 0, cfg.radius], tris, 0.45 * np.ptp(rest[:, 0]) * np.ptp(rest[:, 1]), cfg, scene=BOARD)


def test_the_same_calls_give_the_same_bytes():
    rest, tris = square(0.2, 0.04)

    def run() -> str:
        c = cloth(rest, tris)
        c.hold(np.flatnonzero(rest[:, 0] > 0.09))
        c.drive(c.nodes()[c.held] + [0, 0, 0.05], 0.2)
        c.release()
        c.step(50)
        return hashlib.sha256(c.nodes().tobytes()).hexdigest()

    assert run() == run()


def test_a_pinch_lifts_the_held_vertices_and_leaves_the_far_side_on_the_board():
    rest, tris = square(0.2, 0.04)
    c = cloth(rest, tris)
    c.step(50)
    x0 = c.nodes()
    pinch = np.flatnonzero(np.linalg.norm(rest[:, :2] - [0.1, 0.0], axis=1) <= 0.03)
    assert 1 <= len(pinch) < 6
    c.hold(pinch)
    c.drive(x0[pinch] + [0, 0, 0.06], 0.3)
    x = c.nodes()
    np.testing.assert_allclose(x[pinch], x0[pinch] + [0, 0, 0.06], atol=1e-9)
    far = rest[:, 0] < -0.08
    assert np.abs(x[far, 2] - x0[far, 2]).max() < 0.003  # the far side stays down
    assert np.isfinite(x).all()


def test_a_fold_lies_two_radii_thick():
    rest, tris = square(0.2, 0.03)
    c = cloth(rest, tris)
    x = c.nodes()
    flap = np.flatnonzero(rest[:, 0] > 0.02)
    h = 3 * c.cfg.radius
    c.hold(flap)
    p0 = x[flap]
    for k in range(1, 21):  # a page turn about the hinge x = 0 at height h
        a = np.pi * k / 20
        rel = p0 - [0, 0, h]
        c.drive(np.c_[rel[:, 0] * np.cos(a) - rel[:, 2] * np.sin(a), p0[:, 1], h + rel[:, 0] * np.sin(a) + rel[:, 2] * np.cos(a)], 0.05)
    c.release()
    c.step(300)
    y = c.nodes()
    top = y[rest[:, 0] > 0.05, 2]
    assert np.median(top) == pytest.approx(3 * c.cfg.radius, abs=0.5e-3)  # on the lower layer, 2 radii above its centres
    assert (y[:, 2] > c.cfg.radius * 0.5).all()


def test_set_rest_keeps_the_state_and_makes_the_shape_the_rest_shape():
    rest, tris = square(0.16, 0.04, ridge=0.02)
    c = cloth(rest, tris)
    c.step(40)
    x, v = c.nodes(), c.velocities()
    c.set_rest()
    np.testing.assert_allclose(c.nodes(), x, atol=1e-12)
    np.testing.assert_allclose(c.velocities(), v, atol=1e-12)
    np.testing.assert_allclose(c.rest, x, atol=1e-12)
    assert np.abs(c.data.qpos[c.qidx]).max() < 1e-12


def test_a_set_rest_ridge_springs_back_no_more():
    rest, tris = square(0.1, 0.02, ridge=0.02)
    heights = {}
    for heat in (False, True):
        c = cloth(rest, tris, young=2e6)  # stiff enough to spring back: at 5e3 Pa the ridge stays down by itself
        c.hold(np.arange(len(rest)))  # the ridge pressed flat
        c.drive(np.c_[c.nodes()[:, :2], np.full(len(rest), c.cfg.radius)], 0.3)
        if heat:
            c.set_rest()
        c.release()
        c.step(250)
        heights[heat] = float(c.nodes()[:, 2].max() - c.cfg.radius)
    assert heights[True] < 0.003 < heights[False]


def test_a_bending_heat_set_keeps_a_bend_and_every_edge_length():
    rest, tris = square(0.1, 0.02)
    heights = {}
    for heat in (False, True):
        c = cloth(rest, tris, young=2e6)
        lengths = c.model.flexedge_length0.copy()
        c.hold(np.flatnonzero(rest[:, 0] > 0.03))  # one side lifted: the panel bent up along a line
        c.drive(c.nodes()[c.held] + [-0.01, 0, 0.03], 0.3)
        changed = c.set_bending_rest(np.arange(len(rest))) if heat else 0
        c.release()
        c.step(250)
        heights[heat] = float(c.nodes()[:, 2].max() - c.cfg.radius)
        np.testing.assert_array_equal(c.model.flexedge_length0, lengths)
        assert (changed > 0) == heat
    assert heights[False] < 0.001 < 0.003 < heights[True]  # measured: 0.0 and 4.4 mm


def test_a_bending_heat_set_touches_only_stencils_within_the_vertices():
    rest, tris = square(0.1, 0.02, ridge=0.02)
    c = cloth(rest, tris)
    before = c.model.flex_bending.copy()
    c.hold(np.arange(len(rest)))
    c.drive(np.c_[c.nodes()[:, :2], np.full(len(rest), c.cfg.radius)], 0.2)
    assert c.set_bending_rest(np.flatnonzero(rest[:, 0] > 0.02)) > 0
    width = before.size // c.model.nflexedge
    moved = np.abs(c.model.flex_bending - before).reshape(-1, width).max(axis=1) > 0
    stencil = np.c_[c.model.flex_edge.reshape(-1, 2), c.model.flex_edgeflap.reshape(-1, 2)]
    assert moved.any() and (rest[stencil[moved], 0] > 0.02).all()
    assert c.set_bending_rest(np.array([0])) == 0  # no whole stencil
    with pytest.raises(ValueError, match="vertex indices must lie in"):
        c.set_bending_rest(np.array([len(rest)]))


def test_a_blow_up_is_a_physics_failure_not_a_silent_reset():
    rest, tris = square(0.1, 0.04, ridge=0.02)
    c = FlexCloth(rest + [0, 0, 0.002], tris, 0.005, FlexConfig(young=1e10, dt=0.01, solref=(0.02, 1.0)), scene=BOARD)
    with pytest.raises(PhysicsFailure, match="unstable"):
        c.step(50)


def test_bad_input_is_refused_with_what_was_expected():
    rest, tris = square(0.1, 0.04)
    with pytest.raises(ValueError, match=r"rest must be \(V >= 3, 3\)"):
        FlexCloth(rest[:, :2], tris, 0.01)
    with pytest.raises(ValueError, match="triangle indices must lie in"):
        FlexCloth(rest, tris + len(rest), 0.01)
    with pytest.raises(ValueError, match="mass must be a positive"):
        FlexCloth(rest, tris, 0.0)
    with pytest.raises(ValueError, match="start must be finite"):
        FlexCloth(rest, tris, 0.01, start=rest[:-1])
