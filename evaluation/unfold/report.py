"""The unfolding report: ``tables.md``, ``metrics.json``, ``index.html`` and figure 7.8
(``overlays.png``), from the trial rows."""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from evaluation import report
from evaluation.harness import TRIALS, load_rows
from evaluation.tables import Table
from evaluation.unfold.metrics import CRITERIA, THESIS_TABLE_7_3, THESIS_TABLE_7_4, compute

LABEL = "simulated replay of the thesis's unfolding experiments ({cloth}, not the thesis's robots)"


def stage_table(title: str, ours: dict, thesis: dict | None) -> Table:
    """Our stage rows over ``ours["columns"]``, each followed by the thesis's (in italics) where
    it has one: its values for those categories and its "all" (over all of its categories)."""
    from synth.replay.garments import CATEGORIES

    cols = ours["columns"]
    t = Table(["stage", *cols], title=title)
    for st, vals in ours.items():
        if st == "columns":
            continue
        t.add([st, *vals])
        if thesis and st in thesis:
            theirs = [thesis[st][-1] if c == "all" else thesis[st][CATEGORIES.index(c)] for c in cols]
            t.add([f"{st}, thesis (real robot)", *theirs], emphasis=True)
    return t


def coverage_table(cov: list[dict]) -> Table:
    from evaluation.unfold.metrics import STOPS

    t = Table(["method", "variant", "trials", "coverage folded", "after the 1st action", "at the end", "actions",
               *[f"ended: {k}" for k in STOPS]],
              title="Coverage (top-view area / flat area, relative to the garment before folding), means over the trials "
                    "without a setup failure, and how the trials ended")  # fmt: skip
    for c in cov:
        first = "" if c["after_first"] is None else f"{c['after_first']:.2f}"
        t.add([c["method"], c["variant"], c["trials"], f"{c['folded']:.2f}", first, f"{c['end']:.2f}", f"{c['actions']:.1f}",
               *[c["stops"][k] for k in STOPS]])  # fmt: skip
    return t


def tables(metrics: dict, u) -> list[tuple[str, Table]]:
    cats = list(u.categories)
    out = []
    for key, tab in metrics["tables"].items():
        table, variant, method = key.split("/")
        n = metrics["trial_counts"][key]
        if table == "7.3":
            thesis = THESIS_TABLE_7_3[variant] if method == "thesis" else None
        else:
            thesis = THESIS_TABLE_7_4 if method == "thesis" else None
        pooled = tab["columns"][: tab["columns"].index("all")]
        title = f"Table {table}, {variant} variant, {method} method: {n['run']} trials over {len(cats)} categories " \
                f"(planned {n['planned_per_category']} per category; \"all\" over {', '.join(pooled)})"  # fmt: skip
        out.append((f"Table {table}: {variant} variant, {method} method", stage_table(title, tab, thesis)))
    out.append(("Coverage", coverage_table(metrics["coverage"])))
    s = metrics["same_observation"]
    same = Table(["measure", *s["fold_edge_on_scripted_line_pct"], *s["highest_region_on_fold_pct"]],
                 title=f"Every clustering and fold-edge rule on the same {s['observations']} first observations (%)")  # fmt: skip
    edge, region = s["fold_edge_on_scripted_line_pct"], s["highest_region_on_fold_pct"]
    same.add(["fold edge on the scripted fold line", *edge.values(), *[None] * len(region)])
    same.add(["highest region on the fold", *[None] * len(edge), *region.values()])
    out.append(("Both methods on the same first observations", same))
    return out


def headline(metrics: dict) -> list[dict]:
    out = []
    tab = metrics["tables"].get("7.4/3d/thesis")
    if tab:
        i = tab["columns"].index("all")
        for st in ("segmentation", "clustering", "pick_place"):
            ours, thesis = tab[st][i], THESIS_TABLE_7_4[st][-1]
            ok = ours is not None and abs(ours - thesis) <= 10
            out.append({"what": f"table 7.4 {st} success %, thesis method, 3D", "thesis": thesis, "ours": ours,
                        "verdict": "reproduced (within 10 points)" if ok else "not reproduced"})  # fmt: skip
    return out


