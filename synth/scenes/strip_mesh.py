"""What the strip scene's two simulators share: the strip's grid meshes, OBJ files, and the
PyBullet TinyRenderer pass that draws a frame's albedo and depth with the frame's textures.

Strip frame (as `synth.scenes.strip`): origin at the fixed end's midline point, x along the
flat strip, y across, z up; metres.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from pipelines.geometry import TINY_RENDERER_ROW_SHIFT, Intrinsics, linearize_depth, opengl_projection_matrix, opengl_view_matrix


def strip_grid(nodes: tuple[int, int], length: float, width: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices (n_along * n_across, 3) (row-major across: k = j * n_along + i, at x_i along,
    y_j across, z = 0), texture coordinates (same rows, 2) and triangles (M, 3), zero-based,
    counter-clockwise seen from +z, every cell cut along the same diagonal."""
    na, nc = nodes
    xs = np.linspace(0.0, length, na)
    ys = np.linspace(-width / 2, width / 2, nc)
    yy, xx = np.meshgrid(ys, xs, indexing="ij")
    verts = np.c_[xx.ravel(), yy.ravel(), np.zeros(na * nc)]
    vv, uu = np.meshgrid(np.linspace(0, 1, nc), np.linspace(0, 1, na), indexing="ij")
    uv = np.c_[uu.ravel(), vv.ravel()]
    faces = []
    for j in range(nc - 1):
        for i in range(na - 1):
            a = j * na + i
            faces += [(a, a + 1, a + na + 1), (a, a + na + 1, a + na)]
    return verts, uv, np.array(faces)


def alternating_triangles(nodes: tuple[int, int]) -> np.ndarray:
    """Triangles (M, 3) of `strip_grid`'s vertices with the cells' diagonals alternating
    (a chequer of the two cuts), counter-clockwise seen from +z. A simulation mesh cut along
    one diagonal everywhere is stiffer in shear one way than the other: a MuJoCo flex strip of
    3 nodes across drifted 11 mm sideways over one fold."""
    na, nc = nodes
    faces = []
    for j in range(nc - 1):
        for i in range(na - 1):
            a = j * na + i
            if (i + j) % 2 == 0:
                faces += [(a, a + 1, a + na + 1), (a, a + na + 1, a + na)]
            else:
                faces += [(a, a + 1, a + na), (a + 1, a + na + 1, a + na)]
    return np.array(faces)


def resample_grid(x: np.ndarray, nodes: tuple[int, int], out: tuple[int, int]) -> np.ndarray:
    """A `strip_grid`-ordered vertex array ``x`` (na * nc, 3) of a ``nodes`` (na, nc) grid,
    interpolated bilinearly in the grid's parameters onto an ``out`` (ma, mc) grid (its even
    parameter steps), in `strip_grid`'s order: (ma * mc, 3)."""
    na, nc = nodes
    ma, mc = out
    g = np.asarray(x, float).reshape(nc, na, 3)
    ua, uc = np.linspace(0, na - 1, ma), np.linspace(0, nc - 1, mc)
    ia, ic = np.minimum(ua.astype(int), na - 2), np.minimum(uc.astype(int), nc - 2)
    ta, tc = (ua - ia)[None, :, None], (uc - ic)[:, None, None]
    a0 = g[:, ia] * (1 - ta) + g[:, ia + 1] * ta  # (nc, ma, 3)
    r = a0[ic] * (1 - tc) + a0[ic + 1] * tc  # (mc, ma, 3)
    return r.reshape(-1, 3)


