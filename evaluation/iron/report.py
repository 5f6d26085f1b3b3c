"""The ironing report: ``tables.md``, ``metrics.json``, ``index.html`` and figure 7.10 (one PNG
per plan band), from the trial rows."""

from __future__ import annotations

from pathlib import Path

from omegaconf import OmegaConf

from evaluation import report
from evaluation.harness import TRIALS, load_rows
from evaluation.iron.config import RSD_THRESHOLD
from evaluation.iron.metrics import FLAT_SHARE, THESIS_TABLE_7_5, THESIS_TABLE_7_6, compute, summary
from evaluation.tables import Table
from pipelines.iron.path import BAND

LABEL = "simulated replay of the thesis's ironing experiments ({cloth}, a simulated iron, not the thesis's robot)"


def table_7_5(tab: dict, cal: dict) -> Table:
    t = Table(["thresholds", "wrinkles", "WiLD exact JSI %", "WiLD voxel JSI %", "RSD JSI %", "WiLD exact, percentile-normalised JSI %"],
              title="Table 7.5")  # fmt: skip
    for label in ("thesis band, RSD ours", "calibrated thresholds"):
        for w in ("one wrinkle", "two wrinkles", "all"):
            r = tab[label]
            pct = r["wild_exact_pct"][w] if "wild_exact_pct" in r else None
            t.add([label, w, *(_fmt(v, ".1f") for v in (r["wild_exact"][w], r["wild_voxel"][w], r["rsd_min"][w], pct))])
    th = THESIS_TABLE_7_5
    t.add(["thesis (hand labels, real garments)", "all", th["jsi_pct"]["wild"], None, th["jsi_pct"]["rsd"], None], emphasis=True)
    s = tab["seconds_median"]
    pct = f", percentile-normalised WiLD band {tuple(cal['wild_pct_band'])}" if "wild_pct_band" in cal else ""
    t.note = (f"Median time on {tab['garment_points_median']:.0f} garment points (of {tab['points_median']:.0f} in the fused scan): "
              f"WiLD exact {s['wild_exact']:.2f} s, WiLD voxel {s['wild_voxel']:.2f} s, RSD {s['rsd_min']:.2f} s, the whole "
              f"`plan_ironing` {s['plan_ironing']:.2f} s (thesis, millions of points in C++: WiLD {th['seconds']['wild']} s, RSD "
              f"{th['seconds']['rsd']} s). Calibrated on {cal['trials']} other trials: WiLD band {tuple(cal['wild_band'])}, WiLD voxel "
              f"band {tuple(cal['wild_voxel_band'])}, RSD r_min < {cal['rsd_threshold']} m{pct}. Row \"thesis band, RSD ours\": "
              f"WiLD with the thesis's band {BAND}; RSD with r_min < {RSD_THRESHOLD} m, our choice (half the plane radius): the "
              f"thesis gives no RSD threshold. {tab['trials']} trials, {tab['physics_failures']} physics failures; garment "
              f"segmentation IoU >= {tab['segmentation_iou_min']:.3f}.")  # fmt: skip
    return t


def _fmt(v, f: str) -> str:
    return "" if v is None else format(v, f)


RAW_NOTE = " (the thesis's band on the descriptor's own values, not normalised)"


