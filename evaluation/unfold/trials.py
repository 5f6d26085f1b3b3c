"""One unfolding trial in simulation, and the resumable run of many.

A trial: a garment of one of the six categories (`synth.replay.garments`) is laid flat, folded
once or twice along random lines by a scripted fold (`synth.replay.unfold.UnfoldWorld.fold`),
left to settle, observed (colour variant: one 640 x 480 RGB-D image from above; 3D variant:
the bird's-eye view and two circular scans fused into one cloud, voxelised at 2.5 mm as a
stand-in for the thesis's Kinect Fusion), planned, and the action executed (grasp the top
layer at the pick, the configured path, trapezoidal by default, release); repeated until the
plan decides (no action: "unfolded" or no fold edge), the robot's workspace check refuses the
place point (off the table), or the action limit. The simulator's coverage is measured after
every action and reported; it never decides when a trial stops. Stages are judged as
`evaluation.unfold.metrics.CRITERIA` says. Positions in metres, world frame (z up, the table
top at z = 0); map pixels (row, col) of the plan's height map.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from evaluation.unfold.config import IOU_MIN, MAX_ACTIONS, PLACE_TOLERANCE
from pipelines.unfold import METHODS, UnfoldPlan, plan_unfold, plan_unfold_cloud, plan_unfold_rgbd
from pipelines.unfold.pick_place import RULES
from pipelines.unfold.plan import CLUSTERINGS
from synth.replay.garments import CATEGORIES, Garment, draw_garment, refine_near
from synth.replay.unfold import SceneConfig, UnfoldWorld, crease_distance, make_world
from synth.world import PhysicsFailure


@dataclass
class TrialSpec:
    category: str
    index: int
    variant: str
    method: str
    seed: int = 0
    folds: int = 1

    @property
    def key(self) -> str:
        return f"{self.category}/{self.index}/{self.variant}/{self.method}/{self.seed}"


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
    #: the first plan judged on its own output (thesis 7.2.3): the top layer under its pick
    #: belongs to the last scripted fold's flap; its place's distance (m) from the pick's mirror
    #: about that fold's line (None without an action)
    pick_on_flap: bool = False
    place_error_m: float | None = None
    #: physical outcome: the share of the area the folds hid that the first action uncovered
    coverage_gain_first: float = 0.0
    unfolded: bool = False
    actions: int = 0
    plan_reason: str = ""
    #: why the trial ended: "plan: unfolded" / "plan: no fold edge", "refused", "action limit",
    #: "physics failure" or "error"
    stop: str = ""
    #: where a physics failure happened: "setup" (the scripted folds: the trial is excluded
    #: for every method alike) or "action" (the method's own: counted against it)
    error_phase: str = ""
    #: per observation, what the robot saw: garment_area_m2, highest_region_share, layer_step_m
    #: (absent when no region or step was found), unfolded, reason
    observations: list[dict] = field(default_factory=list)
    seconds: dict = field(default_factory=dict)
    error: str = ""


def row_key(row: dict) -> str:
    return TrialSpec(**row["spec"]).key


def fold_counts(trials_7_3: int, trials_7_4: int) -> list[int]:
    """Folds (1 or 2) of trial index 0..max - 1, as the thesis mixed them: table 7.3's trials 3
    single and 2 double in every 5 (i % 5 < 3); table 7.4's further trials single until half of
    its trials are, then double (with 5 and 20: 10 single, 10 double)."""
    n = max(trials_7_3, trials_7_4)
    out = [1 if i % 5 < 3 else 2 for i in range(min(trials_7_3, n))]
    singles = sum(1 for f in out[:trials_7_4] if f == 1)
    for _ in range(len(out), n):
        out.append(1 if singles < trials_7_4 // 2 else 2)
        singles += out[-1] == 1
    return out


def trial_specs(categories, indices, variants, methods, seed: int, folds: list[int]) -> list[TrialSpec]:
    """The trials of ``indices`` of each category, trial i with ``folds[i]`` folds. The same
    (category, index) is the same garment and the same folds for every variant and method.
    Ordered by trial index first, so a run stopped part-way has about as many trials of every
    category."""
    return [TrialSpec(c, i, v, m, seed, folds[i]) for i in indices for c in categories for v in variants for m in methods]


def plan_specs(u, seed: int) -> tuple[list[TrialSpec], list[TrialSpec]]:
    """Table 7.3's and table 7.4's trials (7.3's 3D trials are 7.4's first ones)."""
    folds = fold_counts(u.trials_7_3, u.trials_7_4)
    t73 = trial_specs(list(u.categories), range(u.trials_7_3), list(u.variants), list(u.methods), seed, folds)
    t74 = trial_specs(list(u.categories), range(u.trials_7_4), ["3d"], list(u.methods), seed, folds)
    return t73, t74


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
    """The plan's fold edge lies on the scripted fold ``line`` (within 25 degrees and 5 cm)."""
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
        plan = plan_unfold_rgbd(rgb, depth, world.intrinsics(), method=method)
        wfi = pose
    else:
        from pipelines.planes import voxel_indices

        cloud = world.scan(rng)
        first, _ = voxel_indices(cloud, 0.0025)
        cloud = cloud[np.sort(first)]
        t1 = time.perf_counter()
        plan = plan_unfold_cloud(cloud, method=method)
        wfi = np.eye(4)
    return plan, wfi, {"sense": t1 - t0, "plan": time.perf_counter() - t1}


