"""The ironing controller against a spring contact model (no simulator)."""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.iron.controller import ControllerConfig, IroningController


def run(ctrl: IroningController, stiffness: float, surface=lambda xy: 0.0, steps: int = 20000, dt: float = 0.01):
    """A point tool over a surface of height ``surface(x, y)`` that pushes back with
    ``stiffness`` (N/m) per metre of penetration; the tool moves by the commanded displacement."""
    p = ctrl.waypoints[0] + [0.05, -0.03, 0.2]
    forces = []
    for _ in range(steps):
        pen = surface(p[:2]) - p[2]
        f = np.array([0.0, 0.0, -stiffness * max(pen, 0.0)])
        forces.append((ctrl.phase, f[2], p.copy()))
        if ctrl.phase == "done":
            break
        p = p + ctrl.step(p, f, dt)
    return forces


def test_contact_force_tracks_the_target_and_the_path_is_followed():
    w = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.08, 0.0]])
    ctrl = IroningController(w)
    log = run(ctrl, stiffness=300.0, surface=lambda xy: 0.01 * xy[0])  # a gentle slope
    assert ctrl.phase == "done" and ctrl.index == len(w)
    follow = [f for ph, f, _ in log if ph == "follow"]
    settled = np.array(follow[len(follow) // 4 :])
    assert abs(settled.mean() - (-20.0)) < 1.0 and settled.std() < 2.0
    xy = np.array([p[:2] for ph, _, p in log if ph == "follow"])
    assert np.linalg.norm(xy[-1] - w[-1, :2]) < 0.01
    assert [ph for ph, _, _ in log][0] == "approach" and "lower" in [ph for ph, _, _ in log]


def test_bad_input_raises():
    with pytest.raises(ValueError, match=r"\(M, 3\)"):
        IroningController(np.zeros((3, 2)))
    c = IroningController(np.zeros((1, 3)), ControllerConfig())
    with pytest.raises(ValueError, match="finite"):
        c.step(np.array([0, 0, np.nan]), np.zeros(3), 0.01)
    with pytest.raises(ValueError, match="dt"):
        c.step(np.zeros(3), np.zeros(3), 0.0)
