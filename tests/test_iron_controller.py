"""The ironing controller against a spring contact model (no simulator)."""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.iron.controller import ControllerConfig, IroningController


def run(ctrl: IroningController, stiffness: float, surface=lambda xy: 0.0, steps: int = 20000, dt: float = 0.01,
        damping: float = 0.0):  # fmt: skip
    """A point tool over a surface of height ``surface(x, y)`` that pushes back with
    ``stiffness`` (N/m) per metre of penetration and ``damping`` (N s/m) per m/s of its rate;
    the tool moves by the commanded displacement."""
    p = ctrl.waypoints[0] + [0.05, -0.03, 0.2]
    forces = []
    pen_before = 0.0
    for _ in range(steps):
        pen = surface(p[:2]) - p[2]
        push = stiffness * max(pen, 0.0) + (damping * (pen - pen_before) / dt if pen > 0 else 0.0)
        pen_before = pen
        f = np.array([0.0, 0.0, -max(push, 0.0)])
        forces.append((ctrl.phase, f[2], p.copy()))
        if ctrl.phase == "done":
            break
        p = p + ctrl.step(p, f, dt)
    return forces


@pytest.mark.parametrize("law", ["velocity", "displacement"])
def test_contact_force_tracks_the_target_and_the_path_is_followed(law):
    w = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.08, 0.0]])
    ctrl = IroningController(w, ControllerConfig(force_law=law))
    # a gentle slope; for eq. 5.6 a contact with some damping, as cloth on a board (the velocity
    # law is a double integrator: on an undamped spring it oscillates, see below)
    log = run(ctrl, stiffness=300.0, surface=lambda xy: 0.01 * xy[0], damping=30.0 if law == "velocity" else 0.0)
    assert ctrl.phase == "done" and ctrl.index == len(w)
    follow = [f for ph, f, _ in log if ph == "follow"]
    settled = np.array(follow[len(follow) // 4 :])
    assert abs(settled.mean() - (-20.0)) < 1.0 and settled.std() < 2.0
    xy = np.array([p[:2] for ph, _, p in log if ph == "follow"])
    assert np.linalg.norm(xy[-1] - w[-1, :2]) < 0.01
    assert [ph for ph, _, _ in log][0] == "approach" and "lower" in [ph for ph, _, _ in log]


def test_eq_5_6_integrates_the_force_error_into_the_z_velocity():
    """c_z(tau) = c_z(tau-1) + K_f (F_d - F_z): under a constant force error the z velocity grows
    by K_f e every period, so the displacement grows linearly (the "displacement" law's stays put)."""
    cfg = ControllerConfig(force_gain=0.005, target_force=-20.0)
    dt = 0.01
    steps = {}
    for law in ("velocity", "displacement"):
        c = IroningController(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), ControllerConfig(**{**cfg.__dict__, "force_law": law}))
        c.phase = "lower"
        p, f = np.zeros(3), np.array([0.0, 0.0, -19.0])  # in contact, 1 N short of the target
        c.step(p, f, dt)  # lower -> follow
        steps[law] = [c.step(p, f, dt)[2] for _ in range(5)]
    e = -20.0 - (-19.0)
    np.testing.assert_allclose(steps["velocity"], [0.005 * e * k * dt for k in range(1, 6)])
    np.testing.assert_allclose(steps["displacement"], [0.005 * e] * 5)


def test_eq_5_6_on_an_undamped_spring_oscillates_about_the_target():
    w = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]])
    ctrl = IroningController(w, ControllerConfig(speed=0.01))
    log = run(ctrl, stiffness=300.0)
    follow = np.array([f for ph, f, _ in log if ph == "follow"])
    assert abs(follow.mean() - (-20.0)) < 2.0  # centred on the target ...
    assert follow.std() > 5.0 and follow.min() > -45.0  # ... swinging, bounded (K_f k dt = 0.015 < 4)


def test_bad_input_raises():
    with pytest.raises(ValueError, match=r"\(M, 3\)"):
        IroningController(np.zeros((3, 2)))
    c = IroningController(np.zeros((1, 3)), ControllerConfig())
    with pytest.raises(ValueError, match="finite"):
        c.step(np.array([0, 0, np.nan]), np.zeros(3), 0.01)
    with pytest.raises(ValueError, match="dt"):
        c.step(np.zeros(3), np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="force_law must be one of"):
        ControllerConfig(force_law="pid")
    with pytest.raises(ValueError, match="force_gain must be a finite number > 0"):
        ControllerConfig(force_gain=-0.005)
