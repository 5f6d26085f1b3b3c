"""The folding-control report: per method the misalignment at first contact, the share of
folds within 5 and 10 mm, contact rate, the fixed end's force and the slip; the misalignment
distributions; one episode's strip shapes as side views."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from evaluation import report
from evaluation.fold_control.metrics import compute
from evaluation.tables import Table

LABEL = "The folding controller against the triangular and circular paths, on the strip scene's physics"
NAMES = {"triangular": "triangular path", "circular": "circular path", "controller": "neural controller"}


def _mm(v) -> str:
    return "-" if v is None else f"{1000 * v:.1f}"


def _pct(v) -> str:
    return "-" if v is None else f"{100 * v:.0f}%"


def _name(method: str, state: str) -> str:
    return f"neural controller ({state} state)" if method == "controller" else NAMES[method]


def table(m: dict, state: str) -> Table:
    t = Table(["method", "episodes", "contact", "mean abs d mm", "std mm", "median mm", "within 5 mm", "within 10 mm",
               "max abs f_x N", "mean slip mm", "timeouts", "failures"],
              title="Misalignment at first contact (eq. 6.6) and what the strip suffered")  # fmt: skip
    for meth, s in m["methods"].items():
        t.add([_name(meth, state), s["episodes"], _pct(s["contact_rate"]), _mm(s["misalignment_mean_m"]), _mm(s["misalignment_std_m"]),
               _mm(s["misalignment_median_m"]), _pct(s["within_5mm"]), _pct(s["within_10mm"]),
               "-" if s["fx_max_n"] is None else f"{s['fx_max_n']:.2f}", _mm(s["slip_mean_m"]), s.get("timeouts", "-"),
               ", ".join(f"{k} {v}" for k, v in s.get("failures_by_reason", {}).items()) or s["failures"]])  # fmt: skip
    t.note = ("d: the lower branch's length from the first contact point to the fixed end minus the upper branch's from it to the "
              "moving end; > 0 the moving end falls short. Shares over all episodes (no contact is a miss). The same held-out "
              "strips for every method. Timeouts: first phases that the controller did not end within N_max steps; failures: "
              "episodes that left the strip scene's physics checks, by reason (stretch: a pull lengthened the midline by more than 3%, "
              "compression: a push shortened it by more than 3%, tracking, ...; rows made before the two were told apart, as the "
              "PyBullet-strip reports' are, count both as stretch).")  # fmt: skip
    return t


def histogram(rows: list[dict], methods: list[str], state: str, path: Path) -> None:
    plt = report.plt()
    fig, ax = plt.subplots(figsize=(6.5, 3.2))
    bins = np.linspace(-100, 100, 41)
    for meth in methods:
        d = [1000 * r["misalignment_m"] for r in rows if r["method"] == meth and r["contact"]]
        ax.hist(np.clip(d, -100, 100), bins=bins, histtype="step", lw=1.5, label=f"{_name(meth, state)} ({len(d)})")
    ax.axvspan(-5, 5, color="0.9", zorder=0, label="within 5 mm")
    ax.set_xlabel("misalignment d at first contact (mm; clipped to +-100)")
    ax.set_ylabel("episodes")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def side_views(rows: list[dict], methods: list[str], state: str, path: Path) -> None:
    """Episode 0's strip shapes (x-z side view, every recorded step, dark: early) per method."""
    plt = report.plt()
    shown = [r for meth in methods for r in rows if r["method"] == meth and r["episode"] == 0 and "shapes_xz" in r]
    if not shown:
        return
    fig, axes = plt.subplots(1, len(shown), figsize=(4 * len(shown), 3), squeeze=False)
    for ax, r in zip(axes[0], shown):
        shapes = np.asarray(r["shapes_xz"])
        cmap = plt.get_cmap("viridis")
        for k, s in enumerate(shapes):
            ax.plot(s[:, 0], s[:, 1], color=cmap(k / max(len(shapes) - 1, 1)), lw=0.8)
        g = np.asarray(r["grip_xz"])
        ax.plot(g[:, 0], g[:, 1], "r:", lw=1, label="gripper")
        d = "no contact" if not r["contact"] else f"d = {1000 * r['misalignment_m']:.1f} mm"
        ax.set_title(f"{_name(r['method'], state)}: {d}", fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def headline(m: dict, state: str) -> list[dict]:
    meth = m["methods"]
    out = [{"what": f"{NAMES[k]}: mean abs misalignment at first contact (m)", "thesis": "-",
            "ours": None if meth[k]["misalignment_mean_m"] is None else round(meth[k]["misalignment_mean_m"], 4),
            "verdict": "baseline (the thesis gives no simulated figure)"} for k in ("triangular", "circular") if k in meth]  # fmt: skip
    if "controller" in meth:
        c = meth["controller"]["misalignment_mean_m"]
        base = [meth[k]["misalignment_mean_m"] for k in ("triangular", "circular") if k in meth]
        base = [b for b in base if b is not None]
        ok = c is not None and base and all(c < b for b in base)
        out.append({"what": f"neural controller ({state} state): mean abs misalignment (m)", "thesis": "-",
                    "ours": None if c is None else round(c, 4),
                    "verdict": "below both paths" if ok else "not below both paths"})  # fmt: skip
    return out


def build(out: Path, rows: list[dict], run: dict) -> dict:
    cfg = OmegaConf.create(run["config"])
    methods = list(cfg.methods)
    m = compute(rows, methods)
    m["label"] = cfg.label or LABEL
    m["state"] = cfg.state
    m["summary"] = headline(m, cfg.state)
    tabs = [table(m, cfg.state)]
    histogram(rows, methods, cfg.state, out / "misalignment.png")
    side_views(rows, methods, cfg.state, out / "shapes.png")
    sections = [report.setup_section(run), *[(t.title, t.html(title=False)) for t in tabs],
                ("Misalignment distributions", "<p><img src='misalignment.png'></p>")]  # fmt: skip
    if (out / "shapes.png").exists():
        sections.append(("Episode 0: the strip's shapes, side view", "<p><img src='shapes.png'></p>"))
    report.publish(out, m, run, sections, tabs)
    return m


def rebuild(folder: Path, run: dict) -> dict:
    """The report from the committed ``trials.jsonl`` and ``run.json``."""
    from evaluation.fold_control.trials import row_key, specs
    from evaluation.harness import TRIALS, load_rows

    cfg = OmegaConf.create(run["config"])
    done = load_rows(folder / TRIALS, row_key)
    todo = specs(list(cfg.methods), cfg.episodes, cfg.seed)
    return {"headline": build(folder, [done[s.key] for s in todo if s.key in done], run)["summary"]}