def overlay(ax, plan, title: str = "", truth_layers: np.ndarray | None = None):
    """Thesis fig. 7.8 on one axis: the height map (mm), the simplified contour, the kept
    (cyan) and discarded (yellow) candidate paths, the highest region's outline, the fold edge
    (red), the pick (o) and place (x) points; the true folded region dashed when given. Returns
    the height image (for a colourbar)."""
    h = np.where(plan.mask, plan.clusters.denoised if plan.clusters is not None else 0, np.nan) * 1e3
    image = ax.imshow(h, cmap="viridis", interpolation="nearest")
    c = np.vstack([plan.contour, plan.contour[:1]]) if len(plan.contour) else np.zeros((0, 2))
    ax.plot(c[:, 1], c[:, 0], "w-", lw=1)
    if plan.clusters is not None:
        ax.contour(plan.clusters.labels == plan.clusters.highest, levels=[0.5], colors="orange", linewidths=1)
        hp = plan.stages.get("path_start_px", plan.clusters.highest_point)
        if plan.candidates is not None:
            for k, m in enumerate(plan.candidates.midpoints):
                ax.plot([hp[1], m[1]], [hp[0], m[0]], "-", color="c" if plan.candidates.kept[k] else "y", lw=0.6)
        ax.plot(hp[1], hp[0], "w^", ms=4)
    if truth_layers is not None:
        ax.contour(truth_layers >= 2, levels=[0.5], colors="red", linewidths=0.8, linestyles="dashed")
    if plan.fold_edge is not None:
        (r0, c0), (r1, c1) = plan.fold_edge
        ax.plot([c0, c1], [r0, r1], "r-", lw=2)
        ax.plot(plan.pick_px[1], plan.pick_px[0], "ro", ms=6, mfc="none")
        ax.plot(plan.place_px[1], plan.place_px[0], "rx", ms=6)
        ax.annotate("", xy=(plan.place_px[1], plan.place_px[0]), xytext=(plan.pick_px[1], plan.pick_px[0]),
                    arrowprops=dict(arrowstyle="->", color="r", lw=1))  # fmt: skip
    ax.set_title(title or ("unfolded: " + plan.reason if plan.unfolded else ""), fontsize=7)
    ax.set_xticks([])
    ax.set_yticks([])
    return image


def overlay_legend():
    """The handles of `overlay`'s marks, for one legend under the figure."""
    from matplotlib.lines import Line2D

    return [Line2D([], [], color="w", lw=1, markeredgecolor="k", label="contour (white)"),
            Line2D([], [], color="orange", lw=1, label="highest region"),
            Line2D([], [], color="c", lw=0.8, label="candidate path, kept"),
            Line2D([], [], color="y", lw=0.8, label="candidate path, discarded"),
            Line2D([], [], color="w", marker="^", ls="", markeredgecolor="k", label="path start"),
            Line2D([], [], color="r", lw=2, label="fold edge"),
            Line2D([], [], color="r", marker="o", mfc="none", ls="", label="pick"),
            Line2D([], [], color="r", marker="x", ls="", label="place"),
            Line2D([], [], color="red", lw=0.8, ls="--", label="true folded region (2+ layers)")]  # fmt: skip