def write_obj(path: Path, verts: np.ndarray, uv: np.ndarray | None, faces: np.ndarray) -> None:
    lines = [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in verts]
    if uv is not None:
        lines += [f"vt {u:.9f} {v:.9f}" for u, v in uv]
        lines += [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}" for a, b, c in faces]
    else:
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def apply_texture(world, body: int, texture: np.ndarray, name: str) -> None:
    """Give PyBullet body ``body`` of ``world`` (a `synth.world.World`) the RGB uint8
    ``texture`` (through a temporary BMP in ``world.tmp``)."""
    pb, c = world.pb, world.cid
    f = world.tmp / f"{name}.bmp"
    cv2.imwrite(str(f), cv2.cvtColor(texture, cv2.COLOR_RGB2BGR))
    t = pb.loadTexture(str(f), physicsClientId=c)
    f.unlink()
    pb.changeVisualShape(body, -1, textureUniqueId=t, rgbaColor=[1, 1, 1, 1], physicsClientId=c)


def camera_image(world, pose: np.ndarray, intr: Intrinsics, near: float, far: float) -> tuple[np.ndarray, np.ndarray]:
    """Albedo (H, W, 3) uint8 and z-depth (H, W) m (``far`` where nothing is seen) of
    ``world``'s PyBullet scene from strip_from_camera ``pose`` (4, 4): the TinyRenderer with
    ambient light only (shading is the scene's own, from the depth)."""
    pb = world.pb
    _, _, rgba, buf, _ = pb.getCameraImage(
        intr.width,
        intr.height,
        viewMatrix=opengl_view_matrix(pose).T.ravel().tolist(),
        projectionMatrix=opengl_projection_matrix(intr, near, far, TINY_RENDERER_ROW_SHIFT).T.ravel().tolist(),
        renderer=pb.ER_TINY_RENDERER,
        lightAmbientCoeff=1.0,
        lightDiffuseCoeff=0.0,
        lightSpecularCoeff=0.0,
        shadow=0,
        flags=pb.ER_NO_SEGMENTATION_MASK,  # a second raster pass; the mask comes from depth
        physicsClientId=world.cid,
    )
    h, w = intr.height, intr.width
    albedo = np.asarray(rgba, np.uint8).reshape(h, w, 4)[..., :3]
    depth = linearize_depth(np.asarray(buf, np.float64).reshape(h, w), near, far)
    return albedo, depth


#: px: a strip drawn thinner than this where a label point lies may leave it off the mask
EDGE_ON_PX = 1.0


def edge_on_points(vertices: np.ndarray, nodes: tuple[int, int], midline: np.ndarray, pose: np.ndarray, intr: Intrinsics) -> int:
    """How many of the label points ``midline`` (na, 3) (strip frame, m) that project inside the
    image lie where the drawn strip is seen edge-on: the strip's full width there, foreshortened
    by the angle between its surface and the view ray, projects to less than `EDGE_ON_PX`
    pixels, ``(f / z) * width * |cos(normal, ray)| < 1``. The rasteriser covers no pixel centre
    of so thin a sliver, so a correct label there falls off the mask.

    ``vertices``: the drawn mesh (na * nc, 3), `strip_grid` order of ``nodes`` = (na, nc);
    ``pose``: strip_from_camera (4, 4) (OpenCV axes); ``intr``: the frame's intrinsics."""
    na, nc = nodes
    grid = np.asarray(vertices, np.float64).reshape(nc, na, 3)
    across = grid[-1] - grid[0]  # (na, 3): edge to edge
    mid = np.asarray(midline, np.float64)
    along = np.gradient(mid, axis=0)
    normal = np.cross(along, across)
    width = np.linalg.norm(across, axis=1)
    cam = (mid - pose[:3, 3]) @ pose[:3, :3]
    z = cam[:, 2]
    front = z > 1e-6
    zs = np.where(front, z, 1.0)
    u = intr.fx * cam[:, 0] / zs + intr.cx
    v = intr.fy * cam[:, 1] / zs + intr.cy
    inside = front & (u >= 0) & (u < intr.width) & (v >= 0) & (v < intr.height)
    ray = mid - pose[:3, 3]
    cos = np.abs(np.sum(normal * ray, axis=1)) / np.maximum(np.linalg.norm(normal, axis=1) * np.linalg.norm(ray, axis=1), 1e-12)
    thin = max(intr.fx, intr.fy) / zs * width * cos < EDGE_ON_PX
    return int(np.sum(inside & thin))
