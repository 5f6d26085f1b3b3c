"""Perception and ironing trials in simulation, and the resumable run of them.

Trials (`synth.replay.iron`): a rectangular panel with one or two soft wrinkles (ridges in its
rest shape) settles on the ironing board; the scan fuses seven views into one coloured cloud
(2.5 mm voxels, 1 mm depth noise). Positions in metres, world frame (z up).

Table 7.5 (``perception`` trials, half with one wrinkle, half with two): the garment is
segmented (`pipelines.iron.segmentation`); on its points, in the board frame, WiLD (exact and
voxel) and RSD are computed and timed in the same process; each descriptor's wrinkle mask is
scored by the Jaccard index (JSI = |M & G| / |M | G| over the scan's points) against the
ground truth G: the garment surface more than 3 mm above the flat garment (the ridges the
scene created). Masks: WiLD by eq. 5.5 with the thesis's band (0.4, 0.95) after min-max
normalisation; RSD by r_min < `RSD_THRESHOLD`. Each row also stores the JSI of every value of
the calibration grids, so that calibration and report need only ``trials.jsonl``.

Table 7.6 and figure 7.10 (``ironing`` trials): scan -> `plan_ironing` -> the controller
(`pipelines.iron.IroningController`) drives the simulated iron along the waypoints -> settle
-> rescan, until the plan finds no path, the wrinkleness is zero, ``max_iterations``, the scan's
garment footprint on the board has shrunk below `FOOTPRINT_LIMIT` of the first scan's, or the
perception fails on a rescan (the row's ``stop`` says which; only the scan decides). Recorded
per iteration: wrinkleness (eq. 7.7), the footprint (m²) and its ratio to the first scan's, the
ground-truth wrinkle share and the wrinkle's height (highest node above the flat garment), the
share of nodes off the board (simulator state, measured only), perception and simulation
times, the measured pressing force, and
how often the sole touched the board itself (i.e. went through the cloth). A flat panel (no
wrinkle) gives the wrinkleness floor.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from evaluation.iron.config import (
    BAND_GRID,
    FOOTPRINT_LIMIT,
    PLAN_NORMALISE,
    RSD_GRID,
    RSD_THRESHOLD,
    SEED_OFFSET,
    WILD_NAMES,
    grid_key,
    threshold_key,
)
from pipelines.iron import ControllerConfig, IroningController, plan_ironing, rsd, wild
from pipelines.iron.path import BAND, wrinkle_mask
from pipelines.iron.plan import board_frame_points
from synth.replay.iron import IroningSceneConfig, IroningWorld, draw_trial, make_world
from synth.world import PhysicsFailure


@dataclass
class IronSpec:
    """One trial; ``band`` (ironing trials): the plan band, the thesis's WiLD band or the one
    calibrated on the calibration trials (the same scenes under both)."""

    kind: str
    index: int
    wrinkles: int
    seed: int = 0
    band: str = "thesis"

    @property
    def key(self) -> str:
        k = f"{self.kind}/{self.index}/{self.wrinkles}/{self.seed}"
        return f"{k}/{self.band}" if self.kind == "ironing" else k


def row_key(row: dict) -> str:
    return IronSpec(**row["spec"]).key


def specs(perception: int, calibration: int, ironing: int, seed: int, bands=("thesis",)) -> list[IronSpec]:
    """Half of each set with one wrinkle, half with two (one wrinkle first); the ironing
    trials once per plan band; one flat panel."""
    out = []
    for kind, n in (("perception", perception), ("calibration", calibration)):
        out += [IronSpec(kind, i, 1 if i < (n + 1) // 2 else 2, seed) for i in range(n)]
    out += [IronSpec("ironing", i, 1 if i < (ironing + 1) // 2 else 2, seed, b) for b in bands for i in range(ironing)]
    return out + [IronSpec("flat", 0, 0, seed)]


def world_for(spec: IronSpec, scene: IroningSceneConfig, world_cls: type | None = None) -> tuple[IroningWorld, np.random.Generator]:
    """The trial's settled world (of ``scene.engine``, or ``world_cls``, a probe's subclass) and
    the generator of its sensor noise (both from its seed)."""
    rng = np.random.default_rng([spec.seed, SEED_OFFSET[spec.kind] + spec.index])
    trial = draw_trial(rng, spec.wrinkles, scene)
    world = world_cls(trial, scene) if world_cls is not None else make_world(trial, scene)
    world.settle()
    return world, rng


def jsi(mask: np.ndarray, truth: np.ndarray) -> float:
    """Jaccard index of two boolean masks (1.0 when both are empty)."""
    union = np.logical_or(mask, truth).sum()
    return float(np.logical_and(mask, truth).sum() / union) if union else 1.0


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


def perception_trial(spec: IronSpec, scene: IroningSceneConfig) -> dict:
    """Table 7.5's measurements on one scene, with the JSI of every calibration grid value."""
    world, rng = world_for(spec, scene)
    try:
        scan = world.scan(rng)
        height = world.wrinkle_height()
    finally:
        world.close()
    t0 = time.perf_counter()
    plan = plan_ironing(scan.points, scan.colors, method="voxel")
    t_plan = time.perf_counter() - t0
    # the flat panel's score under the "raw" plan band (the floor its table reports)
    raw = plan_ironing(scan.points, scan.colors, method="voxel", normalise=PLAN_NORMALISE["raw"]) if spec.kind == "flat" else None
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
    # how far the voxel approximation's thesis-band mask is from the exact one's on this scan
    exact_vs_voxel = jsi(wrinkle_mask(values["wild_exact"], BAND), wrinkle_mask(values["wild_voxel"], BAND))
    grid = {name: {grid_key(b): masks_jsi(g, truth, {name: values[name]}, b, 0.0)[name] for b in BAND_GRID}
            for name in WILD_NAMES}  # fmt: skip
    grid["rsd_min"] = {threshold_key(t): masks_jsi(g, truth, {"rsd_min": values["rsd_min"]}, BAND, t)["rsd_min"] for t in RSD_GRID}
    return {"spec": asdict(spec), "points": int(len(scan.points)), "garment_points": int(g.sum()),
            "segmentation_iou": jsi(g, scan.garment), "truth_points": int(truth.sum()), "wrinkle_height_m": height,
            "jsi": scores, "exact_vs_voxel_jsi": exact_vs_voxel, "grid": grid, "seconds": {**seconds, "plan_ironing": t_plan},
            "plan_wrinkleness": plan.wrinkleness, "error": "",
            **({"plan_wrinkleness_raw": raw.wrinkleness} if raw is not None else {})}  # fmt: skip