def table_7_6(rows: list[dict], flat: dict | None, band: str) -> Table:
    t = Table(["trial", "wrinkles", "iteration", "wrinkleness", "GT wrinkle share", "wrinkle height cm", "perception s", "ironing wall s",
               "simulated s", "force N (mean +- std)", "sole on board %", "node into board mm", "footprint % of first",
               "nodes off board % (sim)"],
              title=f"Table 7.6, {band} WiLD band{RAW_NOTE if band == 'raw' else ''}")  # fmt: skip
    for r in rows:
        s = r["spec"]
        for i in r.get("iterations", []):
            ir = i.get("ironing")
            force = f"{ir['force_mean_N']:.1f} +- {ir['force_std_N']:.1f}" if ir and ir["force_mean_N"] is not None else ""
            sob = _fmt(100 * ir["sole_on_board_share"], ".0f") if ir and ir["sole_on_board_share"] is not None else ""
            dip = ir.get("deepest_node_below_top_m") if ir else None
            height = f"{100 * i['wrinkle_height_m']:.2f}".replace("-0.00", "0.00")
            t.add([s["index"], s["wrinkles"], i["iteration"], f"{i['wrinkleness']:.3f}", f"{i['truth_share']:.3f}",
                   height, f"{i['perception_s']:.1f}", f"{i.get('ironing_s', 0):.0f}",
                   f"{ir['sim_s'] if ir else 0:.1f}", force, sob, "" if dip is None else f"{1000 * dip:.1f}",
                   f"{100 * i['footprint_ratio']:.0f}" if "footprint_ratio" in i else "",
                   f"{100 * i['off_board_share']:.1f}" if "off_board_share" in i else ""])  # fmt: skip
        stop = r["error"] or r.get("stop", "")
        if stop:
            t.add([s["index"], s["wrinkles"], "stop", stop, *[""] * 10])
    notes = []
    if flat and not flat["error"] and band == "raw":
        if "plan_wrinkleness_raw" in flat:
            notes.append(f"Flat panel (no wrinkle): wrinkleness {flat['plan_wrinkleness_raw']:.3f} on the descriptor's own values, "
                         f"ground-truth wrinkle points {flat['truth_points']}.")  # fmt: skip
    elif flat and not flat["error"]:
        notes.append(f"Flat panel (no wrinkle): wrinkleness {flat['plan_wrinkleness']:.3f} (the metric's floor with min-max "
                     f"normalisation), ground-truth wrinkle points {flat['truth_points']}.")  # fmt: skip
    th = THESIS_TABLE_7_6
    notes.append(f"Thesis (table 7.6): {th['note']}; seconds per iteration (the manipulation only) "
                 f"{', '.join(f'{v:.1f}' for v in th['seconds_per_iteration'])}.")  # fmt: skip
    t.note = " ".join(notes)
    return t


def flat_floor(flat: dict | None, band: str) -> float | None:
    """The flat panel's wrinkleness (no wrinkle: the metric's floor) as ``band`` plans it."""
    if not flat or flat.get("error"):
        return None
    return flat.get("plan_wrinkleness_raw") if band == "raw" else flat.get("plan_wrinkleness")


def figure_7_10(rows: list[dict], path: Path, title: str = "", floor: float | None = None) -> None:
    """Wrinkleness (eq. 7.7) and the ground truth's wrinkle height per iteration, per trial
    (each trial's stop reason in the legend), with the flat panel's wrinkleness ``floor``."""
    from matplotlib.ticker import MaxNLocator

    plt = report.plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 5.0))
    for r in rows:
        it = r.get("iterations", [])
        if not it:
            continue
        x = [i["iteration"] for i in it]
        stop = r.get("error") or r.get("stop") or ""
        lab = f"trial {r['spec']['index']} ({r['spec']['wrinkles']} wrinkle{'s' if r['spec']['wrinkles'] > 1 else ''}): {stop}"
        a.plot(x, [i["wrinkleness"] for i in it], "o-", label=lab)
        b.plot(x, [100 * i["wrinkle_height_m"] for i in it], "o-", label=lab)
    if floor is not None:
        a.axhline(floor, color="0.4", ls="--", lw=1, label=f"flat panel (no wrinkle): {floor:.3f}")
    for ax in (a, b):
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(alpha=0.3)
    a.set_xlabel("iteration (ironing passes before the scan)")
    a.set_ylabel("wrinkleness (eq. 7.7)")
    a.set_title("WiLD wrinkleness")
    b.set_xlabel("iteration (ironing passes before the scan)")
    b.set_ylabel("wrinkle height (cm, ground truth)")
    b.set_title("highest node above the flat garment")
    handles, labels = a.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=7, title="trial: stop reason", title_fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.17, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def headline(metrics: dict) -> list[dict]:
    out = []
    tab = metrics.get("table_7_5")
    if tab:
        for name, key in (("WiLD", "wild_exact"), ("RSD", "rsd_min")):
            ours, thesis = tab["thesis band, RSD ours"][key]["all"], THESIS_TABLE_7_5["jsi_pct"]["wild" if key == "wild_exact" else "rsd"]
            out.append({"what": f"table 7.5 {name} JSI %, thesis band (RSD: our r_min < {RSD_THRESHOLD} m)", "thesis": thesis, "ours": ours,
                        "verdict": "reproduced (within 10 points)" if abs(ours - thesis) <= 10 else "not reproduced"})  # fmt: skip
    for band, rows in metrics.get("table_7_6", {}).items():
        flat = sum(1 for r in rows if r.get("stop") == "zero wrinkleness")
        out.append({"what": f"table 7.6 trials ironed to zero wrinkleness ({band} band)", "thesis": "5 of 5",
                    "ours": f"{flat} of {len(rows)}", "verdict": "reproduced" if flat == len(rows) else "not reproduced"})
        ok = [r for r in rows if not r.get("error")]
        within = sum(any(i["truth_share"] < FLAT_SHARE for i in r["iterations"][:3]) for r in ok)
        out.append({"what": f"table 7.6 trials flat by the ground truth (wrinkle share < {FLAT_SHARE:g}) within 2 passes ({band} band)",
                    "thesis": "5 of 5", "ours": f"{within} of {len(rows)}",
                    "verdict": "reproduced" if within == len(rows) else "not reproduced"})  # fmt: skip
    return out


