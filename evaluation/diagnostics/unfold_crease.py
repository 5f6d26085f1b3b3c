"""Probe of the thesis's watershed clustering on the replays' folded garments (not a speed
benchmark). Two parts:

- From committed rows (no simulation): for each report and variant, the thesis method's first
  observations: the median share of the garment in the watershed's highest region (seeded at the
  highest cell), how often that region is a sliver (under ``--sliver`` of the garment), and the
  clustering stage's success (the region lies mostly on two layers or more) for slivers and
  for the rest.

      python -m evaluation.diagnostics.unfold_crease reports/unfold_pybullet reports/unfold

- With ``--trial CATEGORY INDEX``: that trial's garment folded as in the harness (its seed, its
  fold count from the table 7.3/7.4 mix), observed once by each variant; prints the cloth's
  highest node, the heightmap's extremes, the highest region's cells and where they lie in the
  true layer map, and the median height of one- and two-layer cells (m above the table).

      python -m evaluation.diagnostics.unfold_crease --trial pants 1 [--engine mujoco] [--max-edge 0.05]

Measured (docs/cloth.md, "Why the thesis's clustering falls on MuJoCo").
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def sliver_stats(rows: list[dict], sliver: float = 0.02, method: str = "thesis") -> dict[str, dict]:
    """Per variant, over ``method``'s rows with a first observation and no error: ``trials``,
    ``share_median`` (the highest region's share of the garment), ``sliver_share`` (how often it
    is under ``sliver``), ``clustering_sliver`` / ``clustering_rest`` (the clustering stage's
    success rate among slivers / the rest; None where there is none)."""
    out: dict[str, dict] = {}
    for variant in sorted({r["spec"]["variant"] for r in rows}):
        sel = [r for r in rows if r["spec"]["variant"] == variant and r["spec"]["method"] == method and not r.get("error")
               and r.get("observations") and "highest_region_share" in r["observations"][0]]  # fmt: skip
        if not sel:
            continue
        share = np.array([r["observations"][0]["highest_region_share"] for r in sel], float)
        ok = np.array([r["highest_on_fold"] >= 0.5 for r in sel])
        small = share < sliver
        out[variant] = {"trials": len(sel), "share_median": float(np.median(share)), "sliver_share": float(small.mean()),
                        "clustering_sliver": float(ok[small].mean()) if small.any() else None,
                        "clustering_rest": float(ok[~small].mean()) if (~small).any() else None}  # fmt: skip
    return out


def _fmt(v) -> str:
    return "-" if v is None else f"{100 * v:.0f}%"


def report_folders(folders: list[str], sliver: float) -> None:
    for f in folders:
        path = Path(f) / "trials.jsonl"
        if not path.is_file():
            raise SystemExit(f"{path} is missing: expected a report folder written by `evaluate.py task=unfold`")
        rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        for variant, s in sliver_stats(rows, sliver).items():
            print(f"{f} {variant}: {s['trials']} trials, highest region median {100 * s['share_median']:.1f}% of the garment, "
                  f"slivers (< {100 * sliver:g}%) {_fmt(s['sliver_share'])}; clustering ok: slivers {_fmt(s['clustering_sliver'])}, "
                  f"the rest {_fmt(s['clustering_rest'])}")  # fmt: skip


def trace_trial(category: str, index: int, engine: str, seed: int = 0, max_edge: float | None = None, crease_edge: float = 0.0) -> None:
    from evaluation.unfold import trials as T
    from synth.replay.garments import CATEGORIES
    from synth.replay.unfold import SceneConfig, ideal_folds, make_world

    if category not in CATEGORIES:
        raise SystemExit(f"--trial: category must be one of {CATEGORIES}, got {category!r}")
    folds = T.fold_counts(5, 20)[index] if 0 <= index < 20 else None
    if folds is None:
        raise SystemExit(f"--trial: index must be in 0..19 (table 7.4's trials), got {index}")
    scene = SceneConfig(engine=engine, **({} if max_edge is None else {"max_edge": max_edge}),
                        **({"crease_edge": crease_edge} if crease_edge else {}))  # fmt: skip
    cat = CATEGORIES.index(category)
    garment, fold_params = T.draw_trial(category, index, seed, folds, scene)  # as `evaluation.unfold.trials.run_trial`
    t0 = time.perf_counter()
    with make_world(garment, scene) as w:
        w.settle(0.3)
        lines = [w.fold(normal_deg, flap) for normal_deg, flap in fold_params]
        ideal = [s for _, s in ideal_folds(garment.vertices, fold_params)]
        x = w.nodes()
        last = lines[-1]
        nrm = np.array([np.cos(np.radians(last["normal_deg"])), np.sin(np.radians(last["normal_deg"]))])
        near = np.abs(x[:, :2] @ nrm - last["line_offset_m"]) < 0.04
        print(f"  set-up {time.perf_counter() - t0:.0f} s wall; fold line offsets (m) simulated "
              f"{[round(ln['line_offset_m'], 4) for ln in lines]}, ideal {[round(v, 4) for v in ideal]}; "
              f"the last crease's highest node (within 4 cm of its line) {1000 * x[near, 2].max():.1f} mm")  # fmt: skip
        z = w.nodes()[:, 2]
        print(f"{category} {index} ({folds} fold(s), {engine}, {len(garment.vertices)} nodes at <= {100 * scene.max_edge:g} cm): "
              f"highest node {1000 * z.max():.1f} mm, "
              f"99th pct {1000 * np.percentile(z, 99):.1f} mm")
        for variant in ("colour", "3d"):
            plan, wfi, _ = T.observe(w, variant, "thesis", np.random.default_rng([seed, cat, index, 1]))
            h, m = plan.heightmap.height, plan.heightmap.mask
            layers = w.layer_map(T._map_to_world(plan, wfi), plan.mask.shape)
            region = plan.clusters.labels == plan.clusters.highest
            cells = list(zip(*np.nonzero(region)))[:8]
            print(f"  {variant}: heightmap max {1000 * h[m].max():.1f} mm, median {1000 * np.median(h[m]):.1f} mm; "
                  f"highest region {int(region.sum())} of {int(m.sum())} cells, mean {1000 * h[region].mean():.1f} mm, "
                  f"true layers there {[int(layers[c]) for c in cells]}; median height on 1 layer "
                  f"{1000 * np.median(h[m & (layers == 1)]):.1f} mm, on 2+ {1000 * np.median(h[m & (layers >= 2)]):.1f} mm")  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("reports", nargs="*", help="unfolding report folders (their trials.jsonl)")
    ap.add_argument("--sliver", type=float, default=0.02, help="share of the garment below which a region is a sliver")
    ap.add_argument("--trial", nargs=2, metavar=("CATEGORY", "INDEX"))
    ap.add_argument("--engine", default="mujoco")
    ap.add_argument("--max-edge", type=float, default=None, help="m, the garment mesh's longest edge (default: the scene's)")
    ap.add_argument("--crease-edge", type=float, default=0.0, help="m, the mesh's edge along the scripted folds' creases (0: uniform)")
    a = ap.parse_args(argv)
    if not a.reports and not a.trial:
        ap.error("give report folders, --trial CATEGORY INDEX, or both")
    report_folders(a.reports, a.sliver)
    if a.trial:
        trace_trial(a.trial[0], int(a.trial[1]), a.engine, max_edge=a.max_edge, crease_edge=a.crease_edge)


if __name__ == "__main__":
    main()