def _stop_reason(row: dict, waypoints: int, wrinkleness: float) -> str:
    if row["footprint_ratio"] < FOOTPRINT_LIMIT:
        return "garment displaced"
    if wrinkleness == 0:  # no wrinkle between the thresholds, so no path either: the thesis's stop
        return "zero wrinkleness"
    if waypoints == 0:
        return "no path"
    return "iteration limit"


def ironing_trial(spec: IronSpec, scene: IroningSceneConfig, max_iterations: int, controller: ControllerConfig,
                  band=BAND, normalise: str = "minmax") -> dict:  # fmt: skip
    """Table 7.6: scan, plan (``band`` and ``normalise`` as `pipelines.iron.plan_ironing`'s), iron,
    until no path, zero wrinkleness, ``max_iterations``, the
    garment's footprint in the scan shrunk below `FOOTPRINT_LIMIT` of the first's, or the
    perception failing on a rescan; the row's ``stop`` says which."""
    world, rng = world_for(spec, scene)
    its, stop, first_footprint = [], "iteration limit", None
    try:
        for it in range(max_iterations + 1):
            t0 = time.perf_counter()
            scan = world.scan(rng)
            try:
                plan = plan_ironing(scan.points, scan.colors, band=band, normalise=normalise)
            except ValueError as e:  # the first scan's failure is the trial's error; a rescan's, what the robot sees
                if it == 0:
                    raise
                stop = f"perception failed: {e}"
                break
            t_perc = time.perf_counter() - t0
            g = plan.segmentation.garment
            footprint = plan.stages["footprint_m2"]
            first_footprint = footprint if first_footprint is None else first_footprint
            row = {"iteration": it, "wrinkleness": plan.wrinkleness, "truth_share": float(scan.wrinkle[g].mean()) if g.any() else 0.0,
                   "footprint_m2": footprint, "footprint_ratio": footprint / first_footprint if first_footprint > 0 else 1.0,
                   "wrinkle_height_m": world.wrinkle_height(), "off_board_share": world.off_board_share(),
                   "perception_s": t_perc, "waypoints": int(len(plan.waypoints)),
                   "jsi_plan": jsi(plan.wrinkle_mask, scan.wrinkle)}  # fmt: skip
            its.append(row)
            stop = _stop_reason(row, len(plan.waypoints), plan.wrinkleness)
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