def _judge_first(res: TrialResult, world: UnfoldWorld, plan: UnfoldPlan, wfi: np.ndarray, last_line: dict, method: str) -> np.ndarray:
    """The stage measurements on the first observation, from the simulator's ground truth;
    every clustering x fold-edge rule is planned on this same observation. Returns the true
    layer count per map cell."""
    wfm = _map_to_world(plan, wfi)
    layers = world.layer_map(wfm, plan.mask.shape)
    truth = layers > 0
    res.segmentation_iou = float((plan.mask & truth).sum() / max((plan.mask | truth).sum(), 1))
    h, m = plan.heightmap.height, plan.heightmap.mask
    for cl in CLUSTERINGS:
        for rule in RULES:
            start = "highest" if cl == "watershed" else "centre"
            other = plan_unfold(h, m, plan.resolution, clustering=cl, rule=rule, start=start, stop_flat=False)
            res.fold_edge_on_line[f"{cl}+{rule}"] = _edge_on_line(other, wfm, last_line)
        if other.clusters is not None:
            region = other.clusters.labels == other.clusters.highest
            res.highest_on_fold_by_method[cl] = float((layers[region] >= 2).mean()) if region.any() else 0.0
    res.highest_on_fold = res.highest_on_fold_by_method.get(METHODS[method]["clustering"], 0.0)
    return layers


def mirror_about(p: np.ndarray, line: dict) -> np.ndarray:
    """(2,) world x, y of ``p`` mirrored about a scripted fold ``line``."""
    nrm = np.array([np.cos(np.radians(line["normal_deg"])), np.sin(np.radians(line["normal_deg"]))])
    q = np.asarray(p, float)[:2]
    return q - 2 * (q @ nrm - line["line_offset_m"]) * nrm


def judge_pick_place(res: TrialResult, world: UnfoldWorld, plan: UnfoldPlan, wfi: np.ndarray, last_line: dict) -> None:
    """Thesis 7.2.3's pick & place stage on the plan's own output: the top layer the gripper
    would close on at the pick belongs (mostly) to the last scripted fold's flap, and the place
    lies within `PLACE_TOLERANCE` of the pick's mirror about that fold's line."""
    if plan.pick_px is None:
        return
    pick, place = plan.pick_place_points()
    pick_w = (wfi @ np.r_[pick, 1.0])[:3]
    place_w = (wfi @ np.r_[place, 1.0])[:3]
    grasped = world.grasp_top(pick_w)
    res.pick_on_flap = bool(np.isin(grasped, last_line["flap_nodes"]).mean() > 0.5)
    res.place_error_m = float(np.linalg.norm(place_w[:2] - mirror_about(pick_w, last_line)))


