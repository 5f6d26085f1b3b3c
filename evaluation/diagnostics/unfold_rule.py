"""The fold-edge rules of `pipelines.unfold.plan_unfold` on synthetic folds
(`evaluation.unfold.folded_maps`: four garment outlines, one random fold each, known fold line):
per method and outline, the share of maps whose pick lies on the flap and whose place lies within
5 cm of the pick's mirror about the true fold line.

    python -m evaluation.diagnostics.unfold_rule [--maps 400] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def measure(maps: int, seed: int = 0, methods=("thesis", "ours")) -> dict:
    """{method: {shape: success share, "all": share}} over ``maps`` maps (outlines in turn)."""
    from evaluation.unfold.folded_maps import SHAPES, folded_map, judge
    from pipelines.unfold import plan_unfold

    rng = np.random.default_rng(seed)
    hits: dict = {m: {s: [] for s in SHAPES} for m in methods}
    for i in range(maps):
        fm = folded_map(rng, SHAPES[i % len(SHAPES)])
        for m in methods:
            p = plan_unfold(fm.height, fm.mask, fm.resolution, method=m)
            hits[m][fm.shape].append(judge(fm, p.pick_px, p.place_px))
    out = {}
    for m in methods:
        out[m] = {s: float(np.mean(v)) for s, v in hits[m].items() if v}
        out[m]["all"] = float(np.mean([x for v in hits[m].values() for x in v]))
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--maps", type=int, default=400)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    if a.maps < 1:
        raise SystemExit(f"--maps must be >= 1, got {a.maps}")
    t0 = time.perf_counter()
    res = measure(a.maps, a.seed)
    shapes = [k for k in next(iter(res.values())) if k != "all"]
    print(f"{a.maps} maps (seed {a.seed}), pick on the flap and place within 5 cm, % ({time.perf_counter() - t0:.0f} s)")
    print("| method | " + " | ".join(shapes) + " | all |")
    print("|---" * (len(shapes) + 2) + "|")
    for m, r in res.items():
        print(f"| {m} | " + " | ".join(f"{100 * r[s]:.1f}" for s in shapes) + f" | {100 * r['all']:.1f} |")


if __name__ == "__main__":
    main()