def run_one(args) -> dict:
    """One trial in a worker: ``(spec, scene, max_iterations, controller, plan bands by name)``, a
    plan band's value its (low, high) band (normalised as `PLAN_NORMALISE` says)."""
    spec, scene, max_iterations, controller, bands = args
    t0 = time.perf_counter()
    try:
        if spec.kind == "ironing":
            row = ironing_trial(spec, scene, max_iterations, controller, tuple(bands[spec.band]), PLAN_NORMALISE[spec.band])
        else:
            row = perception_trial(spec, scene)
    except PhysicsFailure as e:
        row = {"spec": asdict(spec), "error": f"PhysicsFailure: {e}"}
    row["wall_s"] = time.perf_counter() - t0
    return row


def run(cfg):
    """Run (or resume) the trials of ``cfg`` (composed `configs/evaluate.yaml`, task iron), the
    calibrated-band ironing after the calibration, then write the report."""
    from omegaconf import OmegaConf

    from evaluation.harness import TrialLog, write_run
    from evaluation.iron import report
    from evaluation.iron.config import check, row_config
    from evaluation.iron.metrics import calibrate

    scene, controller = check(cfg)
    c = cfg.iron
    todo = specs(c.perception_trials, c.calibration_trials, c.ironing_trials, cfg.seed, list(c.ironing_bands))
    t0 = time.perf_counter()
    trials = TrialLog(cfg.out, row_key, row_config(scene, controller, c.max_iterations), cfg.resume, cfg.spot_rerun)
    trials.check()

    def args(bands):
        return lambda s: (s, scene, c.max_iterations, controller, bands)

    def longest_first(ss):
        return sorted(ss, key=lambda s: s.kind != "ironing")

    # everything but the calibrated-band ironing first: it needs the calibration
    fixed = {"thesis": BAND, "raw": BAND}  # the plan bands that need no calibration
    if c.run_missing:
        first = longest_first(s for s in todo if s.band != "calibrated")
        trials.run(first, lambda s: s.key, run_one, args(fixed), c.workers)
    cal_rows = trials.rows([s for s in todo if s.kind == "calibration"], lambda s: s.key)
    if c.run_missing and cal_rows and "calibrated" in c.ironing_bands:
        band = calibrate(cal_rows)["wild_voxel_band"]
        trials.run(longest_first(todo), lambda s: s.key, run_one, args({**fixed, "calibrated": band}), c.workers)
    run = write_run(trials.out, "iron", OmegaConf.to_container(cfg, resolve=True), time.perf_counter() - t0,
                    trials.summary(todo, lambda s: s.key))  # fmt: skip
    return report.build(trials.out, trials.rows(todo, lambda s: s.key), run)
