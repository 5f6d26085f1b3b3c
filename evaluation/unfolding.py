"""The unfolding replay harness (thesis 7.2): `python evaluate.py task=unfold ...` ->
``reports/unfolding/``.

A trial: a garment of one of the six categories (`synth.garments`) is laid flat, folded once
or twice along random lines by a scripted fold (`synth.unfolding.UnfoldWorld.fold`), left to
settle, observed (colour variant: one 640 x 480 RGB-D image from above; 3D variant: the
bird's-eye view and two circular scans fused into one cloud, voxelised at 2.5 mm as a stand-in
for the thesis's Kinect Fusion), planned, and the action executed (grasp the top layer at the
pick, circular path, release); repeated until the plan says "unfolded", the garment is
unfolded, or three actions (an action whose place point is off the table is refused and ends
the trial, as a robot's workspace check would).

Each stage is judged on its own (thesis 7.2.3), on the first observation, from simulator
ground truth (the mesh's triangles rasterised on the plan's own height-map grid):

- segmentation: IoU of the mask with the true silhouette >= ``iou_min`` (0.9);
- clustering: at least half of the highest region lies where the garment is folded (two or
  more layers), i.e. the region the thesis expects it to find;
- pick & place points: the first action recovers at least half of the area the folds hid
  (coverage gain >= 0.5 x (flat coverage - coverage before)); coverage is the top-view area
  over the flat area, relative to the garment's coverage when it lay flat before folding.

Also reported: "unfolded" (coverage >= 95% of flat within three actions), and, planned on
the same first observation with each clustering (watershed, threshold) and each fold-edge
rule (bumpiness, steps): whether the fold edge lies on the last scripted fold line (within
25 degrees and 5 cm) and whether the highest region lies on the fold.
"""

from __future__ import annotations

import html
import json
import logging
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from evaluation.trials import load_rows, pool_map
from pipelines.unfold import UnfoldPlan, plan_unfold, plan_unfold_cloud, plan_unfold_rgbd
from pipelines.unfold.pick_place import RULES
from pipelines.unfold.plan import CLUSTERINGS
from synth.garments import CATEGORIES, draw_garment
from synth.unfolding import PhysicsFailure, SceneConfig, UnfoldWorld

log = logging.getLogger(__name__)

VARIANTS = ("colour", "3d")
#: The thesis's planner and ours (both on the same trials): clustering and fold-edge rule.
METHODS = {
    "thesis": {"clustering": "watershed", "rule": "bumpiness", "pick": "extend"},
    "ours": {"clustering": "threshold", "rule": "steps", "pick": "farthest", "start": "centre"},
    # ours with a stopping rule (an option, compared on the same trials): a highest region under
    # 5% of the garment is a crumple, not a fold (the share chosen before running it)
    "ours_stop": {"clustering": "threshold", "rule": "steps", "pick": "farthest", "start": "centre", "min_region_share": 0.05},
}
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


@dataclass
class TrialSpec:
    category: str
    index: int
    variant: str
    method: str
    seed: int = 0
    folds: int = 1


@dataclass
class TrialResult:
    spec: TrialSpec
    coverage_flat: float = 0.0
    coverage_folded: float = 0.0
    coverage_after: list[float] = field(default_factory=list)
    segmentation_iou: float = 0.0
    highest_on_fold: float = 0.0
    highest_on_fold_by_method: dict = field(default_factory=dict)
    fold_edge_on_line: dict = field(default_factory=dict)
    success: dict = field(default_factory=dict)
    unfolded: bool = False
    actions: int = 0
    plan_reason: str = ""
    #: per observation, what the robot saw: garment_area_m2, highest_region_share, layer_step_m
    #: (absent when no region or step was found), unfolded, reason
    observations: list[dict] = field(default_factory=list)
    seconds: dict = field(default_factory=dict)
    error: str = ""


def trial_specs(categories, trials: int, variants, methods, seed: int) -> list[TrialSpec]:
    """Trials 0..n-1 of each category; trial i has 1 fold when i % 5 < 3 else 2 (the thesis's
    3 single and 2 double folds in every 5). The same (category, index) is the same garment
    and the same folds for every variant and method. Ordered by trial index first, so a run
    stopped part-way has about as many trials of every category."""
    out = []
    for i in range(trials):
        for c in categories:
            for v in variants:
                for m in methods:
                    out.append(TrialSpec(c, i, v, m, seed, 1 if i % 5 < 3 else 2))
    return out


