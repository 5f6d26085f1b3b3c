"""The hanging report: ``metrics.json``, ``index.html``, the confusion matrices (cf. thesis fig.
7.4) and the error-against-time curves (figs. 7.2, 7.3), from the computed metrics."""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from evaluation import report
from evaluation.hang.metrics import THESIS_TABLE_7_1, THESIS_TABLE_7_2, thesis_confusion
from evaluation.tables import Table

LABEL = "thesis experiment: full dataset, thesis training settings"


def confusion_figure(panels: list[tuple[str, list]], path: Path) -> None:
    """Confusion matrices (rows: truth hanged/floor; columns: prediction), side by side."""
    plt = report.plt()
    fig, axes = plt.subplots(1, len(panels), figsize=(4.0 * len(panels), 3.6), squeeze=False)
    for ax, (title, matrix) in zip(axes[0], panels):
        m = np.asarray(matrix)
        ax.imshow(m, cmap="Blues", vmin=0, vmax=max(int(m.max()), 1))
        rows = m.sum(1, keepdims=True).clip(min=1)
        for i in range(2):
            for j in range(2):
                dark = m[i, j] > m.max() / 2
                ax.text(j, i, f"{m[i, j]}\n{m[i, j] / rows[i, 0]:.0%} of row", ha="center", va="center", fontsize=12,
                        fontweight="bold", color="w" if dark else "k")  # fmt: skip
        ax.set_xticks([0, 1], ["hanged", "floor"])
        ax.set_yticks([0, 1], ["hanged", "floor"])
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
        ax.set_title(title, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def p_fall_figure(hist: dict, path: Path, threshold: float = 0.5, tuned: float | None = None) -> None:
    """Histogram of the predicted P(fall) on the test split, stacked by the true class, with the
    decision threshold(s)."""
    plt = report.plt()
    edges = np.asarray(hist["edges"])
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    w, left = np.diff(edges), edges[:-1]
    ax.bar(left, hist["hanged"], width=w, align="edge", color="tab:green", edgecolor="k", lw=0.4, label="true: hanged")
    ax.bar(left, hist["floor"], width=w, align="edge", bottom=hist["hanged"], color="tab:red", edgecolor="k", lw=0.4,
           label="true: floor")  # fmt: skip
    ax.axvline(threshold, color="k", ls="--", lw=1, label=f"threshold {threshold:g} (thesis)")
    if tuned is not None:
        ax.axvline(tuned, color="0.4", ls=":", lw=1.2, label=f"threshold {tuned:.2f} (tuned on validation)")
    ax.set_xlim(0, 1)
    ax.set_xlabel("predicted P(fall)")
    ax.set_ylabel("test examples")
    ax.yaxis.get_major_locator().set_params(integer=True)
    ax.set_title("HangNet's P(fall) on the test split, by the true outcome", fontsize=9)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def data_section(m: dict) -> str:
    """The dataset: its counts as a table, the randomised parameters that vary (min, mean, max),
    and the preview grid when the evaluation rendered one."""
    try:
        summary = json.loads(m.get("data_summary") or "{}")
    except json.JSONDecodeError:
        summary = {}
    t = Table(["quantity", "value"], title=f"{m['data']}: {m['examples']} examples")
    n = summary.get("num_examples", m["examples"])
    if "hanged" in summary:
        t.add(["hanged", f"{summary['hanged']} ({summary['hanged'] / max(n, 1):.1%})"])
        t.add(["fell to the floor", f"{summary.get('fell', n - summary['hanged'])}"])
    for k, label in (("settle_time_mean", "settle time, mean (s)"), ("settle_time_max", "settle time, max (s)"),
                     ("redrawn_examples", "examples redrawn (physics checks)")):  # fmt: skip
        if k in summary:
            v = summary[k]
            t.add([label, f"{v:.2f}" if isinstance(v, float) else v])
    body = t.html()
    varying = {k: v for k, v in sorted(summary.get("params", {}).items()) if isinstance(v, dict) and v.get("std", 0) > 0}
    if varying:
        p = Table(["parameter", "min", "mean", "max"])
        for k, v in varying.items():
            p.add([k, *(f"{v[q]:.4g}" for q in ("min", "mean", "max"))])
        body += f"<details><summary>randomised parameters ({len(varying)})</summary>{p.html()}</details>"
    if m.get("preview"):
        body += (f"<p><img src='{html.escape(m['preview'])}' style='max-width:100%'></p><p>Depth maps as the network sees them "
                 "(clipped at 2 m) with their label, and the CoM trajectories of the same examples.</p>")  # fmt: skip
    return body


def _finish(fig, ax, fps: float, ylabel: str, title: str, path: Path) -> None:
    plt = report.plt()
    ax.set_xlabel(f"time step (1/{fps:g} s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def error_figures(traj: dict | None, per_step: dict | None, fps: float, mse_path: Path, mae_path: Path) -> None:
    """MSE (m^2) against the time step (thesis fig. 7.2) and per-axis MAE +- std (fig. 7.3)."""
    plt = report.plt()
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    if traj:
        ax.plot(np.arange(len(traj["mse"])), traj["mse"], label="trajectory model (ours)")
    if per_step:
        steps = sorted(per_step, key=int)
        ax.plot([int(s) for s in steps], [per_step[s]["mse"] for s in steps], "o", label="per-step regression models (thesis method)")
    _finish(fig, ax, fps, "MSE (m$^2$)", "MSE of the predicted CoM against the time step (cf. thesis fig. 7.2)", mse_path)
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    if traj:
        mae, std = np.asarray(traj["mae"]), np.asarray(traj["mae_std"])
        t = np.arange(len(mae))
        for k, axis in enumerate("xyz"):
            ax.plot(t, mae[:, k], label=f"MAE {axis}")
            ax.fill_between(t, mae[:, k] - std[:, k], mae[:, k] + std[:, k], alpha=0.2)
    _finish(fig, ax, fps, "absolute error (m)", "per-axis MAE +- std, trajectory model (cf. thesis fig. 7.3)", mae_path)


def class_table(rows: list[tuple[str, dict]], title: str = "") -> Table:
    t = Table(["source", "class", "precision", "recall", "F1", "# elements"], title=title)
    for name, rep in rows:
        for c in ("hanged", "floor"):
            r = rep[c]
            cells = [name, c, f"{r['precision']:.2f}", f"{r['recall']:.2f}", f"{r['f1']:.2f}", r["support"]]
            t.add(cells, emphasis=name.startswith("thesis"))
    return t


def reach_table(bands: list[dict]) -> Table:
    """`evaluation.hang.metrics.errors_by_reach` as a table (MAE in cm)."""
    t = Table(["|grasp y| (m)", "examples", "CoM in view at release", "MAE x, y, z at release (cm)", "MAE x, y, z at the last step (cm)"],
              title="By how far along the rack the cloth was held")  # fmt: skip
    for b in bands:
        rng = f"{b['y_from']:.1f}-{b['y_to']:.1f}" if b["y_to"] is not None else f">= {b['y_from']:.1f}"
        if not b["examples"]:
            t.add([rng, 0, "", "", ""])
            continue
        mae = [", ".join(f"{100 * v:.1f}" for v in b[k]) for k in ("mae_release", "mae_last")]
        t.add([rng, b["examples"], f"{b['in_view']:.0%}", mae[0], mae[1]])
    return t


def headline(m: dict) -> list[dict]:
    out = []
    if "classification" in m:
        for c in ("hanged", "floor"):
            ours, thesis = m["classification"]["test"][c]["f1"], THESIS_TABLE_7_1[c]["f1"]
            out.append({"what": f"table 7.1 {c} F1", "thesis": thesis, "ours": round(ours, 2),
                        "verdict": "reproduced (at least the thesis's)" if ours >= thesis - 0.005 else "not reproduced"})  # fmt: skip
    if "release" in m:
        r = m["release"]
        out.append({"what": "release choice: hanged share, HangNet / random / best candidate", "thesis": "(no number)",
                    "ours": f"{r['model']:.0%} / {r['random']:.0%} / {r['oracle']:.0%}", "verdict": ""})  # fmt: skip
    return out


def build(out: Path, m: dict, run: dict) -> dict:
    """Write the report of the metrics ``m`` for the run ``run``; returns the metrics."""
    cfg = OmegaConf.create(run["config"])
    m = dict(m)
    m["label"] = cfg.label or LABEL
    m["thesis"] = {"table_7_1": THESIS_TABLE_7_1, "table_7_2": THESIS_TABLE_7_2}
    m["summary"] = headline(m)
    sections = [report.setup_section(run), ("Data", data_section(m))]
    if "classification" in m:
        cls = m["classification"]
        panels = [(f"ours, test split ({cls['num_test']})", cls["test"]["confusion"]),
                  ("thesis, implied by table 7.1 (cf. fig. 7.4)", thesis_confusion(THESIS_TABLE_7_1))]
        confusion_figure(panels, out / "confusion.png")
        rows = [(f"ours, test split ({cls['num_test']}), threshold 0.5", cls["test"])]
        if "test_tuned" in cls:
            rows.append((f"ours, threshold {cls['tuned_threshold']:.2f} tuned on validation (option)", cls["test_tuned"]))
        t1 = class_table([*rows, ("thesis table 7.1 (3000)", THESIS_TABLE_7_1)], "Table 7.1")
        t2 = class_table([(f"ours, {cls['subset_size']}-example subset", cls["subset"]),
                          ("thesis table 7.2 model (200)", THESIS_TABLE_7_2["model"]),
                          ("thesis table 7.2 human baseline (200)", THESIS_TABLE_7_2["human"])], "Table 7.2")  # fmt: skip
        figs = "<p><img src='confusion.png'></p>"
        if "p_fall_histogram" in cls:
            p_fall_figure(cls["p_fall_histogram"], out / "p_fall.png", tuned=cls.get("tuned_threshold"))
            figs += "<p><img src='p_fall.png'></p>"
        sections.append(("Classification (thesis table 7.1)", t1.html() + figs))
        sections.append(("Subset against the human baseline (thesis table 7.2)", t2.html()))
    traj, per_step = m.get("trajectory"), m.get("regression_per_step")
    if traj or per_step:
        error_figures(traj, per_step, m["fps"], out / "mse_vs_time.png", out / "mae_vs_time.png")
        body = "<p><img src='mse_vs_time.png'> <img src='mae_vs_time.png'></p>"
        if traj:
            body += f"<p>trajectory model: MSE at step 0 {traj['mse'][0]:.5f} m^2, at step 50 {traj['mse'][-1]:.5f} m^2</p>"
            body += reach_table(traj["by_grasp_y"]).html()
        if per_step:
            t = Table(["step", "MSE per-step model (m^2)"])
            for s in sorted(per_step, key=int):
                t.add([s, f"{per_step[s]['mse']:.5f}"])
            body += t.html()
        sections.append(("Regression: error against time (thesis figs. 7.2, 7.3)", body))
    if "release" in m:
        r = m["release"]
        t = Table(["policy", "hanging success"])
        t.add(["HangNet: lowest P(fall)", f"{r['model']:.1%}"])
        t.add(["random candidate (expected)", f"{r['random']:.1%}"])
        t.add(["best candidate (simulating all)", f"{r['oracle']:.1%}"])
        sections.append(("Closing the loop: choosing where to release",
                         f"<p>{len(r['episodes'])} simulated episodes, {r['candidates']} candidate release points each (p0 distribution of "
                         f"the dataset), the held cloth rendered at each and scored by HangNet.</p>{t.html()}"))  # fmt: skip
    report.publish(out, m, run, sections)
    return m


def rebuild(folder: Path, run: dict) -> dict:
    """The report from the committed ``metrics.json`` and ``run.json``."""
    return report.rebuild_from_metrics(folder, run, build)