def overlays_figure(figure: list, path: Path) -> None:
    """Figure 7.8: ``figure`` is [(spec, row, first plan, true layers)]; one row per category,
    one column per method, each panel with its height colourbar, one legend below."""
    plt = report.plt()
    cats = list(dict.fromkeys(s.category for s, *_ in figure))
    methods = list(dict.fromkeys(s.method for s, *_ in figure))
    fig, axes = plt.subplots(len(cats), len(methods), figsize=(4.6 * len(methods), 3.3 * len(cats) + 1.0), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for s, row, plan, layers in figure:
        ax = axes[cats.index(s.category), methods.index(s.method)]
        ax.axis("on")
        if plan is None:
            ax.set_title(f"{s.category}, {s.method}: {row['error'][:60]}", fontsize=7)
            ax.set_xticks([])
            ax.set_yticks([])
            continue
        ok = "ok" if row["success"]["pick_place"] else "fail"
        image = overlay(ax, plan, f"{s.category} #{s.index}, {s.variant}, {s.method} method: pick & place {ok}", layers)
        fig.colorbar(image, ax=ax, fraction=0.04, pad=0.02).set_label("height above the table (mm)", fontsize=7)
    fig.legend(handles=overlay_legend(), loc="lower center", ncol=5, fontsize=7, facecolor="0.85")
    fig.tight_layout(rect=(0, 0.8 / (3.3 * len(cats) + 1.0), 1, 1))
    fig.savefig(path, dpi=90)
    plt.close(fig)


def build(out: Path, rows: list[dict], run: dict, figure: list | None = None) -> dict:
    """Write the report of ``rows`` (the planned trials' rows) for the run ``run``; returns its
    metrics."""
    cfg = OmegaConf.create(run["config"])
    u = cfg.unfold
    metrics = compute(rows, u, cfg.seed)
    metrics["label"] = cfg.label or LABEL.format(cloth="MuJoCo flex cloth" if u.scene.engine == "mujoco" else "PyBullet cloth")
    metrics["summary"]["headline"] = headline(metrics)
    tabs = tables(metrics, u)
    if figure is not None:
        overlays_figure(figure, out / "overlays.png")
    errors = "".join(f"<li>{html.escape(k)}: {html.escape(e)}</li>" for k, e in metrics["errors"])
    sc = u.scene
    mesh = f"{100 * sc.max_edge:g} cm mesh" + (f", {100 * sc.crease_edge:g} cm along the folds' creases" if sc.get("crease_edge") else "")
    facts = [("cloth", f"{'MuJoCo flex' if sc.engine == 'mujoco' else 'PyBullet'} cloth, {mesh}"),
             ("trials", f"{u.trials_7_3} (table 7.3) / {u.trials_7_4} (table 7.4) per category of {', '.join(u.categories)}; "
                        f"variants {', '.join(u.variants)}; methods {', '.join(u.methods)}"),
             ("actions", f"{u.path} path, at most {u.max_actions} per trial")]  # fmt: skip
    sections = [report.setup_section(run, facts), ("Criteria", f"<pre>{html.escape(CRITERIA)}</pre>"),
                *[(h, t.html(title=t.title != h)) for h, t in tabs]]  # fmt: skip
    if (out / "overlays.png").exists():
        sections.append(("Figure 7.8: height map, contour, candidate paths, pick and place", "<p><img src='overlays.png'></p>"))
    trials = f"<p>median seconds per phase {metrics['seconds_median']}</p><ul>{errors}</ul>"
    sections.append((f"Trials ({metrics['trials']}) and errors", trials))
    report.publish(out, metrics, run, sections, [t for _, t in tabs])
    return metrics


def rebuild(folder: Path, run: dict) -> dict:
    """The report from the committed ``trials.jsonl`` and ``run.json`` (figure 7.8 is kept as
    committed: drawing it needs the plans, i.e. simulation)."""
    from evaluation.unfold.trials import plan_specs, row_key

    cfg = OmegaConf.create(run["config"])
    done = load_rows(folder / TRIALS, row_key)
    t73, t74 = plan_specs(cfg.unfold, cfg.seed)
    keys = list(dict.fromkeys(s.key for s in t73 + t74))
    return {"headline": build(folder, [done[k] for k in keys if k in done], run)["summary"]["headline"]}
