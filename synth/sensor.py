"""A structured-light depth-sensor model applied to a rendered metric depth image.

Three effects, as Kinect-class sensors show them:

- axial noise growing with distance, sigma(z) = scale * (0.0012 + 0.0019 (z - 0.4)^2) m
  (Nguyen, Izadi and Lovell, 3DIMPVT 2012, fitted on a Kinect v1);
- missing pixels where the surface is seen at a grazing angle (angle between the surface
  normal, estimated from the depth image, and the viewing ray above ``grazing_deg``);
- missing pixels along depth discontinuities (a neighbour differs by more than ``edge_jump``
  metres), each dropped with probability ``edge_dropout`` (the projector's shadow band).

Missing pixels hold the far-clip distance, like pixels that see nothing, so the published
invariant of the depth dataset (never NaN, background = far clip) still holds.
"""

from __future__ import annotations

import numpy as np

from pipelines.geometry import Intrinsics, backproject


def axial_sigma(z: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """Axial noise standard deviation (m) at z-depth ``z`` (m)."""
    return scale * (0.0012 + 0.0019 * (z - 0.4) ** 2)


def apply(
    depth: np.ndarray,
    intr: Intrinsics,
    far: float,
    rng: np.random.Generator,
    noise_scale: float,
    grazing_deg: float,
    edge_dropout: float,
    edge_jump: float,
) -> np.ndarray:
    """Noisy copy of ``depth`` ((H, W) float metres, background == ``far``), float32."""
    depth = np.asarray(depth, np.float64)
    valid = depth < far * 0.999
    pts = backproject(depth, intr)
    du = np.gradient(pts, axis=1)
    dv = np.gradient(pts, axis=0)
    normal = np.cross(du, dv)
    norm = np.linalg.norm(normal, axis=-1)
    ray = pts / np.maximum(np.linalg.norm(pts, axis=-1, keepdims=True), 1e-9)
    cos = np.abs(np.sum(normal * ray, axis=-1)) / np.maximum(norm, 1e-12)
    jump = np.zeros_like(valid)
    dz_x = np.abs(np.diff(depth, axis=1)) > edge_jump
    dz_y = np.abs(np.diff(depth, axis=0)) > edge_jump
    jump[:, 1:] |= dz_x
    jump[:, :-1] |= dz_x
    jump[1:, :] |= dz_y
    jump[:-1, :] |= dz_y
    edge = jump & (rng.random(depth.shape) < edge_dropout)
    # Normals across a discontinuity are meaningless: edge pixels are the edge model's.
    grazing = (cos < np.cos(np.deg2rad(grazing_deg))) & ~jump

    noisy = depth + rng.normal(0.0, 1.0, depth.shape) * axial_sigma(depth, noise_scale)
    drop = ~valid | grazing | edge
    noisy[drop] = far
    return noisy.astype(np.float32)
