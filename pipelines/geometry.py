"""Camera models shared by the simulator scenes and the robot-facing pipelines.

This module needs no simulator (numpy only), so `synth/` and `pipelines/` both import it.

Conventions: camera frames follow OpenCV (x right, y down, z forward); a pose
``A_from_B`` is a 4x4 homogeneous matrix that maps points in frame B to frame A; all lengths
are metres, all angles radians.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Blender cameras look along their local -z with +y up; OpenCV looks along +z with y down.
_BLENDER_TO_CV = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels; ``width`` x ``height`` is the image size in pixels."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def as_array(self) -> np.ndarray:
        """(fx, fy, cx, cy, width, height) as float64, the order of the HDF5 attribute."""
        return np.array([self.fx, self.fy, self.cx, self.cy, self.width, self.height], float)

    @classmethod
    def from_array(cls, a) -> Intrinsics:
        """The inverse of `as_array`: (fx, fy, cx, cy, width, height), e.g. a file's
        ``camera_intrinsics`` attribute."""
        v = np.asarray(a, float)
        if v.shape != (6,):
            raise ValueError(f"intrinsics must be (fx, fy, cx, cy, width, height), 6 values; got shape {v.shape}")
        fx, fy, cx, cy, w, h = (float(x) for x in v)
        return cls(fx, fy, cx, cy, int(w), int(h))

    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix K."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])


def euler_xyz_matrix(euler: np.ndarray | list[float]) -> np.ndarray:
    """Rotation matrix of Blender's XYZ Euler angles (radians): R = Rz(c) @ Ry(b) @ Rx(a)."""
    a, b, c = (float(v) for v in euler)
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return rz @ ry @ rx


def pose_from_blender(position: np.ndarray | list[float], euler_xyz: np.ndarray | list[float]) -> np.ndarray:
    """world_from_camera (OpenCV axes) of a Blender camera at ``position`` (m) with XYZ Euler
    rotation ``euler_xyz`` (rad)."""
    pose = np.eye(4)
    pose[:3, :3] = euler_xyz_matrix(euler_xyz) @ _BLENDER_TO_CV
    pose[:3, 3] = np.asarray(position, float)
    return pose


def opengl_view_matrix(world_from_camera: np.ndarray) -> np.ndarray:
    """The OpenGL view matrix (eye-from-world, eye axes x right, y up, z backwards) of a
    camera pose given as world_from_camera in OpenCV axes."""
    camera_from_world = np.linalg.inv(world_from_camera)
    return np.diag([1.0, -1.0, -1.0, 1.0]) @ camera_from_world


#: PyBullet's TinyRenderer (3.2.7) returns images one row up from the pinhole model of the
#: projection matrix it was given: row v shows what the model puts at row v + 1 (measured:
#: the backprojected table plane is exact to 1 um with cy - 1 and off by 0.5-2.5 mm with cy;
#: columns are exact). Pass ``row_shift=TINY_RENDERER_ROW_SHIFT`` to compensate.
TINY_RENDERER_ROW_SHIFT = 1.0


def opengl_projection_matrix(intr: Intrinsics, near: float, far: float, row_shift: float = 0.0) -> np.ndarray:
    """OpenGL projection matrix of pinhole ``intr`` (principal point included), with image
    row 0 at the top as returned by renderers that flip to image order. ``row_shift`` (px)
    moves the principal point down to cancel a renderer's row offset (see
    `TINY_RENDERER_ROW_SHIFT`); the hanging dataset (v1) was rendered without it."""
    w, h = intr.width, intr.height
    return np.array(
        [
            [2 * intr.fx / w, 0, 1 - 2 * intr.cx / w, 0],
            [0, 2 * intr.fy / h, 2 * (intr.cy + row_shift) / h - 1, 0],
            [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)],
            [0, 0, -1, 0],
        ]
    )


def linearize_depth(buffer: np.ndarray, near: float, far: float) -> np.ndarray:
    """Metric z-depth (m, along the optical axis) from an OpenGL depth buffer in [0, 1].
    Buffer value 1 (nothing seen) maps to ``far``."""
    d = np.asarray(buffer, np.float64)
    return far * near / (far - (far - near) * d)


def project(points_world: np.ndarray, world_from_camera: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """Pixel coordinates (u = column, v = row) and z-depth (m) of (N, 3) world points: (N, 3)."""
    pts = np.asarray(points_world, float).reshape(-1, 3)
    cam = (np.linalg.inv(world_from_camera) @ np.c_[pts, np.ones(len(pts))].T).T[:, :3]
    z = cam[:, 2]
    u = intr.fx * cam[:, 0] / z + intr.cx
    v = intr.fy * cam[:, 1] / z + intr.cy
    return np.c_[u, v, z]


def backproject(depth: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """Camera-frame points (H, W, 3) in metres (OpenCV axes) of a z-depth image (H, W) in metres."""
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    z = np.asarray(depth, np.float64)
    return np.stack([(u - intr.cx) * z / intr.fx, (v - intr.cy) * z / intr.fy, z], axis=-1)


def look_at_pose(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """world_from_camera (OpenCV axes) of a camera at ``eye`` looking at ``target`` with the
    image's up direction towards +z."""
    forward = target - eye
    forward = forward / np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-9:
        right = np.array([0.0, -1.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, down, forward, eye
    return pose