def _act(res: TrialResult, world: UnfoldWorld, plan: UnfoldPlan, wfi: np.ndarray, scene: SceneConfig, path: str) -> bool:
    """Execute the plan's pick and place; False when the place point is off the table (the
    action is refused, as a robot's workspace check would)."""
    pick, place = plan.pick_place_points()
    pick_w = (wfi @ np.r_[pick, 1.0])[:3]
    place_w = (wfi @ np.r_[place, 1.0])[:3]
    if (np.abs(place_w[:2]) > np.array(scene.table_half_extents) - 0.05).any():
        res.plan_reason = f"place point {np.round(place_w[:2], 3).tolist()} m is off the table: action refused"
        return False
    t1 = time.perf_counter()
    world.unfold_action(pick_w, place_w, path)
    res.seconds["act"] = res.seconds.get("act", 0.0) + time.perf_counter() - t1
    res.actions += 1
    res.coverage_after.append(world.coverage())
    return True


def draw_trial(category: str, index: int, seed: int, folds: int, scene: SceneConfig) -> tuple[Garment, list[tuple[float, float]]]:
    """A trial's garment and its scripted folds ((normal_deg, flap) each, for
    `UnfoldWorld.fold`), drawn from the trial's generator in that order; with
    ``scene.crease_edge`` > 0 the garment's mesh refined along the folds' predicted creases
    (`synth.replay.unfold.crease_distance`; the mesh takes no draws, so every trial keeps its
    garment and folds)."""
    rng = np.random.default_rng([seed, CATEGORIES.index(category), index])
    garment = draw_garment(category, rng, max_edge=scene.max_edge)
    lines = [(float(rng.uniform(0, 360)), float(rng.uniform(0.25, 0.45))) for _ in range(folds)]
    if scene.crease_edge > 0 and lines:
        v, t = refine_near(garment.vertices, garment.triangles, crease_distance(garment.vertices, lines), scene.crease_edge,
                           scene.crease_band, scene.max_edge)  # fmt: skip
        garment = Garment(garment.category, garment.outline, v, t, garment.colour, garment.params)
    return garment, lines


