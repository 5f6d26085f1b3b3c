"""What every PyBullet scene shares: `PhysicsFailure`, the one error a scene raises when its
simulation leaves the physically plausible set; `World`, a private PyBullet connection with a
deformable world (gravity, time step, a private temp dir, cleanup); and `ClothWorld`, the
replay worlds' base with a pinhole sensor from an image size and a vertical field of view and
rendering with the TinyRenderer.

The dataset scenes (`synth.scenes`) and the replay worlds (`synth.replay`) all build on
`World`; the writer redraws an example that raised `PhysicsFailure`, a replay harness records
it as a failed trial."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from pipelines.geometry import Intrinsics, linearize_depth, opengl_projection_matrix, opengl_view_matrix


def vertex_normals(x: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """(V, 3) unit normals of a triangle mesh's vertices (area-weighted face normals; faces
    counter-clockwise seen from their front)."""
    f = np.cross(x[tris[:, 1]] - x[tris[:, 0]], x[tris[:, 2]] - x[tris[:, 0]])
    n = np.zeros_like(x)
    for k in range(3):
        np.add.at(n, tris[:, k], f)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


class PhysicsFailure(RuntimeError):
    """The simulation left the physically plausible set; ``reason`` is a short tag
    (``explosion``, ``nan``, ``below_floor``, ``through_board``, ...)."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


class World:
    """A fresh PyBullet DIRECT connection (``self.cid``, module ``self.pb``) reset as a
    deformable world with gravity -9.81 m/s^2 along z and time step ``dt`` (s); with
    ``substeps``, PyBullet's ``numSubSteps``; with ``prefix``, a private temp dir ``self.tmp``
    for mesh files, removed by `close`. ``self.time`` counts simulated seconds where a scene
    keeps it."""

    def __init__(self, dt: float, prefix: str | None = None, substeps: int | None = None):
        import pybullet as pb

        self.pb = pb
        self.tmp = Path(tempfile.mkdtemp(prefix=prefix)) if prefix else None
        self.cid = pb.connect(pb.DIRECT)
        pb.resetSimulation(pb.RESET_USE_DEFORMABLE_WORLD, physicsClientId=self.cid)
        pb.setGravity(0, 0, -9.81, physicsClientId=self.cid)
        pb.setTimeStep(dt, physicsClientId=self.cid)
        if substeps is not None:
            pb.setPhysicsEngineParameter(numSubSteps=substeps, physicsClientId=self.cid)
        self.time = 0.0

    def close(self) -> None:
        """Disconnect and remove the temp dir; a second call does nothing."""
        if getattr(self, "_closed", False):
            return
        self._closed = True
        self.pb.disconnect(physicsClientId=self.cid)
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class ClothWorld(World):
    """A replay world: `World` at ``cfg.dt`` with files in a private temp dir, and a sensor.
    ``cfg`` needs ``dt``, ``image_size`` (W, H) px and ``fov_deg`` (vertical)."""

    NEAR, FAR = 0.05, 5.0  # m, the render's clipping planes

    def __init__(self, cfg, prefix: str):
        super().__init__(cfg.dt, prefix)
        self.cfg = cfg

    def intrinsics(self) -> Intrinsics:
        w, h = self.cfg.image_size
        f = (h / 2) / np.tan(np.radians(self.cfg.fov_deg) / 2)
        return Intrinsics(f, f, w / 2, h / 2, w, h)

    def draw_proxy(self, x: np.ndarray, triangles: np.ndarray, half_thickness: float, rgb, old: int = -1) -> int:
        """Draw a cloth simulated elsewhere (MuJoCo) as a rigid PyBullet mesh of its vertices
        ``x`` (V, 3) m and ``triangles``, a shell of thickness 2 ``half_thickness`` (front faces
        that far along the vertex normals, back faces against them), colour ``rgb`` (0-255);
        removes body ``old`` first. Returns the new body id (what the segmentation mask shows)."""
        pb, c = self.pb, self.cid
        if old >= 0:
            pb.removeBody(old, physicsClientId=c)
        n = vertex_normals(x, triangles)
        verts = np.r_[x + half_thickness * n, x - half_thickness * n]
        idx = np.r_[triangles, triangles[:, ::-1] + len(x)]
        rgba = [v / 255 for v in rgb] + [1]
        vis = pb.createVisualShape(pb.GEOM_MESH, vertices=verts.tolist(), indices=idx.ravel().tolist(), rgbaColor=rgba,
                                   physicsClientId=c)  # fmt: skip
        return pb.createMultiBody(0, -1, vis, physicsClientId=c)

    def render_raw(self, world_from_camera: np.ndarray, segmentation: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """RGB (H, W, 3) uint8, noise-free depth (H, W) float64 m along the optical axis (0 where
        nothing is seen) and, with ``segmentation``, the body id of each pixel (-1 none)."""
        pb, intr = self.pb, self.intrinsics()
        _, _, rgba, buf, seg = pb.getCameraImage(
            intr.width, intr.height,
            viewMatrix=opengl_view_matrix(world_from_camera).T.ravel().tolist(),
            projectionMatrix=opengl_projection_matrix(intr, self.NEAR, self.FAR, 1.0).T.ravel().tolist(),
            renderer=pb.ER_TINY_RENDERER, lightDirection=[0.3, 0.2, 1.0], lightAmbientCoeff=0.55,
            lightDiffuseCoeff=0.45, lightSpecularCoeff=0.0, shadow=0,
            flags=0 if segmentation else pb.ER_NO_SEGMENTATION_MASK, physicsClientId=self.cid,
        )  # fmt: skip
        h, w = intr.height, intr.width
        rgb = np.asarray(rgba, np.uint8).reshape(h, w, 4)[..., :3].copy()
        depth = linearize_depth(np.asarray(buf, np.float64).reshape(h, w), self.NEAR, self.FAR)
        depth[depth > 0.999 * self.FAR] = 0.0
        body = None
        if segmentation:
            body = np.asarray(seg, np.int64).reshape(h, w)
            body = np.where(body >= 0, body & ((1 << 24) - 1), -1)
        return rgb, depth, body
