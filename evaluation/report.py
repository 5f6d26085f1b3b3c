"""Figures (PNG), metrics.json and index.html of a report directory."""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def confusion_figure(panels: list[tuple[str, list]], path: Path) -> None:
    """Confusion matrices (rows: truth hanged/floor; columns: prediction), side by side."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(panels), figsize=(4.0 * len(panels), 3.6), squeeze=False)
    for ax, (title, matrix) in zip(axes[0], panels):
        m = np.asarray(matrix)
        ax.imshow(m, cmap="Blues")
        for i in range(2):
            for j in range(2):
                ax.text(j, i, str(m[i, j]), ha="center", va="center", color="k")
        ax.set_xticks([0, 1], ["hanged", "floor"])
        ax.set_yticks([0, 1], ["hanged", "floor"])
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
        ax.set_title(title, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _finish(fig, ax, fps: float, ylabel: str, title: str, path: Path) -> None:
    plt = _plt()
    ax.set_xlabel(f"time step (1/{fps:g} s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def error_figures(traj: dict | None, per_step: dict | None, fps: float, mse_path: Path, mae_path: Path) -> None:
    """MSE (m^2) against the time step (thesis fig. 7.2) and per-axis MAE +- std (fig. 7.3)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    if traj:
        ax.plot(np.arange(len(traj["mse"])), traj["mse"], label="trajectory model (ours)")
    if per_step:
        steps = sorted(per_step)
        ax.plot(steps, [per_step[s]["mse"] for s in steps], "o", label="per-step regression models (thesis method)")
    _finish(fig, ax, fps, "MSE (m$^2$)", "MSE of the predicted CoM against the time step (cf. thesis fig. 7.2)", mse_path)
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    if traj:
        mae, std = np.asarray(traj["mae"]), np.asarray(traj["mae_std"])
        t = np.arange(len(mae))
        for k, axis in enumerate("xyz"):
            ax.plot(t, mae[:, k], label=f"MAE {axis}")
            ax.fill_between(t, mae[:, k] - std[:, k], mae[:, k] + std[:, k], alpha=0.2)
    _finish(fig, ax, fps, "absolute error (m)", "per-axis MAE +- std, trajectory model (cf. thesis fig. 7.3)", mae_path)


def class_table(rows: list[tuple[str, dict]]) -> str:
    head = "<tr><th>source</th><th>class</th><th>precision</th><th>recall</th><th>F1</th><th># elements</th></tr>"
    body = []
    for name, rep in rows:
        for c in ("hanged", "floor"):
            r = rep[c]
            body.append(f"<tr><td>{html.escape(name)}</td><td>{c}</td><td>{r['precision']:.2f}</td><td>{r['recall']:.2f}</td>"
                        f"<td>{r['f1']:.2f}</td><td>{r['support']}</td></tr>")  # fmt: skip
    return f"<table border=1 cellpadding=4>{head}{''.join(body)}</table>"


def reach_table(bands: list[dict]) -> str:
    """HTML table of `evaluation.hanging.errors_by_reach` (MAE in cm)."""
    head = ("<tr><th>|grasp y| (m)</th><th>examples</th><th>CoM in view at release</th>"
            "<th>MAE x, y, z at release (cm)</th><th>MAE x, y, z at the last step (cm)</th></tr>")  # fmt: skip
    body = []
    for b in bands:
        rng = f"{b['y_from']:.1f}-{b['y_to']:.1f}" if b["y_to"] is not None else f">= {b['y_from']:.1f}"
        if not b["examples"]:
            body.append(f"<tr><td>{rng}</td><td>0</td><td></td><td></td><td></td></tr>")
            continue
        mae = [", ".join(f"{100 * v:.1f}" for v in b[k]) for k in ("mae_release", "mae_last")]
        body.append(f"<tr><td>{rng}</td><td>{b['examples']}</td><td>{b['in_view']:.0%}</td><td>{mae[0]}</td><td>{mae[1]}</td></tr>")
    return f"<p>By how far along the rack the cloth was held:</p><table border=1 cellpadding=4>{head}{''.join(body)}</table>"


def write_html(out: Path, title: str, label: str, sections: list[tuple[str, str]]) -> Path:
    parts = [f"<html><head><meta charset='utf-8'><title>{html.escape(title)}</title></head><body>",
             f"<h1>{html.escape(title)}</h1><p><b>{html.escape(label)}</b></p>"]  # fmt: skip
    for heading, body in sections:
        parts.append(f"<h2>{html.escape(heading)}</h2>{body}")
    parts.append("</body></html>")
    path = out / "index.html"
    path.write_text("\n".join(parts))
    return path


def write_metrics(out: Path, metrics: dict) -> Path:
    path = out / "metrics.json"
    path.write_text(json.dumps(metrics, indent=1, sort_keys=True))
    return path


def unfold_overlay(ax, plan, title: str = "", truth_layers: np.ndarray | None = None) -> None:
    """Thesis fig. 7.8 on one axis: the height map (mm), the simplified contour, the kept
    (cyan) and discarded (yellow) candidate paths, the highest region's outline, the fold edge
    (red), the pick (o) and place (x) points; the true folded region dashed when given."""
    h = np.where(plan.mask, plan.clusters.denoised if plan.clusters is not None else 0, np.nan) * 1e3
    ax.imshow(h, cmap="viridis", interpolation="nearest")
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
