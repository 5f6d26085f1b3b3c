"""The ironing replay harness (thesis 7.3): `python evaluate.py task=iron ...` -> ``reports/ironing/``.

Trials (`synth.ironing`): a rectangular panel with one or two soft wrinkles (ridges in its rest
shape) settles on the ironing board; the scan fuses seven views into one coloured cloud
(2.5 mm voxels, 1 mm depth noise).

Table 7.5 (``perception`` trials, half with one wrinkle, half with two): the garment is
segmented (`pipelines.iron.segmentation`); on its points, in the board frame, WiLD (exact and
voxel) and RSD are computed and timed in the same process; each descriptor's wrinkle mask is
scored by the Jaccard index (JSI = |M & G| / |M | G| over the scan's points) against the
ground truth G: the garment surface more than 3 mm above the flat garment (the ridges the
scene created; `synth.ironing`). Masks: WiLD by eq. 5.5 with the thesis's band (0.4, 0.95)
after min-max normalisation; RSD by r_min < ``rsd_threshold`` (a curved surface has a small
minimum radius; 0.05 m, half the plane radius, by default: the thesis gives no value). Then
both are calibrated on separate ``calibration`` trials (a grid over the WiLD band and over the
RSD threshold, maximising the mean JSI) and reported with the calibrated values on the
perception trials.

Table 7.6 and figure 7.10 (``ironing`` trials): scan -> `plan_ironing` -> the controller
(`pipelines.iron.IroningController`, target -20 N, K_f = 0.005 m/N) drives the simulated iron
along the waypoints -> settle -> rescan, until the plan finds no path, the wrinkleness is zero,
``max_iterations``, or the iron has dragged more than ``OFF_BOARD_LIMIT`` of the garment's
nodes beyond the board's outline (the trial's ``stop`` says which). Recorded per iteration:
wrinkleness (eq. 7.7), the ground-truth wrinkle share and the wrinkle's height (highest node
above the flat garment), the share of nodes off the board, perception and simulation times,
the measured pressing force, and how often the sole touched the board itself (i.e. went
through the cloth). A flat panel (no wrinkle) gives the wrinkleness floor.
"""

from __future__ import annotations

import html
import json
import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from pipelines.iron import ControllerConfig, IroningController, plan_ironing, rsd, wild
from pipelines.iron.path import BAND, wrinkle_mask
from pipelines.iron.plan import board_frame_points
from synth.ironing import IroningSceneConfig, IroningWorld, draw_trial
from synth.writer import PhysicsFailure

log = logging.getLogger(__name__)

THESIS_TABLE_7_5 = {"jsi_pct": {"wild": 64.4, "rsd": 38.1}, "seconds": {"wild": 35.7, "rsd": 51.2}}
THESIS_TABLE_7_6 = {"iterations": [2, 2, 2, 2, 2], "seconds_per_iteration": [71.827, 67.803, 72.561, 75.684, 63.684],
                    "note": "every trial reached zero wrinkleness in 2 iterations (real garments, robot, -60 IU force threshold)"}
KINDS = ("perception", "calibration", "ironing", "flat")
RSD_THRESHOLD = 0.05  # m
#: An ironing trial stops when more than this share of the garment's nodes lies beyond the
#: board's outline: a garment pushed off the board is a failed trial, not one to iron again.
OFF_BOARD_LIMIT = 0.1
#: The calibration grids: WiLD bands (low, high) in steps of 0.05, RSD r_min thresholds (m).
GRID = np.round(np.arange(0.0, 1.0001, 0.05), 2)
BANDS = [(float(lo), float(hi)) for lo in GRID for hi in GRID if hi > lo]
RSD_GRID = [float(t) for t in np.round(np.arange(0.005, 0.1001, 0.0025), 4)]
WILD_NAMES = ("wild_exact", "wild_voxel", "wild_exact_pct")  # the WiLD masks calibrated on the grid


def _band_key(b) -> str:
    return f"{b[0]:.2f},{b[1]:.2f}"


def _t_key(t: float) -> str:
    return f"{t:.4f}"
SEED_OFFSET = {"perception": 0, "calibration": 10_000, "ironing": 20_000, "flat": 30_000}


