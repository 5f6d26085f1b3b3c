"""Benchmark of WiLD (exact vs voxel) and RSD on one cloud; the whole perception chain.

    python bench/wild.py [--points 1000000] [--skip-exact] [--skip-rsd]

The cloud: a 1.0 x 0.6 m garment on a board with two soft wrinkles (Gaussian ridges, 1.5 cm
high, 4 cm wide) and 0.3 mm noise, sampled uniformly at random to ``--points``. Prints, in one
run: normals (exact, voxel), WiLD exact and voxel given the same normals, the JSI of their
thesis-band wrinkle masks (target >= 0.95), the ratio exact / voxel, RSD's time on the same
cloud, and `plan_ironing` end to end on the garment with a board and a
floor (``scene_cloud``) (target: WiLD voxel <= 1 s, the chain <= 5 s on 2 cores).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def garment_cloud(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    xy = rng.uniform([-0.5, -0.3], [0.5, 0.3], (n, 2))
    z = 0.015 * np.exp(-(((xy[:, 1] - 0.1) / 0.04) ** 2)) * (xy[:, 0] > -0.3)
    z += 0.012 * np.exp(-(((xy[:, 0] - 0.2) / 0.04) ** 2)) * (xy[:, 1] < 0.0)
    return np.c_[xy, z + rng.normal(0, 0.0003, n)]


def scene_cloud(n_garment: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """An ironing scene around `garment_cloud`: the garment 4 mm above a 1.3 x 0.8 m board top
    (z = 0), the floor 0.9 m below, 0.3 mm noise; board, floor and garment coloured apart.
    Returns (N, 3) points m and (N, 3) uint8 colours."""
    rng = np.random.default_rng(seed + 1)
    g = garment_cloud(n_garment, seed) + [0, 0, 0.004]
    board = np.c_[rng.uniform([-0.65, -0.4], [0.65, 0.4], (n_garment // 4, 2)), rng.normal(0, 0.0003, n_garment // 4)]
    board = board[(np.abs(board[:, 0]) > 0.5) | (np.abs(board[:, 1]) > 0.3)]  # the garment hides the rest
    floor = np.c_[rng.uniform([-1.5, -1.5], [1.5, 1.5], (n_garment // 4, 2)), rng.normal(-0.9, 0.0003, n_garment // 4)]
    pts = np.concatenate([g, board, floor])
    col = np.concatenate([np.tile([40, 120, 60], (len(g), 1)), np.tile([170, 180, 200], (len(board), 1)),
                          np.tile([90, 85, 80], (len(floor), 1))]).astype(np.uint8)  # fmt: skip
    return pts, col


def t(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--skip-exact", action="store_true")
    ap.add_argument("--skip-rsd", action="store_true")
    ap.add_argument("--skip-chain", action="store_true")
    a = ap.parse_args()
    from pipelines.iron import normals, rsd, wild, wrinkle_mask

    pts = garment_cloud(a.points)
    vp = np.array([0, 0, 1.0])
    print(f"{len(pts)} points")
    tn_v, n_v = t(lambda: normals(pts, 0.02, vp, method="voxel"))
    print(f"normals voxel: {tn_v:.2f} s")
    tw_v, w_v = t(lambda: wild(pts, method="voxel", point_normals=n_v))
    print(f"WiLD voxel (given normals): {tw_v:.2f} s (target 1 s)")
    if not a.skip_exact:
        tw_e, w_e = t(lambda: wild(pts, method="exact", point_normals=n_v))
        me, mv = wrinkle_mask(w_e), wrinkle_mask(w_v)
        jsi = (me & mv).sum() / max((me | mv).sum(), 1)
        print(f"WiLD exact (same normals): {tw_e:.2f} s; exact / voxel {tw_e / tw_v:.1f}x; mask JSI {jsi:.3f} (target 0.95)")
    if not a.skip_rsd:
        tr, _ = t(lambda: rsd(pts, point_normals=n_v))
        print(f"RSD (same normals, radius 0.03, plane radius 0.1): {tr:.2f} s")
    if not a.skip_chain:
        from pipelines.iron import plan_ironing

        scene, colours = scene_cloud(a.points)
        tc, plan = t(lambda: plan_ironing(scene, colours))
        stages = ", ".join(f"{k} {v:.2f} s" for k, v in plan.stages.get("seconds", {}).items())
        print(f"plan_ironing on a {a.points}-point garment ({len(scene)} points with board and floor): {tc:.2f} s "
              f"(target 5 s); {stages}; {len(plan.waypoints)} waypoints")  # fmt: skip


if __name__ == "__main__":
    main()