def _map_to_world(plan: UnfoldPlan, world_from_input: np.ndarray) -> np.ndarray:
    """3x3 affine from the plan's (col, row, 1) to world (x, y, 1), the table being z = 0."""
    hm = plan.heightmap
    pts = []
    for c, r in ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0)):
        x, y, _ = hm.table_from_map @ [c, r, 1.0]
        p = world_from_input @ hm.input_from_table @ [x, y, 0.0, 1.0]
        pts.append(p[:2])
    o, ex, ey = pts
    return np.array([[ex[0] - o[0], ey[0] - o[0], o[0]], [ex[1] - o[1], ey[1] - o[1], o[1]], [0, 0, 1.0]])


def _edge_on_line(plan: UnfoldPlan, world_from_map: np.ndarray, line: dict) -> bool:
    if plan.fold_edge is None:
        return False
    (r0, c0), (r1, c1) = plan.fold_edge
    a = (world_from_map @ [c0, r0, 1.0])[:2]
    b = (world_from_map @ [c1, r1, 1.0])[:2]
    nrm = np.array([np.cos(np.radians(line["normal_deg"])), np.sin(np.radians(line["normal_deg"]))])
    d = (b - a) / max(np.linalg.norm(b - a), 1e-9)
    angle = np.degrees(np.arcsin(min(abs(float(d @ nrm)), 1.0)))
    offset = abs(float(((a + b) / 2) @ nrm - line["line_offset_m"]))
    return bool(angle <= 25 and offset <= 0.05)


def observe(world: UnfoldWorld, variant: str, method: str, rng: np.random.Generator) -> tuple[UnfoldPlan, np.ndarray, dict]:
    """Plan from the simulated sensors; returns the plan, world_from_input and timings."""
    t0 = time.perf_counter()
    if variant == "colour":
        pose = world.top_pose()
        rgb, depth = world.render(pose, rng)
        t1 = time.perf_counter()
        plan = plan_unfold_rgbd(rgb, depth, world.intrinsics(), **METHODS[method])
        wfi = pose
    else:
        from pipelines.planes import voxel_indices

        cloud = world.scan(rng)
        first, _ = voxel_indices(cloud, 0.0025)
        cloud = cloud[np.sort(first)]
        t1 = time.perf_counter()
        plan = plan_unfold_cloud(cloud, **METHODS[method])
        wfi = np.eye(4)
    return plan, wfi, {"sense": t1 - t0, "plan": time.perf_counter() - t1}


def run_trial(spec: TrialSpec, scene: SceneConfig | None = None, iou_min: float = 0.9, max_actions: int = 3,
              keep_plan: bool = False) -> tuple[TrialResult, UnfoldPlan | None, np.ndarray | None]:  # fmt: skip
    """One trial; deterministic in ``spec`` (garment, folds and sensor noise from its seed) when
    run in a fresh process (see `evaluation.trials.pool_map`)."""
    scene = scene or SceneConfig()
    cat = CATEGORIES.index(spec.category)
    rng = np.random.default_rng([spec.seed, cat, spec.index])
    garment = draw_garment(spec.category, rng, max_edge=scene.max_edge)
    res = TrialResult(spec)
    first_plan, first_layers = None, None
    t0 = time.perf_counter()
    try:
        with UnfoldWorld(garment, scene) as w:
            w.settle(0.3)
            res.coverage_flat = w.coverage()
            lines = []
            for _ in range(spec.folds):
                lines.append(w.fold(float(rng.uniform(0, 360)), float(rng.uniform(0.25, 0.45))))
            res.coverage_folded = w.coverage()
            res.seconds["setup"] = time.perf_counter() - t0
            noise = np.random.default_rng([spec.seed, cat, spec.index, 1])
            for a in range(max_actions):
                plan, wfi, ts = observe(w, spec.variant, spec.method, noise)
                for k, v in ts.items():
                    res.seconds[k] = res.seconds.get(k, 0.0) + v
                seen = {k: plan.stages[k] for k in ("garment_area_m2", "highest_region_share", "layer_step_m") if k in plan.stages}
                res.observations.append({**seen, "unfolded": plan.unfolded, "reason": plan.reason})
                if a == 0:
                    wfm = _map_to_world(plan, wfi)
                    layers = w.layer_map(wfm, plan.mask.shape)
                    truth = layers > 0
                    res.segmentation_iou = float((plan.mask & truth).sum() / max((plan.mask | truth).sum(), 1))
                    h, m = plan.heightmap.height, plan.heightmap.mask
                    for cl in CLUSTERINGS:  # every clustering x fold-edge rule on this same observation
                        for rule in RULES:
                            start = "highest" if cl == "watershed" else "centre"
                            other = plan_unfold(h, m, plan.resolution, clustering=cl, rule=rule, start=start)
                            res.fold_edge_on_line[f"{cl}+{rule}"] = _edge_on_line(other, wfm, lines[-1])
                        if other.clusters is not None:
                            region = other.clusters.labels == other.clusters.highest
                            res.highest_on_fold_by_method[cl] = float((layers[region] >= 2).mean()) if region.any() else 0.0
                    res.highest_on_fold = res.highest_on_fold_by_method.get(METHODS[spec.method]["clustering"], 0.0)
                    if keep_plan:
                        first_plan, first_layers = plan, layers
                if plan.unfolded:
                    res.plan_reason = plan.reason
                    break
                pick, place = plan.pick_place_points()
                pick_w = (wfi @ np.r_[pick, 1.0])[:3]
                place_w = (wfi @ np.r_[place, 1.0])[:3]
                if (np.abs(place_w[:2]) > np.array(scene.table_half_extents) - 0.05).any():
                    res.plan_reason = f"place point {np.round(place_w[:2], 3).tolist()} m is off the table: action refused"
                    break
                t1 = time.perf_counter()
                w.unfold_action(pick_w, place_w, "circular")
                res.seconds["act"] = res.seconds.get("act", 0.0) + time.perf_counter() - t1
                res.actions += 1
                res.coverage_after.append(w.coverage())
                if res.coverage_after[-1] >= 0.95 * res.coverage_flat:
                    break
    except (PhysicsFailure, ValueError) as e:
        res.error = f"{type(e).__name__}: {e}"
    hidden = max(res.coverage_flat - res.coverage_folded, 1e-9)
    gain = (res.coverage_after[0] - res.coverage_folded) if res.coverage_after else 0.0
    res.success = {
        "segmentation": res.segmentation_iou >= iou_min,
        "clustering": res.highest_on_fold >= 0.5,
        "pick_place": gain >= 0.5 * hidden,
    }
    res.unfolded = bool(res.coverage_after) and res.coverage_after[-1] >= 0.95 * res.coverage_flat
    res.seconds["total"] = time.perf_counter() - t0
    return res, first_plan, first_layers