def setup_facts(cfg) -> list[tuple[str, str]]:
    """What the run did, in words, from its resolved config."""
    i, sc, c = cfg.iron, cfg.iron.scene, cfg.iron.controller
    sole = f"MuJoCo flex cloth, {sc.flex_sole} sole (stop {1000 * sc.flex_sole_stop:g} mm)" if sc.engine == "mujoco" else "PyBullet cloth"
    return [("cloth", sole), ("press force", f"{c.target_force:g} N ({c.force_law} law)"),
            ("trials", f"{i.perception_trials} perception, {i.calibration_trials} calibration, {i.ironing_trials} ironing "
                       f"(at most {i.max_iterations} passes) per plan band: {', '.join(i.ironing_bands)}")]  # fmt: skip


def build(out: Path, rows: list[dict], run: dict) -> dict:
    """Write the report of ``rows`` (the planned trials' rows) for the run ``run``; returns its
    metrics."""
    cfg = OmegaConf.create(run["config"])
    metrics = compute(rows, list(cfg.iron.ironing_bands))
    cloth = "MuJoCo flex cloth" if cfg.iron.scene.engine == "mujoco" else "PyBullet cloth"
    metrics["label"] = cfg.label or LABEL.format(cloth=cloth)
    metrics["summary"] = {**summary(metrics), "headline": headline(metrics)}
    tabs, sections = [], [report.setup_section(run, setup_facts(cfg))]
    if "table_7_5" in metrics:
        tabs.append(table_7_5(metrics["table_7_5"], metrics["calibration"]))
    flat = metrics["flat"][0] if metrics["flat"] else None
    figures = []
    for band, sel in metrics["table_7_6"].items():
        tabs.append(table_7_6(sel, flat, band))
        shown = tuple(metrics["calibration"]["wild_voxel_band"]) if band == "calibrated" else BAND
        figure_7_10(sel, out / f"figure_7_10_{band}.png", f"{band} band {tuple(shown)}", flat_floor(flat, band))
        figures.append((f"Figure 7.10 ({band} band): wrinkleness per iteration", f"<p><img src='figure_7_10_{band}.png'></p>"))
    sections += [(t.title, t.html(title=False)) for t in tabs] + figures
    report.publish(out, metrics, run, sections, tabs)
    return metrics


def rebuild(folder: Path, run: dict) -> dict:
    """The report from the committed ``trials.jsonl`` and ``run.json``."""
    from evaluation.iron.trials import row_key, specs

    cfg = OmegaConf.create(run["config"])
    c = cfg.iron
    done = load_rows(folder / TRIALS, row_key)
    todo = specs(c.perception_trials, c.calibration_trials, c.ironing_trials, cfg.seed, list(c.ironing_bands))
    return {"headline": build(folder, [done[s.key] for s in todo if s.key in done], run)["summary"]["headline"]}
