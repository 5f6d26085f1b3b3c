"""Physics you can trust: rendering geometry, contact, tunnelling, failure detection."""

import numpy as np
import pytest

from pipelines.geometry import project
from synth.scenes import hanging
from synth.world import PhysicsFailure
from tests.conftest import compose_synth


@pytest.fixture(scope="module")
def cfg():
    return compose_synth().dataset


def _draw(cfg, vertex, position):
    d = hanging.sample(cfg, False, np.random.default_rng(0))
    d.grasp_vertex = vertex
    d.grasp_position = np.asarray(position, float)
    return d


def test_rendered_depth_agrees_with_the_camera_model(cfg):
    d = _draw(cfg, 0, [0.0, 3.0, 1.5])  # cloth out of view
    world = hanging._World(cfg, d)
    try:
        depth = world.render_depth()
    finally:
        world.close()
    assert depth.shape == (240, 320) and np.isfinite(depth).all()
    pose = hanging.camera_pose(cfg, d.params)
    intr = hanging.intrinsics(cfg)
    half = cfg.hanger.profile / 2
    # the bar's face towards the camera (+x), at y = 0, mid-height of the profile
    u, v, z = project([[half, 0.0, cfg.hanger.bar_top - half]], pose, intr)[0]
    assert depth[int(round(v)), int(round(u))] == pytest.approx(z, abs=0.01)
    assert depth[0, 0] == cfg.camera.far  # sky: far clip exactly


def _drop(cfg, vertex, position, seconds=2.0):
    d = _draw(cfg, vertex, position)
    world = hanging._World(cfg, d)
    try:
        world.pb.removeConstraint(world.anchor, physicsClientId=world.cid)
        for _ in range(int(seconds / cfg.sim.dt / 12)):
            world.step(12)
            world.check(world.vertices(), "drop")
        return world.vertices()
    finally:
        world.close()


def test_flat_cloth_dropped_centred_on_the_bar_stays_on_it(cfg):
    n = cfg.cloth.vertices
    centre = (n // 2) * n + n // 2
    verts = _drop(cfg, centre, [0.0, 0.0, 1.08])
    assert verts.mean(axis=0)[2] > cfg.t_floor
    assert verts[:, 2].min() > 0.3  # draped over, not through
    assert not hanging.inside_rack(verts, cfg, _draw(cfg, 0, [0, 0, 0]).params, 0.0).any()


def test_cloth_dropped_beside_the_rack_rests_on_the_floor_not_above_it(cfg):
    verts = _drop(cfg, 0, [1.0, 1.5, 1.0])
    assert verts[:, 2].mean() < 0.05
    assert 0.0 <= verts[:, 2].min() <= cfg.cloth.collision_margin + 0.004


def test_inside_rack_detects_points_in_the_bar(cfg):
    params = _draw(cfg, 0, [0, 0, 0]).params
    top = cfg.hanger.bar_top
    pts = np.array([[0.0, 0.0, top - 0.02], [0.0, 0.0, top + 0.05], [0.3, 0.0, top - 0.02]])
    assert hanging.inside_rack(pts, cfg, params, 0.005).tolist() == [True, False, False]


def test_explosions_are_detected_as_physics_failures(cfg):
    stiff = cfg.copy()
    stiff.cloth.stiffness.mean = 1e6
    d = _draw(stiff, 5, [0.0, 0.3, 1.5])
    with pytest.raises(PhysicsFailure) as e:
        hanging.simulate(stiff, d)
    assert e.value.reason in ("explosion", "nan", "below_floor", "inside_rack")


def test_example_is_reproducible_from_its_seed(cfg):
    scene = hanging.HangingScene(cfg, randomize=True)
    a = scene.make(0, 1234, 0)
    b = scene.make(0, 1234, 0)
    for k in a.arrays:
        assert np.array_equal(a.arrays[k], b.arrays[k]), k
    assert a.arrays["fell"][0] == int(a.arrays["com_trajectory"][0, -1, 2] < cfg.t_floor)
