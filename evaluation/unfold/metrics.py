"""Tables 7.3, 7.4, the coverage table and the same-observation comparison, from trial rows
(success in %, coverage as a share of the flat garment's top-view area)."""

from __future__ import annotations

import numpy as np

from pipelines.unfold.pick_place import RULES
from pipelines.unfold.plan import CLUSTERINGS

#: How each stage is judged (thesis 7.2.3), on the first observation, from simulator ground truth.
CRITERIA = """Each stage is judged on its own (thesis 7.2.3), on the first observation, from simulator ground truth (the
mesh's triangles rasterised on the plan's own height-map grid):
- segmentation: IoU of the mask with the true silhouette >= 0.9;
- clustering: at least half of the highest region lies where the garment is folded (two or more layers), i.e. the region
  the thesis expects it to find;
- pick & place points: the first action recovers at least half of the area the folds hid (coverage gain >= 0.5 x (flat
  coverage - coverage before)); coverage is the top-view area over the flat area, relative to the garment's coverage when it
  lay flat before folding.
Also reported: "unfolded" (coverage >= 95% of flat within three actions), and, planned on the same first observation with
each clustering (watershed, threshold) and each fold-edge rule (bumpiness, steps): whether the fold edge lies on the last
scripted fold line (within 25 degrees and 5 cm) and whether the highest region lies on the fold."""

#: Thesis table 7.3 (5 trials x 6 categories) and 7.4 (20 trials x 5 categories), success (%).
THESIS_TABLE_7_3 = {
    "colour": {"segmentation": [100, 100, 80, 100, 100, 20, 83.3], "clustering": [80, 60, 60, 80, 60, 0, 56.7],
               "pick_place": [60, 40, 20, 80, 40, 0, 40]},
    "3d": {"segmentation": [100, 100, 100, 60, 60, 100, 86.7], "clustering": [80, 80, 80, 80, 80, 80, 80],
           "pick_place": [60, 60, 60, 40, 80, 60, 60]},
}  # fmt: skip
THESIS_TABLE_7_4 = {  # skirt, jacket, pants, polo, robe (no hoodie), all
    "segmentation": [100, 100, 95, 100, 100, None, 99],
    "clustering": [85, 60, 63.2, 85, 75, None, 73.6],
    "pick_place": [70.6, 75, 33.3, 94.1, 78.6, None, 70.3],
}
STAGES = ("segmentation", "clustering", "pick_place")
PHASES = ("setup", "sense", "plan", "act", "total")


def physics_failed(row: dict) -> bool:
    return row["error"].startswith("PhysicsFailure")


def stage_table(rows: list[dict], categories) -> dict[str, list[float | None]]:
    """Success (%) per stage and category, plus "all", over the given trial rows; "trials"
    counts them. A trial whose cloth failed in the simulator (e.g. through the table during the
    scripted folds) says nothing about the pipeline: counted apart, excluded from the
    percentages."""
    cols = list(categories) + ["all"]

    def of(c: str, valid: bool) -> list[dict]:
        return [r for r in rows if (c == "all" or r["spec"]["category"] == c) and (not physics_failed(r)) == valid]

    table: dict[str, list] = {"trials": [len(of(c, True)) for c in cols], "physics failures (excluded)": [len(of(c, False)) for c in cols]}
    for st in STAGES + ("unfolded",):
        vals = []
        for c in cols:
            ok = [(r["unfolded"] if st == "unfolded" else r["success"][st]) for r in of(c, True)]
            vals.append(round(100.0 * float(np.mean(ok)), 1) if ok else None)
        table[st] = vals
    return table


def coverage_table(rows: list[dict], methods, variants) -> list[dict]:
    """Coverage (top-view area over the flat garment's) per method and variant, means over the
    trials without a physics failure: folded, after the first action (trials that acted), at the
    end; mean actions; how many trials ended on the plan's "unfolded", on a refused off-table
    place point, or on another error."""
    out = []
    for m in methods:
        for v in variants:
            sel = [r for r in rows if (r["spec"]["method"], r["spec"]["variant"]) == (m, v) and not physics_failed(r)]
            if not sel:
                continue
            flat = np.array([r["coverage_flat"] for r in sel])
            first = [r["coverage_after"][0] / r["coverage_flat"] for r in sel if r["coverage_after"]]
            end = [(r["coverage_after"][-1] if r["coverage_after"] else r["coverage_folded"]) / r["coverage_flat"] for r in sel]
            out.append({"method": m, "variant": v, "trials": len(sel),
                        "folded": float(np.mean([r["coverage_folded"] for r in sel] / flat)),
                        "after_first": float(np.mean(first)) if first else None, "end": float(np.mean(end)),
                        "actions": float(np.mean([r["actions"] for r in sel])),
                        "plan_unfolded": sum(1 for r in sel if r["plan_reason"] and "off the table" not in r["plan_reason"]),
                        "off_table": sum(1 for r in sel if "off the table" in r["plan_reason"]),
                        "other_errors": sum(1 for r in sel if r["error"])})  # fmt: skip
    return out


def same_observation(rows: list[dict], method: str) -> dict:
    """Every clustering x fold-edge rule on the same first observations (the rows of ``method``
    without a physics failure): % with the fold edge on the scripted line, % with the highest
    region on the fold."""
    first = [r for r in rows if r["spec"]["method"] == method and not physics_failed(r)]
    combos = [f"{c}+{r}" for c in CLUSTERINGS for r in RULES]
    edge = {k: round(100.0 * float(np.mean([r["fold_edge_on_line"].get(k, False) for r in first])), 1) for k in combos}
    on_fold = {c: round(100.0 * float(np.mean([r["highest_on_fold_by_method"].get(c, 0.0) >= 0.5 for r in first])), 1)
               for c in CLUSTERINGS}  # fmt: skip
    return {"fold_edge_on_scripted_line_pct": edge, "highest_region_on_fold_pct": on_fold, "observations": len(first)}


def compute(rows: list[dict], u, seed: int) -> dict:
    """Every table of the report from the rows of the planned trials (``u``: ``cfg.unfold``)."""
    from evaluation.unfold.trials import plan_specs, row_key

    by_key = {row_key(r): r for r in rows}
    t73, t74 = plan_specs(u, seed)
    cats = list(u.categories)
    tables: dict = {}
    counts: dict = {}
    for v in u.variants:
        for m in u.methods:
            sel = [by_key[s.key] for s in t73 if s.variant == v and s.method == m and s.key in by_key]
            tables[f"7.3/{v}/{m}"] = stage_table(sel, cats)
            counts[f"7.3/{v}/{m}"] = {"run": len(sel), "planned_per_category": u.trials_7_3}
    if t74:
        for m in u.methods:
            sel = [by_key[s.key] for s in t74 if s.method == m and s.key in by_key]
            tables[f"7.4/3d/{m}"] = stage_table(sel, cats)
            counts[f"7.4/3d/{m}"] = {"run": len(sel), "planned_per_category": u.trials_7_4}
    return {
        "criteria": CRITERIA,
        "trial_counts": counts,
        "thesis": {"table_7_3": THESIS_TABLE_7_3, "table_7_4": THESIS_TABLE_7_4},
        "tables": tables,
        "same_observation": same_observation(rows, u.methods[0]),
        "coverage": coverage_table(rows, list(u.methods), list(u.variants)),
        "errors": [(row_key(r), r["error"]) for r in rows if r["error"]],
        "trials": len(rows),
        "seconds_median": {k: float(np.median([r["seconds"].get(k, 0.0) for r in rows])) if rows else None for k in PHASES},
    }
