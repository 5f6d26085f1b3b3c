"""Benchmark of `pipelines.unfold.plan_unfold` on a 640 x 480 height map, one core.

    python bench/plan_unfold.py [--repeats 10]

Target (issue): at most 50 ms per plan on one core. The map: a folded garment (a 2 x 1.6 m
map at 5 mm/px would be 400 x 320; this one is the issue's 640 x 480) covering about half of
it, one layer 4 mm, a flap of two layers, 1 mm sensor noise. Prints the time per stage for
both methods (thesis: watershed + bumpiness; ours: threshold + steps rule) and, measured in
the same run, the baseline the issue names: the watershed regions merged by scikit-image's
region-adjacency graph (`rag_mean_color` + `merge_hierarchical`), the merge a prototype spent
1.4 s in; the ratio baseline / ours-thesis.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np


def folded_map(seed: int = 0) -> np.ndarray:
    import cv2

    rng = np.random.default_rng(seed)
    h = np.zeros((480, 640), np.float32)
    body = np.array([[120, 100], [520, 90], [560, 380], [100, 400]], np.int32)  # (x, y) = (col, row)
    cv2.fillPoly(h, [body], 0.004)
    flap = np.array([[330, 95], [520, 90], [545, 260], [360, 250]], np.int32)
    cv2.fillPoly(h, [flap], 0.008)
    m = h > 0
    h[m] += rng.normal(0, 0.001, int(m.sum())).astype(np.float32)
    return np.clip(h, 0, None)


def timed(fn, repeats: int) -> tuple[float, object]:
    out = fn()  # warm-up (imports, caches)
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        t.append(time.perf_counter() - t0)
    return float(np.median(t)), out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=10)
    args = ap.parse_args()
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core
    except (AttributeError, OSError):
        pass
    from skimage import graph

    from pipelines.unfold import plan_unfold
    from pipelines.unfold.clustering import cluster_heights, threshold_clusters
    from pipelines.unfold.contour import garment_contour

    h = folded_map()
    m = h > 0
    print(f"map {h.shape[1]} x {h.shape[0]}, garment {m.mean():.0%} of it, one core")
    for name in ("thesis", "ours"):
        t, plan = timed(lambda name=name: plan_unfold(h, method=name), args.repeats)
        print(f"plan_unfold ({name}): {t * 1e3:.1f} ms (target 50), fold edge {plan.fold_edge}, pick {plan.pick_px}")
    tc, _ = timed(lambda: garment_contour(m), args.repeats)
    tw, cl = timed(lambda: cluster_heights(h, m), args.repeats)
    tt, _ = timed(lambda: threshold_clusters(h, m, 0.004), args.repeats)
    print(f"  stages: contour {tc * 1e3:.1f} ms, watershed clustering {tw * 1e3:.1f} ms ({cl.labels.max()} regions), "
          f"threshold clustering {tt * 1e3:.1f} ms")  # fmt: skip

    def rag_merge():
        g = graph.rag_mean_color(np.dstack([h] * 3), cl.labels, mode="distance")

        def weight(gr, src, dst, n):
            d = gr.nodes[dst]["mean color"] - gr.nodes[n]["mean color"]
            return {"weight": float(np.linalg.norm(d))}

        def merge(gr, src, dst):
            gr.nodes[dst]["total color"] += gr.nodes[src]["total color"]
            gr.nodes[dst]["pixel count"] += gr.nodes[src]["pixel count"]
            gr.nodes[dst]["mean color"] = gr.nodes[dst]["total color"] / gr.nodes[dst]["pixel count"]

        return graph.merge_hierarchical(cl.labels, g, thresh=0.002, rag_copy=False, in_place_merge=True,
                                        merge_func=merge, weight_func=weight)  # fmt: skip

    tb, _ = timed(rag_merge, max(1, args.repeats // 5))
    t_thesis, _ = timed(lambda: plan_unfold(h), args.repeats)
    print(f"baseline, the watershed regions merged by a region-adjacency graph: {tb * 1e3:.0f} ms for the merge alone")
    print(f"ratio (watershed + RAG merge + rest) / plan_unfold thesis: {(tb + t_thesis) / t_thesis:.1f}x")


if __name__ == "__main__":
    main()
