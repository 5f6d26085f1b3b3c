"""Probe of eq. 5.5's min-max normalisation (not a speed benchmark): table 7.5's perception
trial ``--index`` in PyBullet's scene, scanned over each board collision depth given, its exact WiLD values on the
segmented garment, their extremes and 1st/99th percentiles, and the JSI of the thesis band's
mask against the ground truth after min-max normalisation (the thesis's) and after
normalising between the 1st and 99th percentiles.

    python -m evaluation.diagnostics.iron_normalisation --index 9 --board-depths 0.03 0.12

Measured (docs/iron.md): the two settled scans differ by 60 garment points of 46 k; one
outlying point (WiLD 0.16, the next 0.35) set the minimum of the first and moved the WiLD JSI
from 0.50 to 0.23, while the percentile-normalised JSI stayed at 0.36.
"""

from __future__ import annotations

import argparse

import numpy as np


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--index", type=int, default=9)
    ap.add_argument("--board-depths", type=float, nargs="+", default=[0.03, 0.12])
    a = ap.parse_args(argv)
    from evaluation.iron.trials import IronSpec, jsi, world_for
    from pipelines.iron import plan_ironing, wild
    from pipelines.iron.path import BAND, wrinkle_mask
    from pipelines.iron.plan import board_frame_points
    from synth.replay.iron import IroningSceneConfig

    for depth in a.board_depths:
        scene = IroningSceneConfig(engine="pybullet", board_collision_depth=depth)
        world, rng = world_for(IronSpec("perception", a.index, 1 if a.index < 5 else 2, 0), scene)
        try:
            scan = world.scan(rng)
        finally:
            world.close()
        plan = plan_ironing(scan.points, scan.colors, method="voxel")
        g = plan.segmentation.garment
        local, vp = board_frame_points(scan.points[g], plan.segmentation.board)
        v = np.asarray(wild(local, method="exact", viewpoint=vp), float)
        s = np.sort(v[np.isfinite(v)])
        minmax = np.zeros(len(g), bool)
        minmax[g] = wrinkle_mask(v, BAND)
        lo, hi = np.percentile(s, [1, 99])
        norm = (v - lo) / (hi - lo)
        pct = np.zeros(len(g), bool)
        pct[g] = np.isfinite(v) & (norm > BAND[0]) & (norm < BAND[1])
        print(f"board collision depth {depth} m: {int(g.sum())} garment points; WiLD min {s[0]:.3f} (next {np.round(s[1:4], 3).tolist()}), "
              f"max {s[-1]:.3f}, 1st / 99th percentile {lo:.3f} / {hi:.3f}; thesis-band JSI: min-max {jsi(minmax, scan.wrinkle):.3f}, "
              f"percentile {jsi(pct, scan.wrinkle):.3f}")  # fmt: skip


if __name__ == "__main__":
    main()
