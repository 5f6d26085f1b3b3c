"""The ironing controller (thesis 5.4, eq. 5.6), independent of any simulator:
a robot calls `IroningController.step` every control period with the tool's position and the
measured force, and moves the tool by the returned displacement.

Frames and signs: positions (m) in the robot's base frame with z up (away from the board);
``force`` (N) is what the tool exerts on the surface, so pressing down reads negative and the
thesis's target is F_d = -20 N. Phases: ``approach`` (to ``approach_height`` above the first
waypoint), ``lower`` (down at ``lower_speed`` until F_z < ``contact_threshold``), ``follow``
(eq. 5.6: in x, y the displacement v_t dt towards the next waypoint; in z the law named by
``force_law``; a waypoint is reached within ``tolerance`` in x, y), ``retreat`` (up to
``approach_height``), ``done``.

Force laws in z (``ControllerConfig.force_law``):

- ``"velocity"`` (eq. 5.6, the default): c_z(tau) = c_z(tau - 1) + K_f (F_dz - F_z(tau)) is the
  commanded z *velocity* (m/s), so it integrates the force error, as the thesis's robot code
  did (a Cartesian velocity command, the force error added to it every period); the tool moves
  c_z dt per period. ``force_gain`` K_f is in (m/s)/N per period. Against a stiffness k (N/m) the
  loop is a double integrator: it converges only where the contact (or the arm) damps it, and
  it oscillates about the target on an undamped spring (with K_f k dt < 4 it stays bounded).
  c_z starts at 0 on contact (the robot code's ``xdot[2] = 0`` when advancing).
- ``"displacement"`` (ours, an option): the z displacement per period is K_f (F_dz - F_z),
  ``force_gain`` in m/N per period: one integrator fewer, a first-order loop whose gain K_f k
  must stay below 2 to converge.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FORCE_LAWS = ("velocity", "displacement")


@dataclass
class ControllerConfig:
    target_force: float = -20.0  # N, F_dz
    force_gain: float = 0.005  # K_f: (m/s)/N per period ("velocity"), m/N per period ("displacement")
    force_law: str = "velocity"  # "velocity" (eq. 5.6) or "displacement" (ours); see the module docstring
    speed: float = 0.02  # m/s, v_t
    contact_threshold: float = -2.0  # N: contact once F_z is below this
    lower_speed: float = 0.01  # m/s
    approach_height: float = 0.05  # m above the first / last waypoint
    approach_speed: float = 0.1  # m/s, free-space moves (approach, retreat)
    tolerance: float = 0.005  # m, waypoint reached in x, y
    max_step: float = 0.01  # m, largest z correction per period (a safety clamp; it bounds c_z dt too)

    def __post_init__(self):
        if self.force_law not in FORCE_LAWS:
            raise ValueError(f"force_law must be one of {FORCE_LAWS}, got {self.force_law!r}")
        for name in ("force_gain", "speed", "lower_speed", "approach_speed", "tolerance", "max_step"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")


@dataclass
class IroningController:
    """State machine over (M, 3) ``waypoints`` (m, base frame)."""

    waypoints: np.ndarray
    config: ControllerConfig = field(default_factory=ControllerConfig)
    phase: str = "approach"
    index: int = 0
    log: list = field(default_factory=list)
    velocity_z: float = 0.0  # m/s, c_z of eq. 5.6 ("velocity" law)

    def __post_init__(self):
        w = np.asarray(self.waypoints, float)
        if w.ndim != 2 or w.shape[1] != 3 or len(w) == 0 or not np.all(np.isfinite(w)):
            raise ValueError(f"waypoints must be a finite (M, 3) array of metres with M >= 1, got shape {w.shape}")
        self.waypoints = w

    def step(self, position: np.ndarray, force: np.ndarray, dt: float) -> np.ndarray:
        """The (3,) displacement (m) to apply this period, from the tool ``position`` (3,) m and
        the ``force`` (3,) N it exerts; ``dt`` s is the period."""
        p, f = np.asarray(position, float), np.asarray(force, float)
        if p.shape != (3,) or f.shape != (3,) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(f))):
            raise ValueError(f"position and force must be finite (3,) arrays, got {p.shape} and {f.shape}")
        if dt <= 0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        c, w = self.config, self.waypoints
        d = np.zeros(3)
        if self.phase == "approach":
            goal = w[0] + [0, 0, c.approach_height]
            d = _towards(p, goal, c.approach_speed * dt)
            if np.linalg.norm(goal - p) < 1e-4:
                self.phase = "lower"
        elif self.phase == "lower":
            if f[2] < c.contact_threshold:
                self.phase = "follow"
                self.velocity_z = 0.0
            else:
                d[2] = -c.lower_speed * dt
        elif self.phase == "follow":
            target = w[self.index]
            if np.linalg.norm((target - p)[:2]) < c.tolerance:
                self.index += 1
                if self.index == len(w):
                    self.phase = "retreat"
                    return np.zeros(3)
                target = w[self.index]
            heading = (target - p)[:2]
            dist = float(np.linalg.norm(heading))
            if dist > 0:
                d[:2] = heading / dist * min(c.speed * dt, dist)
            if c.force_law == "velocity":
                v_max = c.max_step / dt
                self.velocity_z = float(np.clip(self.velocity_z + c.force_gain * (c.target_force - f[2]), -v_max, v_max))
                d[2] = self.velocity_z * dt
            else:
                d[2] = float(np.clip(c.force_gain * (c.target_force - f[2]), -c.max_step, c.max_step))
        elif self.phase == "retreat":
            goal = np.r_[p[:2], w[-1][2] + c.approach_height]
            d = _towards(p, goal, c.approach_speed * dt)
            if np.linalg.norm(goal - p) < 1e-4:
                self.phase = "done"
        self.log.append((self.phase, p.copy(), f.copy(), d.copy()))
        return d


def _towards(p: np.ndarray, goal: np.ndarray, step: float) -> np.ndarray:
    v = goal - p
    n = float(np.linalg.norm(v))
    return v if n <= step else v / n * step
