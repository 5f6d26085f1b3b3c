"""The ironing controller (thesis 5.4, eq. 5.6), independent of any simulator:
a robot calls `IroningController.step` every control period with the tool's position and the
measured force, and moves the tool by the returned displacement.

Frames and signs: positions (m) in the robot's base frame with z up (away from the board);
``force`` (N) is what the tool exerts on the surface, so pressing down reads negative and the
thesis's target is F_d = -20 N. Phases: ``approach`` (to ``approach_height`` above the first
waypoint), ``lower`` (down at ``lower_speed`` until F_z < ``contact_threshold``), ``follow``
(eq. 5.6: in x, y the displacement v_t dt towards the next waypoint; in z the increment
K_f (F_dz - F_z), so the height settles where the pressing force equals the target; a waypoint
is reached within ``tolerance`` in x, y), ``retreat`` (up to ``approach_height``), ``done``.

K_f is the z displacement (m) per newton of force error per control period: the loop's gain
is K_f times the stiffness of board and garment (N/m) and must stay below 2 to converge
(0.005 m/N, the thesis's robot, suits a contact of up to ~400 N/m at one step per period).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class ControllerConfig:
    target_force: float = -20.0  # N, F_dz
    force_gain: float = 0.005  # m/N per period, K_f
    speed: float = 0.02  # m/s, v_t
    contact_threshold: float = -2.0  # N: contact once F_z is below this
    lower_speed: float = 0.01  # m/s
    approach_height: float = 0.05  # m above the first / last waypoint
    approach_speed: float = 0.1  # m/s, free-space moves (approach, retreat)
    tolerance: float = 0.005  # m, waypoint reached in x, y
    max_step: float = 0.01  # m, largest z correction per period (a safety clamp)


@dataclass
class IroningController:
    """State machine over (M, 3) ``waypoints`` (m, base frame)."""

    waypoints: np.ndarray
    config: ControllerConfig = field(default_factory=ControllerConfig)
    phase: str = "approach"
    index: int = 0
    log: list = field(default_factory=list)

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