def _key(s: TrialSpec) -> str:
    return f"{s.category}/{s.index}/{s.variant}/{s.method}/{s.seed}"


def _run_one(args):
    spec, scene, keep = args
    res, plan, layers = run_trial(spec, scene, keep_plan=keep, max_actions=1 if keep else 3)
    return (asdict(res), plan, layers) if keep else asdict(res)


def run_trials(specs: list[TrialSpec], out: Path, scene: SceneConfig, workers: int = 1, run_missing: bool = True) -> list[dict]:
    """Run (or resume) trials; each finished trial is appended to ``out/trials.jsonl`` as one
    line, so a killed run continues where it stopped and ends with the same results. With
    ``run_missing`` False nothing runs: the trials already done are returned (a report of a
    partial run)."""
    path = out / "trials.jsonl"
    done = load_rows(path, lambda row: _key(TrialSpec(**row["spec"])))
    todo = [s for s in specs if _key(s) not in done]
    log.info("unfolding trials: %d to run, %d already done", len(todo), len(specs) - len(todo))
    if not run_missing:
        return [done[_key(s)] for s in specs if _key(s) in done]
    with path.open("a") as fh:
        for row in pool_map(_run_one, [(s, scene, False) for s in todo], workers):
            fh.write(json.dumps(row) + "\n")
            fh.flush()
            done[_key(TrialSpec(**row["spec"]))] = row
            log.info("trial %s: %s", _key(TrialSpec(**row["spec"])), row["success"])
    return [done[_key(s)] for s in specs]


def stage_table(rows: list[dict], categories) -> dict[str, list[float | None]]:
    """Success (%) per stage and category, plus "all", over the given trial rows; "trials"
    counts them."""
    cols = list(categories) + ["all"]

    def of(c: str, valid: bool) -> list[dict]:
        return [r for r in rows if (c == "all" or r["spec"]["category"] == c) and (not r["error"].startswith("PhysicsFailure")) == valid]

    # a trial whose cloth failed in the simulator (e.g. through the table during the scripted
    # folds) says nothing about the pipeline: counted apart, excluded from the percentages
    table: dict[str, list] = {"trials": [len(of(c, True)) for c in cols], "physics failures (excluded)": [len(of(c, False)) for c in cols]}
    for st in STAGES + ("unfolded",):
        vals = []
        for c in cols:
            sel = of(c, True)
            ok = [(r["unfolded"] if st == "unfolded" else r["success"][st]) for r in sel]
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
            sel = [r for r in rows if (r["spec"]["method"], r["spec"]["variant"]) == (m, v) and not r["error"].startswith("PhysicsFailure")]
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


