"""MuJoCo's flex strip (`synth.scenes.strip_flex`), the strip scene's default engine: the same
bytes for the same calls, kinematic grasps, the fixed end's force, the render of a given mesh
against its mask, and the length checks that tell a pull from a push."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pipelines.geometry import look_at_pose
from synth.scenes import strip
from synth.scenes.strip_flex import FlexStripWorld
from synth.scenes.strip_mesh import alternating_triangles, resample_grid, strip_grid
from synth.world import PhysicsFailure
from tests.conftest import compose_synth


@pytest.fixture(scope="module")
def cfg():
    return strip.plain(compose_synth(["dataset=strip"]).dataset)


def _world(cfg, seed: int = 0) -> tuple[FlexStripWorld, strip.TrajectoryDraw]:
    td = strip.sample_trajectory(cfg, 0, np.random.default_rng(seed))
    return strip.make_world(cfg, td), td


def test_the_default_engine_is_the_flex_strip_and_pybullet_stays_selectable(cfg):
    w, td = _world(cfg)
    try:
        assert isinstance(w, FlexStripWorld) and w.sim_nodes().shape == (81 * 3, 3)
        assert np.allclose(w.sim_nodes(), w.rest) and w.midline().shape == (241, 3)
        assert w.thickness == cfg.cloth.flex_radius == w.table_depth
        assert strip.contact_gap(cfg.cloth) == pytest.approx(2 * 0.0015 + 0.002)
    finally:
        w.close()
    pb = strip.plain(compose_synth(["dataset=strip", "dataset.cloth.engine=pybullet"]).dataset)
    w = strip.make_world(pb, td)
    try:
        assert isinstance(w, strip.StripWorld) and strip.contact_gap(pb.cloth) == pytest.approx(0.006)
    finally:
        w.close()
    bad = compose_synth(["dataset=strip"]).dataset
    bad.cloth.engine = "bullet"
    with pytest.raises(ValueError, match="engine"):
        strip.make_world(bad, td)


def test_the_same_calls_give_the_same_bytes_and_the_grasps_are_kinematic(cfg):
    runs = []
    for _ in range(2):
        w, td = _world(cfg, 4)
        L = td.params["strip_length"]
        grip = np.array([L, 0.0, 0.0])
        forces = []
        try:
            for k in range(24):  # up 3 cm, then 3 cm towards the fixed end
                nxt = grip + (np.array([0, 0, 0.0025]) if k < 12 else np.array([-0.0025, 0, 0]))
                assert w.advance(grip, nxt) < 1e-9
                grip = nxt
                forces.append(w.fixed_end_force())
            nodes = w.sim_nodes()
            assert np.allclose(nodes[w.fixed], w.rest[w.fixed], atol=1e-12)  # held where it lay
            assert np.allclose(nodes[w.moving] - w.rest[w.moving], grip - [L, 0, 0], atol=1e-12)
            runs.append((nodes.tobytes(), np.array(forces).tobytes(), w.midline().tobytes()))
        finally:
            w.close()
    assert runs[0] == runs[1]
    fx = np.frombuffer(runs[0][1])[0::3]
    assert fx[:12].min() < -0.01  # the lift pulls the fixed end towards +x (the force that holds it points to -x)


def test_the_render_of_a_given_mesh_matches_its_mask(cfg):
    w, td = _world(cfg, 2)
    try:
        L = td.params["strip_length"]
        shape = w.rest.copy()
        W = td.params["strip_width"]
        shape[:, 2] = 0.06 * np.sin(np.pi * shape[:, 0] / L) + 0.01 * (shape[:, 1] / W + 0.5)  # an arch, tilted across
        cl = w.cloth
        cl.data.qpos[cl.qidx] = shape - cl.rest
        cl.forward()
        assert np.allclose(w.sim_nodes(), shape)
        fd = strip.sample_frame(cfg, td, 2, 0, [])
        centre = np.array([L / 2, 0.0, 0.02])
        pose = look_at_pose(centre + [0.1, -0.45, 0.45], centre)
        intr = strip.frame_intrinsics(cfg, 50.0)
        rgb, mask = strip.compose(cfg, w, pose, intr, fd, centre)
        # the drawn mesh projected and filled, triangle by triangle
        v = w.visual_vertices()
        cam = (v - pose[:3, 3]) @ pose[:3, :3]
        uv = np.c_[intr.fx * cam[:, 0] / cam[:, 2] + intr.cx, intr.fy * cam[:, 1] / cam[:, 2] + intr.cy]
        _, _, tris = strip_grid(w.visual_shape, L, W)
        want = np.zeros(mask.shape, np.uint8)
        for t in tris:
            cv2.fillPoly(want, [np.round(uv[t] * 16).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=4)
        kernel = np.ones((3, 3), np.uint8)  # one pixel either way: the raster's and the fill's edge rules differ
        inner, outer = cv2.erode(want, kernel) > 0, cv2.dilate(want, kernel) > 0
        seen = mask > 0
        assert inner.sum() > 1500 and seen[inner].mean() > 0.99 and (seen & ~outer).sum() < 0.01 * seen.sum()
        assert rgb.shape == (cfg.camera.height, cfg.camera.width, 3)
    finally:
        w.close()


def test_the_grid_helpers():
    v, _, _ = strip_grid((5, 3), 0.4, 0.06)
    assert np.allclose(resample_grid(v, (5, 3), (9, 5)), strip_grid((9, 5), 0.4, 0.06)[0])  # a flat grid stays itself
    t = alternating_triangles((5, 3))
    assert t.shape == (16, 3) and len({tuple(sorted(f)) for f in t}) == 16
    e1, e2 = v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]
    assert np.all(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0)  # counter-clockwise from +z


def test_the_length_checks_tell_a_pull_from_a_push(cfg):
    ch = cfg.checks
    strip.check_length(0.029, ch, "here")
    strip.check_length(-0.029, ch, "here")
    with pytest.raises(PhysicsFailure, match="stretch") as e:
        strip.check_length(0.031, ch, "here")
    assert e.value.reason == "stretch"
    with pytest.raises(PhysicsFailure) as e:
        strip.check_length(-0.031, ch, "here")
    assert e.value.reason == "compression"
