"""Manipulation paths of thesis section 4.6 (eqs. 4.5-4.8) and the polygonal path of 6.4.1.

One module for the unfolding pick and place (`pipelines.unfold`) and the strip-folding scene
(`synth.scenes.strip`); it needs no simulator. Every function takes the pick and place points as
(3,) arrays in metres in any frame with z up, and returns the path as an (M, 3) polyline in
that frame, from the pick to the place point. `resample` spaces a polyline evenly by arc
length, which is how a robot (or the simulator) moves along it at constant speed.

Corrections to the printed equations (each is what the text around them describes):

- eq. 4.8 prints R = |P_pick + P_place| / 2; the circle through both points has
  R = |P_place - P_pick| / 2 (the printed form depends on where the origin is).
- eq. 4.7 with the printed direction starts at the place point (t = 0 gives mid + R u with u
  pointing from pick to place); we start at the pick point, so the path runs pick -> place.
- eqs. 4.6-4.8 use arctan(dy / dx), which loses the quadrant; we use the unit vector u from
  pick to place in the horizontal plane (atan2).
- eq. 4.6 prints P3 = P_place + (h - dz) / tan(beta) u, beyond the place point; the oblique
  lowering segment ends at the place point, so P3 lies before it: P_place - (...) u.

The triangular path is the trapezoidal one with P2 = P3 (thesis 6.4.1, footnote).
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class PathType(IntEnum):
    """The strip dataset's ``path_type`` codes (strip schema version 1, `datasets/README.md`)."""

    triangular = 0
    circular = 1
    trapezoidal = 2
    polygonal = 3


def _points(pick, place) -> tuple[np.ndarray, np.ndarray]:
    pick = np.asarray(pick, dtype=np.float64)
    place = np.asarray(place, dtype=np.float64)
    for name, p in (("pick", pick), ("place", place)):
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"{name} must be a finite (3,) point in metres, got shape {p.shape} {p.tolist()}")
    return pick, place


def _horizontal_direction(pick: np.ndarray, place: np.ndarray) -> tuple[np.ndarray, float]:
    """Unit vector from pick to place in the xy plane, and the horizontal distance (m)."""
    d = place[:2] - pick[:2]
    dist = float(np.hypot(*d))
    if dist < 1e-9:
        raise ValueError(f"pick {pick.tolist()} and place {place.tolist()} coincide horizontally; no direction to move in")
    return np.array([d[0] / dist, d[1] / dist, 0.0]), dist


def rectangular(pick, place, h: float) -> np.ndarray:
    """Eq. 4.5: lift by ``h`` (m), move level, lower onto the place point. (4, 3) polyline."""
    pick, place = _points(pick, place)
    if h < 0:
        raise ValueError(f"h must be >= 0 m, got {h}")
    top = pick[2] + h
    return np.array([pick, [pick[0], pick[1], top], [place[0], place[1], top], place])


def trapezoidal(pick, place, h: float, alpha: float, beta: float) -> np.ndarray:
    """Eq. 4.6: lift obliquely at ``alpha`` (rad above the horizontal) to height
    z_pick + ``h``, move level, lower at ``beta`` onto the place point. (4, 3) polyline.
    Raises ValueError when the two oblique segments would cross (use `triangular`)."""
    pick, place = _points(pick, place)
    if not (0 < alpha < np.pi / 2 and 0 < beta < np.pi / 2):
        raise ValueError(f"alpha and beta must lie in (0, pi/2) rad, got {alpha}, {beta}")
    u, dist = _horizontal_direction(pick, place)
    dz = place[2] - pick[2]
    if h < max(0.0, dz):
        raise ValueError(f"h = {h} m must reach the place height (dz = {dz:.4f} m) and be >= 0")
    run_up, run_down = h / np.tan(alpha), (h - dz) / np.tan(beta)
    if run_up + run_down > dist + 1e-12:
        raise ValueError(
            f"oblique segments ({run_up:.4f} + {run_down:.4f} m) exceed the distance {dist:.4f} m: lower h or steepen alpha/beta"
        )
    top = pick[2] + h
    p2 = pick + run_up * u
    p3 = place - run_down * u
    p2[2] = p3[2] = top
    return np.array([pick, p2, p3, place])