def _md_coverage(table: list[dict]) -> str:
    lines = ["| method | variant | trials | coverage folded | after the 1st action | at the end | actions | plan said unfolded | "
             "off-table refusals | other errors |", "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for t in table:
        first = f"{t['after_first']:.2f}" if t["after_first"] is not None else ""
        lines.append(f"| {t['method']} | {t['variant']} | {t['trials']} | {t['folded']:.2f} | {first} | {t['end']:.2f} | "
                     f"{t['actions']:.1f} | {t['plan_unfolded']} | {t['off_table']} | {t['other_errors']} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def _html_table(title: str, ours: dict, thesis: dict | None, categories) -> str:
    head = "<tr><th>stage</th>" + "".join(f"<th>{c}</th>" for c in list(categories) + ["all"]) + "</tr>"
    body = []
    for st, vals in ours.items():
        cells = "".join(f"<td>{'' if v is None else v}</td>" for v in vals)
        body.append(f"<tr><td>{st} (this replay)</td>{cells}</tr>")
        if thesis and st in thesis:
            tc = "".join(f"<td>{'' if v is None else v}</td>" for v in thesis[st])
            body.append(f"<tr><td><i>{st} (thesis, real robot)</i></td>{tc}</tr>")
    return f"<h3>{html.escape(title)}</h3><table border=1 cellpadding=4>{head}{''.join(body)}</table>"


def markdown_table(title: str, ours: dict, thesis: dict | None, categories) -> str:
    """The same table as `_html_table`, in Markdown (for the README)."""
    cols = list(categories) + ["all"]
    lines = [f"**{title}**", "", "| stage | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for st, vals in ours.items():
        lines.append(f"| {st} | " + " | ".join("" if v is None else f"{v:g}" for v in vals) + " |")
        if thesis and st in thesis:
            lines.append(f"| *{st}, thesis* | " + " | ".join("" if v is None else f"{v:g}" for v in thesis[st]) + " |")
    return "\n".join(lines) + "\n"


def overlays(specs: list[TrialSpec], scene: SceneConfig, path: Path, workers: int = 1) -> None:
    """Figure 7.8: the first plan of one trial per category (each method), over the height map."""
    from evaluation.report import _plt, unfold_overlay

    plt = _plt()
    got = {_key(TrialSpec(**r["spec"])): (r, p, lay) for r, p, lay in pool_map(_run_one, [(s, scene, True) for s in specs], workers)}
    fig, axes = plt.subplots(len(specs) // 2 + len(specs) % 2, 2, figsize=(8, 3.2 * (len(specs) // 2 + 1)), squeeze=False)
    for ax, s in zip(axes.ravel(), specs):
        res, plan, layers = got[_key(s)]
        if plan is None:
            ax.set_title(f"{s.category}: {res['error'][:60]}", fontsize=7)
            continue
        ok = "ok" if res["success"]["pick_place"] else "fail"
        unfold_overlay(ax, plan, f"{s.category} #{s.index} {s.variant} {s.method}: first action {ok}", layers)
    for ax in axes.ravel()[len(specs):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def run(cfg) -> Path:
    """The unfolding report; ``cfg.unfold`` holds categories, trials, variants, rules, workers."""
    from evaluation import report

    u = cfg.unfold
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    cats = list(u.categories)
    for c in cats:
        if c not in CATEGORIES:
            raise ValueError(f"unfold.categories must be among {CATEGORIES}, got {c!r}")
    for v in u.variants:
        if v not in VARIANTS:
            raise ValueError(f"unfold.variants must be among {VARIANTS}, got {v!r}")
    scene = SceneConfig(**dict(u.get("scene", {})))
    for m in u.methods:
        if m not in METHODS:
            raise ValueError(f"unfold.methods must be among {tuple(METHODS)}, got {m!r}")
    t73 = trial_specs(cats, u.trials_7_3, list(u.variants), list(u.methods), cfg.seed)
    t74 = trial_specs(cats, u.trials_7_4, ["3d"], list(u.methods), cfg.seed) if u.trials_7_4 else []
    specs = list({_key(s): s for s in t73 + t74}.values())  # 7.3's 3D trials are 7.4's first ones
    t0 = time.perf_counter()
    rows = run_trials(specs, out, scene, workers=int(u.workers), run_missing=bool(u.get("run_missing", True)))
    by_key = {_key(TrialSpec(**r["spec"])): r for r in rows}
    t73 = [s for s in t73 if _key(s) in by_key]  # all of them unless run_missing=false
    t74 = [s for s in t74 if _key(s) in by_key]
    metrics: dict = {"label": cfg.label, "scene": asdict(scene), "criteria": __doc__.split("Each stage")[1].strip(),
                     "thesis": {"table_7_3": THESIS_TABLE_7_3, "table_7_4": THESIS_TABLE_7_4}, "tables": {}}  # fmt: skip
    sections = [("Setup", f"<pre>{html.escape(__doc__)}</pre><p>{len(rows)} trials, {time.perf_counter() - t0:.0f} s</p>")]
    md: list[str] = []
    for v in u.variants:
        for r in u.methods:
            sel = [by_key[_key(s)] for s in t73 if s.variant == v and s.method == r]
            tab = stage_table(sel, cats)
            metrics["tables"][f"7.3/{v}/{r}"] = tab
            thesis = THESIS_TABLE_7_3[v] if r == "thesis" else None
            title = f"{len(sel)} trials over {len(cats)} categories (planned {u.trials_7_3} per category)"
            sections.append((f"Table 7.3: {v} variant, {r} method", _html_table(title, tab, thesis, cats)))
            md.append(markdown_table(f"Table 7.3, {v} variant, {r} method: {title}", tab, thesis, cats))
    if t74:
        for r in u.methods:
            sel = [by_key[_key(s)] for s in t74 if s.method == r]
            tab = stage_table(sel, cats)
            metrics["tables"][f"7.4/3d/{r}"] = tab
            thesis = THESIS_TABLE_7_4 if r == "thesis" else None
            title = f"{len(sel)} trials over {len(cats)} categories (planned {u.trials_7_4} per category)"
            md.append(markdown_table(f"Table 7.4, 3D variant, {r} method: {title}", tab, thesis, cats))
            sections.append((f"Table 7.4: 3D variant, {r} method", _html_table(title, tab, thesis, cats)))
    first = [row for row in rows if row["spec"]["method"] == u.methods[0] and not row["error"].startswith("PhysicsFailure")]
    combos = [f"{c}+{r}" for c in CLUSTERINGS for r in RULES]
    edge = {k: round(100.0 * float(np.mean([row["fold_edge_on_line"].get(k, False) for row in first])), 1) for k in combos}
    on_fold = {c: round(100.0 * float(np.mean([row["highest_on_fold_by_method"].get(c, 0.0) >= 0.5 for row in first])), 1)
               for c in CLUSTERINGS}  # fmt: skip
    metrics["same_observation"] = {"fold_edge_on_scripted_line_pct": edge, "highest_region_on_fold_pct": on_fold,
                                   "observations": len(first)}  # fmt: skip
    sections.append(("Both methods on the same first observations",
                     f"<p>{len(first)} observations. Fold edge on the last scripted fold line: "
                     + ", ".join(f"{r} {v}%" for r, v in edge.items())
                     + ". Highest region on the folded part: " + ", ".join(f"{r} {v}%" for r, v in on_fold.items()) + "</p>"))  # fmt: skip
    cov = coverage_table(rows, list(u.methods), list(u.variants))
    metrics["coverage"] = cov
    cov_md = _md_coverage(cov)
    md.append("Coverage (top-view area / flat area, relative to the garment before folding), means over the trials "
              "without a physics failure:\n\n" + cov_md)  # fmt: skip
    sections.append(("Coverage", f"<pre>{html.escape(cov_md)}</pre>"))
    errors = [r for r in rows if r["error"]]
    metrics["errors"] = [(_key(TrialSpec(**r["spec"])), r["error"]) for r in errors]
    metrics["trials"] = len(rows)
    phases = ("setup", "sense", "plan", "act", "total")
    metrics["seconds_median"] = {k: float(np.median([r["seconds"].get(k, 0.0) for r in rows])) for k in phases}
    if u.overlays:
        ov = [TrialSpec(c, 0, "3d", m, cfg.seed, 1) for c in cats for m in u.methods]
        overlays(ov, scene, out / "overlays.png", workers=int(u.workers))
        sections.append(("Figure 7.8: height map, contour, candidate paths, pick and place", "<p><img src='overlays.png'></p>"))
    md.append(f"Same first observations ({len(first)}): fold edge on the scripted fold line {edge}; "
              f"highest region on the fold {on_fold}.\n")  # fmt: skip
    (out / "tables.md").write_text("\n".join(md))
    report.write_metrics(out, metrics)
    page = report.write_html(out, f"laundrylab: unfolding ({cfg.name})", cfg.label, sections)
    print(f"report written to {page}")
    return page