BANDS_OF_IRONING = ("thesis", "calibrated")


@dataclass
class IronSpec:
    """One trial; ``band`` (ironing trials): the WiLD band of the plans, the thesis's or the
    one calibrated on the calibration trials (the same scenes under both)."""

    kind: str
    index: int
    wrinkles: int
    seed: int = 0
    band: str = "thesis"

    @property
    def key(self) -> str:
        k = f"{self.kind}/{self.index}/{self.wrinkles}/{self.seed}"
        return f"{k}/{self.band}" if self.kind == "ironing" else k


def specs(perception: int, calibration: int, ironing: int, seed: int, bands=("thesis",)) -> list[IronSpec]:
    """Half of each set with one wrinkle, half with two (one wrinkle first); the ironing
    trials once per band; one flat panel."""
    out = []
    for kind, n in (("perception", perception), ("calibration", calibration)):
        out += [IronSpec(kind, i, 1 if i < (n + 1) // 2 else 2, seed) for i in range(n)]
    out += [IronSpec("ironing", i, 1 if i < (ironing + 1) // 2 else 2, seed, b) for b in bands for i in range(ironing)]
    return out + [IronSpec("flat", 0, 0, seed)]


def _world(spec: IronSpec, scene: IroningSceneConfig) -> tuple[IroningWorld, np.random.Generator]:
    rng = np.random.default_rng([spec.seed, SEED_OFFSET[spec.kind] + spec.index])
    world = IroningWorld(draw_trial(rng, spec.wrinkles, scene), scene)
    world.settle()
    return world, rng


def jsi(mask: np.ndarray, truth: np.ndarray) -> float:
    """Jaccard index of two boolean masks (1.0 when both are empty)."""
    union = np.logical_or(mask, truth).sum()
    return float(np.logical_and(mask, truth).sum() / union) if union else 1.0


def perception_trial(spec: IronSpec, scene: IroningSceneConfig) -> dict:
    """Table 7.5's measurements on one scene, with the JSI of every calibration grid value
    (so that calibration and report need only ``trials.jsonl``)."""
    world, rng = _world(spec, scene)
    try:
        scan = world.scan(rng)
        height = world.wrinkle_height()
    finally:
        world.close()
    t0 = time.perf_counter()
    plan = plan_ironing(scan.points, scan.colors, method="voxel")
    t_plan = time.perf_counter() - t0
    g = plan.segmentation.garment
    local, vp = board_frame_points(scan.points[g], plan.segmentation.board)
    values, seconds = {}, {}
    for name, fn in (("wild_exact", lambda: wild(local, method="exact", viewpoint=vp)),
                     ("wild_voxel", lambda: wild(local, method="voxel", viewpoint=vp)),
                     ("rsd_min", lambda: rsd(local, viewpoint=vp)[0])):  # fmt: skip
        t0 = time.perf_counter()
        values[name] = np.asarray(fn(), float)
        seconds[name] = time.perf_counter() - t0
    truth = scan.wrinkle
    values["wild_exact_pct"] = values["wild_exact"]  # the same values, percentile-normalised (an option)
    scores = masks_jsi(g, truth, values, BAND, RSD_THRESHOLD)
    grid = {name: {_band_key(b): masks_jsi(g, truth, {name: values[name]}, b, 0.0)[name] for b in BANDS}
            for name in WILD_NAMES}  # fmt: skip
    grid["rsd_min"] = {_t_key(t): masks_jsi(g, truth, {"rsd_min": values["rsd_min"]}, BAND, t)["rsd_min"] for t in RSD_GRID}
    return {"spec": asdict(spec), "points": int(len(scan.points)), "garment_points": int(g.sum()),
            "segmentation_iou": jsi(g, scan.garment), "truth_points": int(truth.sum()), "wrinkle_height_m": height,
            "jsi": scores, "grid": grid, "seconds": {**seconds, "plan_ironing": t_plan}, "plan_wrinkleness": plan.wrinkleness,
            "error": ""}  # fmt: skip


def masks_jsi(garment: np.ndarray, truth: np.ndarray, values: dict, band, rsd_threshold: float) -> dict:
    """JSI of each descriptor's mask (over all scan points; False off the segmented garment);
    a name ending in ``_pct`` is WiLD normalised between percentiles (`wrinkle_mask`)."""
    out = {}
    for name, v in values.items():
        m = np.zeros(len(garment), bool)
        norm = "percentile" if name.endswith("_pct") else "minmax"
        m[garment] = (v < rsd_threshold) if name.startswith("rsd") else wrinkle_mask(v, band, norm)
        out[name] = jsi(m, truth)
    return out


def ironing_trial(spec: IronSpec, scene: IroningSceneConfig, max_iterations: int, controller: ControllerConfig,
                  band=BAND) -> dict:  # fmt: skip
    """Table 7.6: scan, plan, iron, until no path, zero wrinkleness, ``max_iterations`` or the
    garment pushed off the board (``OFF_BOARD_LIMIT``); the row's ``stop`` says which."""
    world, rng = _world(spec, scene)
    its, stop = [], "iteration limit"
    try:
        for it in range(max_iterations + 1):
            t0 = time.perf_counter()
            scan = world.scan(rng)
            plan = plan_ironing(scan.points, scan.colors, band=band)
            t_perc = time.perf_counter() - t0
            g = plan.segmentation.garment
            row = {"iteration": it, "wrinkleness": plan.wrinkleness, "truth_share": float(scan.wrinkle[g].mean()) if g.any() else 0.0,
                   "wrinkle_height_m": world.wrinkle_height(), "off_board_share": world.off_board_share(),
                   "perception_s": t_perc, "waypoints": int(len(plan.waypoints)),
                   "jsi_plan": jsi(plan.wrinkle_mask, scan.wrinkle)}  # fmt: skip
            its.append(row)
            if row["off_board_share"] > OFF_BOARD_LIMIT:
                stop = "garment off the board"
            elif len(plan.waypoints) == 0:
                stop = "no path"
            elif plan.wrinkleness == 0:
                stop = "zero wrinkleness"
            if it == max_iterations or stop != "iteration limit":
                break
            ctl = IroningController(plan.waypoints, controller)
            t0 = time.perf_counter()
            row["ironing"] = world.iron_path(ctl)
            world.settle()
            row["ironing_s"] = time.perf_counter() - t0
            row["path_length_m"] = float(np.linalg.norm(np.diff(plan.waypoints, axis=0), axis=1).sum())
        err = ""
    except PhysicsFailure as e:
        err, stop = f"PhysicsFailure: {e}", "physics failure"
    finally:
        world.close()
    return {"spec": asdict(spec), "iterations": its, "stop": stop, "error": err}


def _run_one(args) -> dict:
    spec, scene, max_iterations, controller, bands = args
    t0 = time.perf_counter()
    try:
        if spec.kind == "ironing":
            row = ironing_trial(spec, scene, max_iterations, controller, tuple(bands[spec.band]))
        else:
            row = perception_trial(spec, scene)
    except PhysicsFailure as e:
        row = {"spec": asdict(spec), "error": f"PhysicsFailure: {e}"}
    row["wall_s"] = time.perf_counter() - t0
    return row


def run_trials(todo: list[IronSpec], out: Path, workers: int, args: tuple) -> dict[str, dict]:
    """Run (or resume) trials, one JSON line each in ``out/trials.jsonl`` (see
    `evaluation.trials`)."""
    from evaluation.trials import load_rows, pool_map

    path = out / "trials.jsonl"
    done = load_rows(path, lambda r: IronSpec(**r["spec"]).key)
    missing = sorted((s for s in todo if s.key not in done), key=lambda s: s.kind != "ironing")  # longest first
    log.info("ironing trials: %d to run, %d already done", len(missing), len(todo) - len(missing))
    with path.open("a") as fh:
        for row in pool_map(_run_one, [(s, *args) for s in missing], workers):
            fh.write(json.dumps(row) + "\n")
            fh.flush()
            done[IronSpec(**row["spec"]).key] = row
            log.info("trial %s done in %.0f s %s", IronSpec(**row["spec"]).key, row["wall_s"], row["error"])
    return done


def calibrate(rows: list[dict]) -> dict:
    """The WiLD band (exact values) and the RSD threshold that maximise the mean JSI over the
    calibration trials (from each trial's stored JSI grid)."""
    ok = [r for r in rows if not r["error"]]
    if not ok:
        raise ValueError("no calibration trial finished: cannot calibrate the thresholds")

    def best(name):
        keys = list(ok[0]["grid"][name])
        means = [float(np.mean([r["grid"][name][k] for r in ok])) for k in keys]
        i = int(np.argmax(means))
        return keys[i], means[i]

    band, s_w = best("wild_exact")
    band_v, s_v = best("wild_voxel")
    t, s_r = best("rsd_min")
    out = {"wild_band": [float(v) for v in band.split(",")], "wild_jsi_calibration": s_w,
           "wild_voxel_band": [float(v) for v in band_v.split(",")], "wild_voxel_jsi_calibration": s_v,
           "rsd_threshold": float(t), "rsd_jsi_calibration": s_r, "trials": len(ok)}  # fmt: skip
    if all("wild_exact_pct" in r["grid"] for r in ok):  # rows from before the option lack it
        band_p, s_p = best("wild_exact_pct")
        out.update(wild_pct_band=[float(v) for v in band_p.split(",")], wild_pct_jsi_calibration=s_p)
    return out


def table_7_5(rows: list[dict], cal: dict) -> dict:
    ok = [r for r in rows if not r["error"]]
    keys = {"wild_exact": _band_key(cal["wild_band"]), "wild_voxel": _band_key(cal["wild_voxel_band"]),
            "rsd_min": _t_key(cal["rsd_threshold"])}  # fmt: skip
    if "wild_pct_band" in cal and all("wild_exact_pct" in r["jsi"] for r in ok):
        keys["wild_exact_pct"] = _band_key(cal["wild_pct_band"])
    thesis_rows = [r["jsi"] for r in ok]
    cal_rows = [{k: r["grid"][k][v] for k, v in keys.items()} for r in ok]

    def mean(rs, k):
        return round(100 * float(np.mean([x[k] for x in rs])), 1) if rs else None

    def by_w(w, rs):
        return [x for x, r in zip(rs, ok) if r["spec"]["wrinkles"] == w]

    tab = {}
    for label, rs in (("thesis thresholds", thesis_rows), ("calibrated thresholds", cal_rows)):
        tab[label] = {k: {"all": mean(rs, k), "one wrinkle": mean(by_w(1, rs), k), "two wrinkles": mean(by_w(2, rs), k)}
                      for k in keys}  # fmt: skip
    timed = ("wild_exact", "wild_voxel", "rsd_min", "plan_ironing")
    tab["seconds_median"] = {k: float(np.median([r["seconds"][k] for r in ok])) for k in timed}
    tab["garment_points_median"] = float(np.median([r["garment_points"] for r in ok]))
    tab["points_median"] = float(np.median([r["points"] for r in ok]))
    tab["segmentation_iou_min"] = float(min(r["segmentation_iou"] for r in ok))
    tab["trials"] = len(ok)
    tab["physics_failures"] = len(rows) - len(ok)
    return tab


def figure_7_10(rows: list[dict], path: Path, title: str = "") -> None:
    from evaluation.report import _plt

    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    for r in rows:
        it = r.get("iterations", [])
        if not it:
            continue
        x = [i["iteration"] for i in it]
        lab = f"trial {r['spec']['index']} ({r['spec']['wrinkles']} wrinkle{'s' if r['spec']['wrinkles'] > 1 else ''})"
        a.plot(x, [i["wrinkleness"] for i in it], "o-", label=lab)
        b.plot(x, [100 * i["wrinkle_height_m"] for i in it], "o-", label=lab)
    a.set_xlabel("iteration (ironing passes before the scan)")
    a.set_ylabel("wrinkleness (eq. 7.7)")
    a.set_title("WiLD wrinkleness")
    b.set_xlabel("iteration")
    b.set_ylabel("wrinkle height (cm, ground truth)")
    b.set_title("highest node above the flat garment")
    a.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _md_7_5(tab: dict, cal: dict) -> str:
    lines = ["| thresholds | wrinkles | WiLD exact JSI % | WiLD voxel JSI % | RSD JSI % | WiLD exact, percentile-normalised JSI % |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for label in ("thesis thresholds", "calibrated thresholds"):
        for w in ("one wrinkle", "two wrinkles", "all"):
            t = tab[label]
            pct = t["wild_exact_pct"][w] if "wild_exact_pct" in t else ""
            lines.append(f"| {label} | {w} | {t['wild_exact'][w]} | {t['wild_voxel'][w]} | {t['rsd_min'][w]} | {pct} |")
    th = THESIS_TABLE_7_5
    lines.append(f"| thesis (hand labels, real garments) | all | {th['jsi_pct']['wild']} | | {th['jsi_pct']['rsd']} | |")
    s = tab["seconds_median"]
    lines += ["", f"Median time on {tab['garment_points_median']:.0f} garment points (of {tab['points_median']:.0f} in the fused scan): "
              f"WiLD exact {s['wild_exact']:.2f} s, WiLD voxel {s['wild_voxel']:.2f} s, RSD {s['rsd_min']:.2f} s, "
              f"the whole `plan_ironing` {s['plan_ironing']:.2f} s (thesis, millions of points in C++: WiLD {th['seconds']['wild']} s, "
              f"RSD {th['seconds']['rsd']} s).",
              f"Calibrated on {cal['trials']} other trials: WiLD band {tuple(cal['wild_band'])}, "
              f"WiLD voxel band {tuple(cal['wild_voxel_band'])}, "
              f"RSD r_min < {cal['rsd_threshold']} m"
              + (f", percentile-normalised WiLD band {tuple(cal['wild_pct_band'])}" if "wild_pct_band" in cal else "")
              + f" (thesis band (0.4, 0.95); RSD default {RSD_THRESHOLD} m). {tab['trials']} trials, "
              f"{tab['physics_failures']} physics failures; garment segmentation IoU >= {tab['segmentation_iou_min']:.3f}."]  # fmt: skip
    return "\n".join(lines) + "\n"


def _md_7_6(rows: list[dict], flat: dict | None) -> str:
    lines = ["| trial | wrinkles | iteration | wrinkleness | GT wrinkle share | wrinkle height cm | perception s | ironing wall s | "
             "simulated s | force N (mean +- std) | sole on board % | node into board mm | garment off board % |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        for i in r.get("iterations", []):
            ir = i.get("ironing")
            f = f"{ir['force_mean_N']:.1f} +- {ir['force_std_N']:.1f}" if ir and ir["force_mean_N"] is not None else ""
            sob = f"{100 * ir['sole_on_board_share']:.0f}" if ir and ir["sole_on_board_share"] is not None else ""
            off = f"{100 * i['off_board_share']:.1f}" if "off_board_share" in i else ""
            dip = ir.get("deepest_node_below_top_m") if ir else None
            dip = f"{1000 * dip:.1f}" if dip is not None else ""
            lines.append(f"| {r['spec']['index']} | {r['spec']['wrinkles']} | {i['iteration']} | {i['wrinkleness']:.3f} | "
                         f"{i['truth_share']:.3f} | {100 * i['wrinkle_height_m']:.2f} | {i['perception_s']:.1f} | "
                         f"{i.get('ironing_s', 0):.0f} | {ir['sim_s'] if ir else 0:.1f} | {f} | {sob} | {dip} | {off} |")  # fmt: skip
        stop = r["error"] or r.get("stop", "")
        if stop:
            lines.append(f"| {r['spec']['index']} | {r['spec']['wrinkles']} | stop | {stop} | | | | | | | | | |")
    if flat and not flat["error"]:
        lines.append(f"\nFlat panel (no wrinkle): wrinkleness {flat['plan_wrinkleness']:.3f} (the metric's floor with min-max "
                     f"normalisation), ground-truth wrinkle points {flat['truth_points']}.")  # fmt: skip
    th = THESIS_TABLE_7_6
    lines.append(f"\nThesis (table 7.6): {th['note']}; seconds per iteration (the manipulation only) "
                 f"{', '.join(f'{v:.1f}' for v in th['seconds_per_iteration'])}.")
    return "\n".join(lines) + "\n"


def run(cfg) -> Path:
    """The ironing report; ``cfg.iron`` holds the trial counts, workers, scene and controller."""
    from evaluation import report

    c = cfg.iron
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    for k in ("perception_trials", "calibration_trials", "ironing_trials", "max_iterations"):
        if int(c[k]) < 0:
            raise ValueError(f"iron.{k} must be >= 0, got {c[k]}")
    if int(c.calibration_trials) == 0 and int(c.perception_trials) > 0:
        raise ValueError("iron.calibration_trials must be > 0 to calibrate the thresholds reported beside the thesis's")
    scene = IroningSceneConfig(**dict(c.get("scene", {})))
    controller = ControllerConfig(**dict(c.get("controller", {})))
    ibands = list(c.ironing_bands)
    for b in ibands:
        if b not in BANDS_OF_IRONING:
            raise ValueError(f"iron.ironing_bands must be among {BANDS_OF_IRONING}, got {b!r}")
    if "calibrated" in ibands and int(c.calibration_trials) == 0:
        raise ValueError("iron.calibration_trials must be > 0 for ironing with the calibrated band")
    todo = specs(int(c.perception_trials), int(c.calibration_trials), int(c.ironing_trials), int(cfg.seed), ibands)
    t0 = time.perf_counter()
    # first everything but the calibrated-band ironing, which needs the calibration
    args = (scene, int(c.max_iterations), controller, {"thesis": BAND})
    done = run_trials([s for s in todo if s.band != "calibrated"], out, int(c.workers), args)
    rows = {k: [done[s.key] for s in todo if s.kind == k and s.key in done] for k in KINDS}
    cal = calibrate(rows["calibration"]) if rows["calibration"] else None
    if cal is not None and "calibrated" in ibands:
        args = (scene, int(c.max_iterations), controller, {"thesis": BAND, "calibrated": cal["wild_voxel_band"]})
        done = run_trials(todo, out, int(c.workers), args)
    rows = {k: [done[s.key] for s in todo if s.kind == k] for k in KINDS}
    metrics: dict = {"label": cfg.label, "scene": asdict(scene), "controller": asdict(controller), "ironing_bands": ibands,
                     "thesis": {"table_7_5": THESIS_TABLE_7_5, "table_7_6": THESIS_TABLE_7_6}}  # fmt: skip
    sections = [("Setup", f"<pre>{html.escape(__doc__)}</pre>")]
    md = []
    if rows["perception"] and cal is not None:
        tab = table_7_5(rows["perception"], cal)
        metrics["calibration"], metrics["table_7_5"] = cal, tab
        md.append("Table 7.5\n\n" + _md_7_5(tab, cal))
    metrics["table_7_6"] = {}
    for b in ibands:
        sel = [r for r in rows["ironing"] if r["spec"].get("band", "thesis") == b]
        if not sel:
            continue
        figure_7_10(sel, out / f"figure_7_10_{b}.png", f"{b} band {tuple(BAND) if b == 'thesis' else tuple(cal['wild_voxel_band'])}")
        metrics["table_7_6"][b] = sel
        md.append(f"Table 7.6, {b} WiLD band\n\n" + _md_7_6(sel, rows["flat"][0] if rows["flat"] else None))
        sections.append((f"Figure 7.10 ({b} band): wrinkleness per iteration", f"<p><img src='figure_7_10_{b}.png'></p>"))
    metrics["flat"] = rows["flat"]
    text = "\n".join(md)
    sections.insert(1, ("Tables", f"<pre>{html.escape(text)}</pre>"))
    sections.append(("Run", f"<p>{len(done)} trials on record; this run {time.perf_counter() - t0:.0f} s</p>"))
    (out / "tables.md").write_text(text)
    report.write_metrics(out, metrics)
    page = report.write_html(out, f"laundrylab: ironing ({cfg.name})", cfg.label, sections)
    print(f"report written to {page}")
    return page