def triangular(pick, place, h: float, apex: float = 0.5) -> np.ndarray:
    """The trapezoidal path with P2 = P3: up to an apex at height z_pick + ``h`` placed at
    fraction ``apex`` of the horizontal distance, then down to the place point. (3, 3)."""
    pick, place = _points(pick, place)
    if not 0 < apex < 1:
        raise ValueError(f"apex must lie in (0, 1), got {apex}")
    if h < max(0.0, place[2] - pick[2]):
        raise ValueError(f"h = {h} m must be >= 0 and reach the place height")
    u, dist = _horizontal_direction(pick, place)
    top = pick + apex * dist * u
    top[2] = pick[2] + h
    return np.array([pick, top, place])


def circular(pick, place, n: int = 64, height_ratio: float = 1.0) -> np.ndarray:
    """Eqs. 4.7-4.8: the half circle of radius R = |place - pick| / 2 through both points,
    in the vertical plane that holds them, from pick to place. ``height_ratio`` scales its
    vertical semi-axis (1 = the thesis's circle; other values make a half ellipse). When the
    two points differ in height the diameter joins them (tilted), so both ends are exact;
    eq. 4.7 as printed starts and ends at their mean height. (n, 3)."""
    pick, place = _points(pick, place)
    if n < 2:
        raise ValueError(f"n must be >= 2 samples, got {n}")
    if height_ratio <= 0:
        raise ValueError(f"height_ratio must be > 0, got {height_ratio}")
    _horizontal_direction(pick, place)
    mid = (pick + place) / 2
    r = np.linalg.norm(place - pick) / 2
    along = (pick - place) / (2 * r)  # t = 0 at the pick point
    t = np.linspace(0.0, 1.0, n)
    pts = mid + r * np.cos(np.pi * t)[:, None] * along
    pts[:, 2] += height_ratio * r * np.sin(np.pi * t)
    pts[0], pts[-1] = pick, place
    return pts


def polygonal(pick, place, num_waypoints: int, height_ratio: float = 1.0, jitter: np.ndarray | None = None) -> np.ndarray:
    """The polygonal path of thesis 6.4.1: ``num_waypoints`` interior waypoints equally spaced
    (in angle) on the circular path of `circular`, each moved radially by ``jitter[k]`` x R
    (default none), joined by straight segments. (num_waypoints + 2, 3)."""
    pick, place = _points(pick, place)
    if num_waypoints < 1:
        raise ValueError(f"num_waypoints must be >= 1, got {num_waypoints}")
    jitter = np.zeros(num_waypoints) if jitter is None else np.asarray(jitter, dtype=np.float64)
    if jitter.shape != (num_waypoints,):
        raise ValueError(f"jitter must have shape ({num_waypoints},), got {jitter.shape}")
    arc = circular(pick, place, num_waypoints + 2, height_ratio)
    mid = (pick + place) / 2
    r = np.linalg.norm(place - pick) / 2
    inner = arc[1:-1]
    radial = inner - mid
    radial /= np.maximum(np.linalg.norm(radial, axis=1, keepdims=True), 1e-12)
    arc[1:-1] = inner + (jitter * r)[:, None] * radial
    return arc


def length(polyline: np.ndarray) -> float:
    """Arc length (m) of an (M, 3) polyline."""
    return float(np.linalg.norm(np.diff(np.asarray(polyline, float), axis=0), axis=1).sum())


def resample(polyline: np.ndarray, n: int) -> np.ndarray:
    """``n`` points evenly spaced by arc length along an (M, 3) polyline, ends included."""
    pts = np.asarray(polyline, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
        raise ValueError(f"polyline must be (M >= 2, 3), got shape {pts.shape}")
    if n < 2:
        raise ValueError(f"n must be >= 2, got {n}")
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    if s[-1] <= 0:
        return np.repeat(pts[:1], n, axis=0)
    q = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(q, s, pts[:, k]) for k in range(3)], axis=1)
