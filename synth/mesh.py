"""Cloth meshes written as OBJ files for `pybullet.loadSoftBody` (which only loads files)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np


def grid_vertices(n: int) -> np.ndarray:
    """(n*n, 3) vertices of a unit square grid in its own plane (z = 0), centred at the
    origin, row-major: vertex k = j * n + i sits at (x_i, y_j)."""
    xs = np.linspace(-0.5, 0.5, n)
    yy, xx = np.meshgrid(xs, xs, indexing="ij")
    return np.c_[xx.ravel(), yy.ravel(), np.zeros(n * n)]


def grid_faces(n: int) -> np.ndarray:
    """(2 (n-1)^2, 3) zero-based triangles of `grid_vertices`, counter-clockwise seen from +z."""
    faces = []
    for j in range(n - 1):
        for i in range(n - 1):
            a = j * n + i
            faces += [(a, a + 1, a + n + 1), (a, a + n + 1, a + n)]
    return np.array(faces)


def grid_obj(n: int, cache_dir: str | os.PathLike | None = None) -> Path:
    """Path of a unit-grid OBJ with n x n vertices, written once (atomically) into a cache."""
    root = Path(cache_dir or Path(tempfile.gettempdir()) / "laundrylab-meshes")
    root.mkdir(parents=True, exist_ok=True)
    path = root / f"grid_{n}.obj"
    if not path.exists():
        lines = [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in grid_vertices(n)]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in grid_faces(n)]
        fd, tmp = tempfile.mkstemp(dir=root, suffix=".obj.tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write("\n".join(lines) + "\n")
        os.replace(tmp, path)
    return path