def run_trial(spec: TrialSpec, scene: SceneConfig | None = None, iou_min: float = IOU_MIN, max_actions: int = MAX_ACTIONS,
              keep_plan: bool = False, path: str = "trapezoidal") -> tuple[TrialResult, UnfoldPlan | None, np.ndarray | None]:  # fmt: skip
    """One trial; deterministic in ``spec`` (garment, folds and sensor noise from its seed) when
    run in a fresh process (`evaluation.harness.pool_map`). With ``keep_plan`` also the first
    plan and the true layer map (figure 7.8)."""
    scene = scene or SceneConfig()
    cat = CATEGORIES.index(spec.category)
    garment, folds = draw_trial(spec.category, spec.index, spec.seed, spec.folds, scene)
    res = TrialResult(spec)
    first_plan, first_layers = None, None
    t0 = time.perf_counter()
    phase = "setup"
    try:
        with make_world(garment, scene) as w:
            w.settle(0.3)
            res.coverage_flat = w.coverage()
            lines = [w.fold(normal_deg, flap) for normal_deg, flap in folds]
            res.coverage_folded = w.coverage()
            res.seconds["setup"] = time.perf_counter() - t0
            phase = "action"
            noise = np.random.default_rng([spec.seed, cat, spec.index, 1])
            res.stop = "action limit"
            for a in range(max_actions):
                plan, wfi, ts = observe(w, spec.variant, spec.method, noise)
                for k, v in ts.items():
                    res.seconds[k] = res.seconds.get(k, 0.0) + v
                seen = {k: plan.stages[k] for k in ("garment_area_m2", "highest_region_share", "layer_step_m") if k in plan.stages}
                res.observations.append({**seen, "unfolded": plan.unfolded, "reason": plan.reason})
                if a == 0:
                    layers = _judge_first(res, w, plan, wfi, lines[-1], spec.method)
                    judge_pick_place(res, w, plan, wfi, lines[-1])
                    if keep_plan:
                        first_plan, first_layers = plan, layers
                if plan.unfolded:
                    res.plan_reason = plan.reason
                    res.stop = "plan: unfolded" if plan.reason.startswith("no layer step") else "plan: no fold edge"
                    break
                if not _act(res, w, plan, wfi, scene, path):
                    res.stop = "refused"
                    break
    except PhysicsFailure as e:
        res.error, res.error_phase, res.stop = f"PhysicsFailure: {e}", phase, "physics failure"
    except ValueError as e:
        res.error, res.stop = f"ValueError: {e}", "error"
    hidden = max(res.coverage_flat - res.coverage_folded, 1e-9)
    res.coverage_gain_first = float((res.coverage_after[0] - res.coverage_folded) / hidden) if res.coverage_after else 0.0
    res.success = {
        "segmentation": res.segmentation_iou >= iou_min,
        "clustering": res.highest_on_fold >= 0.5,
        "pick_place": bool(res.pick_on_flap and res.place_error_m is not None and res.place_error_m <= PLACE_TOLERANCE),
    }
    res.unfolded = bool(res.coverage_after) and res.coverage_after[-1] >= 0.95 * res.coverage_flat and res.error_phase != "action"
    res.seconds["total"] = time.perf_counter() - t0
    return res, first_plan, first_layers


def run_one(args):
    """`run_trial` in a worker: ``(spec, scene, keep_plan, path, max_actions)`` -> the row (and
    the first plan and layer map with ``keep_plan``, which stops after one action)."""
    spec, scene, keep, path, max_actions = args
    res, plan, layers = run_trial(spec, scene, keep_plan=keep, max_actions=1 if keep else max_actions, path=path)
    return (asdict(res), plan, layers) if keep else asdict(res)


def run(cfg):
    """Run (or resume) the trials of ``cfg`` (composed `configs/evaluate.yaml`, task unfold),
    then write the report; returns the page."""
    from omegaconf import OmegaConf

    from evaluation.harness import TrialLog, write_run
    from evaluation.unfold import report
    from evaluation.unfold.config import check, row_config

    scene = check(cfg)
    u = cfg.unfold
    t73, t74 = plan_specs(u, cfg.seed)
    specs = list({s.key: s for s in t73 + t74}.values())
    t0 = time.perf_counter()
    trials = TrialLog(cfg.out, row_key, row_config(scene, u.path, u.max_actions), cfg.resume, cfg.spot_rerun)
    trials.check()
    if u.run_missing:
        trials.run(specs, lambda s: s.key, run_one, lambda s: (s, scene, False, u.path, u.max_actions), u.workers)
    run = write_run(trials.out, "unfold", OmegaConf.to_container(cfg, resolve=True), time.perf_counter() - t0,
                    trials.summary(specs, lambda s: s.key))  # fmt: skip
    figure = None
    if u.overlays:
        ov = [TrialSpec(c, 0, "3d", m, cfg.seed, 1) for c in u.categories for m in u.methods]
        from evaluation.harness import pool_map

        got = {row_key(r): (r, p, lay) for r, p, lay in pool_map(run_one, [(s, scene, True, u.path, 1) for s in ov], u.workers)}
        figure = [(s, *got[s.key]) for s in ov]
    return report.build(trials.out, trials.rows(specs, lambda s: s.key), run, figure)
