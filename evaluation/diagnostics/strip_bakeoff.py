"""The strip bake-off: probes of each candidate strip model against the thesis's fig. 6.3, on
strips drawn by the dataset's randomisation from training seeds (never the evaluation's, which
start at `evaluation.fold_control.config.EVAL_SEED_OFFSET`):

    python -m evaluation.diagnostics.strip_bakeoff [--candidates pybullet pybullet_tuned mujoco]
        [--strips 20] [--seed 0] [--workers 2] [--out reports/strip_bakeoff] [--probes paths push trajectory]

For each candidate (`CANDIDATES`: overrides of the strip scene's config) and each strip (drawn
as episode ``k`` of seed ``seed + k`` by `synth.replay.fold.draw_strip`):

- **paths**: each of the four folding paths, planned from the grasp (L, 0, 0) to above the fixed
  end (0, 0, ``target_height_m``) as the folding environment's baselines are (triangular: apex
  above the fold line at height L / 2; circular: the half circle about the fold line;
  trapezoidal: lift and lowering angles drawn for the strip, height L / 2 where they allow it;
  polygonal: the strip's drawn number of waypoints on the half circle), run in the folding
  environment (`synth.replay.fold.run_episode`, its contact gap the candidate's own,
  `synth.scenes.strip.contact_gap`): the signed layer misalignment d (eq. 6.6, m; > 0 the
  moving end falls short, < 0 it overshoots) at the first contact and after the fold is
  finished (read at the settled strip's own contact), and any physics failure. Fig. 6.3: the
  triangular path under-extends (d > 0), the circular one over-extends (d < 0).
- **crease** (of each settled fold): the crease loop's height (the highest midline point within
  `CREASE_ARC_M` of arc of the fold point, the midline's largest x; m above the flat strip) and
  the gap between the layers (the median vertical distance from the upper branch to the lower
  one below it, away from the crease and the ends; m).
- **push**: the grasped end moved 3 cm towards the fixed end along the table (``push_m``): the
  midline's peak compression (a share of its length, > 0 shorter), its peak height above the
  flat strip (a buckle: a point more than `BUCKLE_M` up; a fabric strip buckles at once), the
  compression reached when it buckled, and any failure ("compression": shorter than the
  checks allow).
- **determinism**: strip 0's triangular fold again in a fresh process: the same midlines, byte
  for byte (their sha256).
- **cost**: wall seconds per simulated second of the folds, and one dataset trajectory of the
  strip scene (251 frames, rendered) in CPU seconds (set-up, simulation, rendering; a strip
  that fails a check is redrawn, as the writer does).
- **label resolution**: the real segments along the 241-point label (the simulated grid's).

Each episode runs in a fresh process (PyBullet's self-collision leaks state between
connections). Lengths m. Each candidate's rows go to ``OUT/<candidate>.json``; the report
(``run.json``, ``metrics.json``, ``tables.md``, ``index.html``) is rebuilt from every candidate
file in ``OUT`` (``make report`` rebuilds it too).
"""

from __future__ import annotations

import argparse
import hashlib
import html
import json
import math
import time
from pathlib import Path

import numpy as np

PATHS = ("triangular", "trapezoidal", "circular", "polygonal")
BUCKLE_M = 0.005
CREASE_ARC_M = 0.03  # m of arc either side of the fold point that count as the crease
END_ARC_M = 0.03  # m of arc at the ends left out of the layer gap
TASK = "strip_bakeoff"
FPS = 60.0  # the strip scene's frames per simulated second

#: candidate -> (overrides of the strip scene's config, what it is)
CANDIDATES: dict[str, tuple[list[str], str]] = {
    "pybullet": (["cloth.engine=pybullet"],
                 "PyBullet's mass-spring strip as the dataset had it: a 25 x 3 simulation grid (17 mm segments) skinned to the "
                 "241 x 3 label mesh, 3 mm collision margin, time step 1/480 s"),
    "pybullet_tuned": (["cloth.engine=pybullet", "cloth.sim_nodes=[49,3]", "cloth.collision_margin=0.0015",
                        "sim.dt=0.00104166666667", "sim.steps_per_frame=16",
                        "cloth.stiffness.mean=340", "cloth.stiffness.std=50", "cloth.stiffness.low=240", "cloth.stiffness.high=440"],
                       "PyBullet's strip tuned: a 49 x 3 grid (8 mm segments: finer crease), a 1.5 mm margin (thinner layers), "
                       "half the time step (twice the sub-steps per frame, for the stiffer springs), springs twice as stiff "
                       "(48 springs in series instead of 24 keep the same overall stretch)"),
    "mujoco": (["cloth.engine=mujoco"],
               "MuJoCo's flex strip: an 81 x 3 grid (5 mm segments) of inextensible edges, shell bending of a drawn Young's "
               "modulus, 1.5 mm contact radius, time step 1/480 s; drawn by PyBullet's TinyRenderer from its vertices"),
}  # fmt: skip


def polyline(kind: str, length: float, params: dict, end_height: float) -> np.ndarray:
    """Path ``kind`` (M, 3) m, strip frame, from the grasp (length, 0, 0) to (0, 0, end_height)."""
    from pipelines import paths

    pick, place = np.array([length, 0.0, 0.0]), np.array([0.0, 0.0, end_height])
    if kind == "triangular":
        return paths.triangular(pick, place, length / 2, 0.5)
    if kind == "circular":
        return paths.circular(pick, place, 128, 1.0)
    if kind == "trapezoidal":
        a, b = float(params["path_alpha"]), float(params["path_beta"])
        dz = end_height
        h = min(length / 2, 0.95 * (length + dz / math.tan(b)) / (1 / math.tan(a) + 1 / math.tan(b)))
        return paths.trapezoidal(pick, place, h, a, b)
    if kind == "polygonal":
        return paths.polygonal(pick, place, int(params["path_waypoints"]), 1.0, None)
    raise ValueError(f"kind must be one of {PATHS}, got {kind!r}")


def follow(kind: str, params: dict, step_m: float, end_height: float):
    """A controller that follows path ``kind`` (`polyline`) resampled every ``step_m`` m, then
    ends its phase (None)."""
    from pipelines import paths
    from pipelines.fold import motion_angle

    state: dict = {"k": 1, "pts": None}

    def act(obs: dict):
        if state["pts"] is None:
            poly = polyline(kind, float(obs["grip"][0]), params, end_height)
            state["pts"] = paths.resample(poly, max(2, int(round(paths.length(poly) / step_m)) + 1))
        if state["k"] >= len(state["pts"]):
            return None
        v = state["pts"][state["k"]] - obs["grip"]
        state["k"] += 1
        return motion_angle(v[0], v[2])

    return act


def strip_cfg(candidate: str):
    """The strip scene's config (attribute access) with ``candidate``'s overrides."""
    from hydra import compose, initialize_config_dir

    from synth.config import register
    from synth.scenes.strip import plain

    if candidate not in CANDIDATES:
        raise ValueError(f"candidate must be one of {tuple(CANDIDATES)}, got {candidate!r}")
    register()
    root = Path(__file__).resolve().parents[2]
    overrides = ["dataset=strip", *(f"dataset.{o}" for o in CANDIDATES[candidate][0])]
    with initialize_config_dir(config_dir=str(root / "configs"), version_base="1.3"):
        return plain(compose(config_name="synth", overrides=overrides).dataset)


def env_for(cfg):
    """The folding environment's settings for a candidate: its own contact gap."""
    from synth.replay.fold import FoldEnvConfig
    from synth.scenes.strip import contact_gap

    return FoldEnvConfig(contact_gap_m=contact_gap(cfg.cloth))


def crease(mid: np.ndarray) -> tuple[float, float]:
    """(crease loop height, layer gap), m, of a folded midline (N, 3): the highest point within
    `CREASE_ARC_M` of arc of the fold point (the largest x), and the median vertical distance
    of the upper branch's points (beyond the crease, `END_ARC_M` from the moving end) to the
    lower branch below them (NaN where the upper branch is over no part of the lower one)."""
    from pipelines.fold import arc_length

    m = np.asarray(mid, float)
    s = arc_length(m)
    k = int(np.argmax(m[:, 0]))
    near = np.abs(s - s[k]) <= CREASE_ARC_M
    loop = float(m[near, 2].max())
    lower, upper = m[: k + 1], m[k:]
    su = s[k:]
    sel = (su > s[k] + CREASE_ARC_M) & (su < s[-1] - END_ARC_M)
    order = np.argsort(lower[:, 0])
    lx, lz = lower[order, 0], lower[order, 2]
    ux, uz = upper[sel, 0], upper[sel, 2]
    inside = (ux >= lx[0]) & (ux <= lx[-1])
    if not inside.any():
        return loop, float("nan")
    return loop, float(np.median(uz[inside] - np.interp(ux[inside], lx, lz)))


def _mm(a: np.ndarray, every: int = 4) -> list:
    """A midline (N, 3) m as rounded millimetres, every ``every``-th point (for the report's figure)."""
    return np.round(np.asarray(a, float)[::every, [0, 2]] * 1e3, 1).tolist()


def path_probe(args: tuple) -> dict:
    """One strip, one path (in a worker): ``(candidate, strip index, seed, kind)``."""
    from pipelines.fold import layer_misalignment, self_contact
    from synth.replay.fold import Episode, FoldingEnv, draw_strip
    from synth.world import PhysicsFailure

    candidate, index, seed, kind = args
    cfg = strip_cfg(candidate)
    env = env_for(cfg)
    params = draw_strip(cfg, index, seed).params
    t0 = time.perf_counter()
    ctl = follow(kind, params, env.step_m, env.target_height_m)
    frames = 0
    try:  # `synth.replay.fold.run_episode`, counting the simulated frames
        sim = FoldingEnv(cfg, env, index, seed)
        try:
            while not sim.step(ctl(sim.observe())):
                pass
            ep = sim.finish()
        except PhysicsFailure as err:
            ep = sim.fail(err)
        frames = sim.frames
    except PhysicsFailure as err:
        ep = Episode(index, seed, False, 0, "failed", -1, *[float("nan")] * 4, env.no_contact_reward, float("nan"), 0, err.reason)
    wall = time.perf_counter() - t0
    after = loop = gap = float("nan")
    if len(ep.midlines) and np.isfinite(ep.strip_length_m):
        last = ep.midlines[-1].astype(float)
        c = self_contact(last, env.contact_gap_m, env.contact_min_arc_ratio * ep.strip_length_m)
        after = layer_misalignment(last, c) if c is not None else float("nan")
        if not ep.failure:
            loop, gap = crease(last)
    row = {"probe": "path", "candidate": candidate, "path": kind, "index": index, "seed": seed, "contact": ep.contact,
           "d_first_contact_m": ep.misalignment_m, "d_after_fold_m": after, "crease_loop_m": loop, "layer_gap_m": gap,
           "failure": ep.failure, "strip_length_m": ep.strip_length_m, "control_steps": ep.steps,
           "midlines_sha256": hashlib.sha256(np.ascontiguousarray(ep.midlines).tobytes()).hexdigest(),
           "simulated_s": round(frames / FPS, 4), "wall_s": round(wall, 2)}  # fmt: skip
    if index == 0 and len(ep.midlines):
        row["example_mm"] = {"after_fold": _mm(ep.midlines[-1])}
    return row


def push_probe(args: tuple) -> dict:
    """One strip pushed ``push_m`` towards its fixed end along the table: ``(candidate, index, seed, push_m)``."""
    from pipelines import paths
    from synth.replay.fold import FoldingEnv
    from synth.world import PhysicsFailure

    candidate, index, seed, push_m = args
    cfg = strip_cfg(candidate)
    env = env_for(cfg)
    sim = FoldingEnv(cfg, env, index, seed)
    compression, height, failure, at_buckle = 0.0, 0.0, None, None
    try:
        for _ in range(int(round(push_m / env.step_m))):
            sim.step(0.0)  # phi = 0: towards the fixed end, level
            mid = sim.world.midline()
            compression = max(compression, 1.0 - paths.length(sim.world.sim_nodes()[sim.world.sim_mid]) / sim.length)
            height = max(height, float(mid[:, 2].max()))
            if at_buckle is None and height > BUCKLE_M:
                at_buckle = compression  # how far the strip shortened before it gave way
    except PhysicsFailure as e:
        failure = e.reason
    finally:
        sim.world.close()
    return {"probe": "push", "candidate": candidate, "index": index, "seed": seed, "push_m": push_m, "peak_compression": compression,
            "peak_height_m": height, "buckled": height > BUCKLE_M, "compression_at_buckle": at_buckle, "failure": failure}  # fmt: skip


def trajectory_probe(args: tuple) -> dict:
    """One dataset trajectory of the strip scene (index 0 of ``seed``), rendered: its CPU seconds."""
    from synth.scenes.strip import sample_trajectory, simulate
    from synth.world import PhysicsFailure

    candidate, seed = args
    cfg = strip_cfg(candidate)
    redrawn: list[str] = []
    t0 = time.perf_counter()
    for attempt in range(int(cfg.checks.max_attempts)):  # as the writer does, a strip that fails a check is redrawn
        td = sample_trajectory(cfg, 0, np.random.default_rng(seed if attempt == 0 else [seed, attempt]))
        try:
            r = simulate(cfg, td, seed, [])
            failure, cpu = None, r.cpu_seconds
            break
        except PhysicsFailure as e:
            failure, cpu = e.reason, {}
            redrawn.append(e.reason)
    return {"probe": "trajectory", "candidate": candidate, "seed": seed, "frames": int(cfg.sim.frames), "failure": failure,
            "redrawn": redrawn, "cpu_s": {k: round(v, 2) for k, v in cpu.items()},
            "wall_s": round(time.perf_counter() - t0, 2)}  # fmt: skip


def label_segments(cfg) -> int:
    """Real segments along the 241-point label: the simulated grid's along the strip."""
    return int((cfg.cloth.flex_nodes if cfg.cloth.engine == "mujoco" else cfg.cloth.sim_nodes)[0]) - 1


def _mean(v) -> float | None:
    v = np.asarray([x for x in v if x is not None and np.isfinite(x)], float)
    return float(v.mean()) if len(v) else None


def summarise(rows: list[dict]) -> dict:
    """One candidate's rows -> per path: contacts, the signed mean and median d at first
    contact and after the fold, the share of contacts with d > 0 and with d < 0, the crease,
    failures; the push's compression, buckles and failures; determinism; cost; and whether it
    shows fig. 6.3 (triangular d > 0 and circular d < 0 on most strips with a contact, and the
    push buckling on most strips without a compression failure)."""
    out: dict = {"paths": {}}
    for kind in PATHS:
        rs = [r for r in rows if r["probe"] == "path" and r["path"] == kind and not r.get("repeat")]
        if not rs:
            continue
        d = np.array([r["d_first_contact_m"] for r in rs if r["contact"]], float)
        out["paths"][kind] = {"strips": len(rs), "contacts": len(d),
                              "d_mean_m": float(d.mean()) if len(d) else None, "d_median_m": float(np.median(d)) if len(d) else None,
                              "short_share": float((d > 0).mean()) if len(d) else None,
                              "over_share": float((d < 0).mean()) if len(d) else None,
                              "d_after_mean_m": _mean(r["d_after_fold_m"] for r in rs),
                              "crease_loop_median_m": _median(r.get("crease_loop_m") for r in rs),
                              "layer_gap_median_m": _median(r.get("layer_gap_m") for r in rs),
                              "failures": _failures(rs)}  # fmt: skip
    ps = [r for r in rows if r["probe"] == "push"]
    if ps:
        out["push"] = {"strips": len(ps), "peak_compression_max": max(r["peak_compression"] for r in ps),
                       "peak_compression_mean": float(np.mean([r["peak_compression"] for r in ps])),
                       "buckled": sum(r["buckled"] for r in ps),
                       "compression_at_buckle_median": _median(r.get("compression_at_buckle") for r in ps),
                       "failures": _failures(ps)}  # fmt: skip
    rep = [r for r in rows if r.get("repeat")]
    if rep:
        first = {(r["path"], r["index"]): r["midlines_sha256"] for r in rows if r["probe"] == "path" and not r.get("repeat")}
        out["deterministic"] = all(first.get((r["path"], r["index"])) == r["midlines_sha256"] for r in rep)
    folds = [r for r in rows if r["probe"] == "path" and r.get("simulated_s")]
    if folds:
        out["wall_per_simulated_s"] = float(np.sum([r["wall_s"] for r in folds]) / np.sum([r["simulated_s"] for r in folds]))
    tr = [r for r in rows if r["probe"] == "trajectory"]
    if tr:
        out["trajectory"] = {k: tr[0][k] for k in ("frames", "failure", "cpu_s", "wall_s")}
    tri, circ, push = out["paths"].get("triangular", {}), out["paths"].get("circular", {}), out.get("push", {})
    out["shows_fig_6_3"] = bool(tri.get("short_share") is not None and tri["short_share"] > 0.5
                                and circ.get("over_share") is not None and circ["over_share"] > 0.5)  # fmt: skip
    out["buckles_under_push"] = bool(push and push["buckled"] > push["strips"] / 2 and not push["failures"].get("compression"))
    return out


def _failures(rows: list[dict]) -> dict[str, int]:
    """Failure reason -> count over ``rows``."""
    return {f: sum(r["failure"] == f for r in rows) for f in sorted({r["failure"] for r in rows if r["failure"]})}


def _share(v) -> str:
    return "-" if v is None else f"{v:.0%}"


def _median(v) -> float | None:
    v = np.asarray([x for x in v if x is not None and np.isfinite(x)], float)
    return float(np.median(v)) if len(v) else None


PROBES = ("paths", "push", "trajectory")


def run(candidate: str = "pybullet", strips: int = 20, seed: int = 0, workers: int = 1, push_m: float = 0.03,
        trajectory: bool = True, paths: tuple[str, ...] = PATHS, probes: tuple[str, ...] = PROBES,
        keep: list[dict] | None = None) -> dict:  # fmt: skip
    """The probes of ``candidate`` on ``strips`` strips (strip k: episode k of seed ``seed + k``),
    the folds by ``paths`` (the first of them repeated on strip 0 for determinism). Only
    ``probes`` run (`PROBES`; ``trajectory=False`` drops that one); the rows of the others come
    from ``keep`` (an earlier run's rows of the same candidate, strips and seed)."""
    from evaluation.fold_control.config import EVAL_SEED_OFFSET
    from evaluation.harness import pool_map

    if candidate not in CANDIDATES:
        raise ValueError(f"candidate must be one of {tuple(CANDIDATES)}, got {candidate!r}")
    if strips < 1 or seed < 0 or seed + strips > EVAL_SEED_OFFSET:
        raise ValueError(f"strips must be >= 1 and seeds [seed, seed + strips) inside the training range [0, {EVAL_SEED_OFFSET}), "
                         f"got strips={strips}, seed={seed}")  # fmt: skip
    if not paths or set(paths) - set(PATHS):
        raise ValueError(f"paths must be a non-empty subset of {PATHS}, got {paths!r}")
    if set(probes) - set(PROBES):
        raise ValueError(f"probes must be a subset of {PROBES}, got {probes!r}")
    if not trajectory:
        probes = tuple(p for p in probes if p != "trajectory")
    old = {p: [r for r in keep or [] if r["probe"] == {"paths": "path"}.get(p, p)] for p in PROBES}
    t0 = time.perf_counter()
    rows = old["paths"]
    if "paths" in probes:
        jobs = [(candidate, k, seed + k, kind) for k in range(strips) for kind in paths]
        rows = sorted(pool_map(path_probe, jobs + [(candidate, 0, seed, paths[0])], workers),
                      key=lambda r: (r["index"], PATHS.index(r["path"])))  # fmt: skip
        seen = set()
        for r in rows:  # the second run of strip 0's first fold (pool_map keeps the order of the jobs)
            key = (r["index"], r["path"])
            r["repeat"] = key in seen
            seen.add(key)
    if "push" in probes:
        rows += sorted(pool_map(push_probe, [(candidate, k, seed + k, push_m) for k in range(strips)], workers),
                       key=lambda r: r["index"])  # fmt: skip
    else:
        rows += old["push"]
    rows += pool_map(trajectory_probe, [(candidate, seed)], 1) if "trajectory" in probes else old["trajectory"]
    cfg = strip_cfg(candidate)
    summary = summarise(rows)
    summary["label_segments"] = label_segments(cfg)
    return {"candidate": candidate, "overrides": CANDIDATES[candidate][0], "about": CANDIDATES[candidate][1], "strips": strips,
            "seed": seed, "push_m": push_m, "seconds": round(time.perf_counter() - t0, 1), "summary": summary, "rows": rows}  # fmt: skip


# -- the report ----------------------------------------------------------------------------------

LABEL = "Strip bake-off: which strip model folds as the thesis's fig. 6.3 says cloth does"


def _f(v, scale: float = 1e3, fmt: str = "{:+.1f}") -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v * scale)


def tables(results: dict) -> list:
    from evaluation.tables import Table

    cands = [c for c in CANDIDATES if c in results]
    n = max(r["strips"] for r in results.values())
    cols = ["candidate", "path", "contacts", "mean d", "median d", "d > 0", "d < 0", "d after the fold", "failures"]
    paths_t = Table(cols, title=f"Fig. 6.3 on {n} training strips: signed layer misalignment d at first contact (mm; > 0 short, < 0 over)",
                    )  # fmt: skip
    for c in cands:
        for kind in PATHS:
            p = results[c]["summary"]["paths"].get(kind)
            if p is None:
                continue
            fails = ", ".join(f"{k} {v}" for k, v in p["failures"].items()) or "none"
            paths_t.add([c, kind, f"{p['contacts']} of {p['strips']}", _f(p["d_mean_m"]), _f(p["d_median_m"]), _share(p["short_share"]),
                         _share(p["over_share"]), _f(p["d_after_mean_m"]), fails])  # fmt: skip
    other = Table(title="Push, crease, resolution, determinism and cost",
                  columns=["candidate", "push: peak compression (max)", "push: compression when it buckled (median)", "push: buckled",
                           "push: failures", "crease loop (median, mm)",
                   "layer gap (median, mm)", "label segments", "deterministic", "wall s per simulated s", "trajectory CPU s (sim + render)",
                   "fig. 6.3", "buckles at once"])  # fmt: skip
    for c in cands:
        s = results[c]["summary"]
        pu = s.get("push", {})
        folds = [s["paths"][k] for k in ("triangular", "circular") if k in s["paths"]]
        loop = _median([f["crease_loop_median_m"] for f in folds])
        gap = _median([f["layer_gap_median_m"] for f in folds])
        tr = s.get("trajectory", {})
        cpu = tr.get("cpu_s", {})
        cost = f"{cpu.get('sim', 0) + cpu.get('render', 0):.0f} ({cpu.get('sim', 0):.0f} + {cpu.get('render', 0):.0f})" if cpu else "-"
        other.add([c, _f(pu.get("peak_compression_max"), 100, "{:.1f}%"), _f(pu.get("compression_at_buckle_median"), 100, "{:.1f}%"),
                   f"{pu.get('buckled', 0)} of {pu.get('strips', 0)}",
                   ", ".join(f"{k} {v}" for k, v in pu.get("failures", {}).items()) or "none", _f(loop, fmt="{:.1f}"),
                   _f(gap, fmt="{:.1f}"), str(s.get("label_segments", "-")), {True: "yes", False: "NO"}.get(s.get("deterministic"), "-"),
                   _f(s.get("wall_per_simulated_s"), 1, "{:.1f}"), cost + (f" ({tr['failure']})" if tr.get("failure") else ""),
                   "yes" if s["shows_fig_6_3"] else "no", "yes" if s["buckles_under_push"] else "no"])  # fmt: skip
    return [paths_t, other]


def figure(results: dict, path: Path) -> None:
    from evaluation import report

    plt = report.plt()
    cands = [c for c in CANDIDATES if c in results]
    fig, axes = plt.subplots(len(cands), 1, figsize=(8, 2.2 * len(cands)), squeeze=False)
    for ax, c in zip(axes[:, 0], cands):
        for r in results[c]["rows"]:
            if r["probe"] == "path" and r["index"] == 0 and not r.get("repeat") and r.get("example_mm"):
                xz = np.asarray(r["example_mm"]["after_fold"])
                ax.plot(xz[:, 0], xz[:, 1], lw=1.2, label=r["path"])
        ax.set_title(f"{c}: strip 0 after each path's fold (settled)", fontsize=9)
        ax.set_xlabel("x along the flat strip (mm)")
        ax.set_ylabel("z (mm)")
        ax.set_aspect("equal")
        ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def choice(results: dict) -> str | None:
    """The candidate that shows fig. 6.3 and buckles at once, the cheapest of those (wall per
    simulated second); None when none does."""
    ok = [c for c in CANDIDATES if c in results and results[c]["summary"]["shows_fig_6_3"] and results[c]["summary"]["buckles_under_push"]
          and results[c]["summary"].get("deterministic", True)]  # fmt: skip
    return min(ok, key=lambda c: results[c]["summary"].get("wall_per_simulated_s") or math.inf) if ok else None


def build(out: Path, run: dict) -> dict:
    """The report from the candidate files in ``out``."""
    from evaluation import report

    results = {c: json.loads((out / f"{c}.json").read_text()) for c in CANDIDATES if (out / f"{c}.json").exists()}
    if not results:
        raise FileNotFoundError(f"{out}: no candidate file ({', '.join(f'{c}.json' for c in CANDIDATES)})")
    best = choice(results)
    headline = [{"what": f"{c}: fig. 6.3 (triangular short, circular over) and a push that buckles", "thesis": "both",
                 "ours": ("both" if s["shows_fig_6_3"] and s["buckles_under_push"] else
                          "fig. 6.3 only" if s["shows_fig_6_3"] else "buckles only" if s["buckles_under_push"] else "neither"),
                 "verdict": "reproduced" if s["shows_fig_6_3"] and s["buckles_under_push"] else "not reproduced"}
                for c, s in ((c, r["summary"]) for c, r in results.items())]  # fmt: skip
    m = {"label": LABEL, "summary": headline, "choice": best,
         "candidates": {c: {"summary": r["summary"], "overrides": r["overrides"], "about": r["about"], "command": r.get("command"),
                            "revision": r.get("revision"), "seconds": r.get("seconds")} for c, r in results.items()}}  # fmt: skip
    tabs = tables(results)
    figure(results, out / "folds.png")
    e = html.escape
    about = "".join(f"<li><b>{e(c)}</b> ({e(' '.join(r['overrides']))}): {e(r['about'])}. Run: <code>{e(r.get('command') or '')}</code> "
                    f"at {e(str(r.get('revision')))}, {r.get('seconds', 0) / 60:.0f} min.</li>" for c, r in results.items())  # fmt: skip
    verdict = (f"<p>Chosen: <b>{e(best)}</b>, the cheapest candidate that shows both behaviours.</p>" if best
               else "<p>No candidate shows both behaviours.</p>")  # fmt: skip
    sections = [("Candidates", f"<ul>{about}</ul>{verdict}"), *[(t.title, t.html(title=False)) for t in tabs],
                ("Strip 0 after each fold", "<p><img src='folds.png'></p>"), report.setup_section(run)]  # fmt: skip
    report.publish(out, m, run, sections, tabs)
    return m


def rebuild(folder: Path, run: dict) -> dict:
    """The report from the committed candidate files and ``run.json`` (`make report`)."""
    return {"headline": build(folder, run)["summary"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--candidates", nargs="+", default=list(CANDIDATES), choices=list(CANDIDATES))
    ap.add_argument("--strips", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0, help="the first strip's seed (training range)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--push", type=float, default=0.03, help="m towards the fixed end")
    ap.add_argument("--out", type=Path, default=Path("reports/strip_bakeoff"))
    ap.add_argument("--probes", nargs="+", default=list(PROBES), choices=list(PROBES),
                    help="run only these; the others' rows are kept from OUT/<candidate>.json (same strips, seed and push)")
    a = ap.parse_args(argv)
    from evaluation.harness import command_line, environment, revision, write_json_atomic, write_run

    cmd = command_line().replace("python strip_bakeoff.py", "python -m evaluation.diagnostics.strip_bakeoff")
    a.out.mkdir(parents=True, exist_ok=True)
    rev, env = revision(), environment()  # once: the code the workers import is the tree's at the start
    for c in a.candidates:
        keep, prior = [], {}
        if set(a.probes) != set(PROBES):
            prior = json.loads((a.out / f"{c}.json").read_text())
            if (prior["strips"], prior["seed"], prior["push_m"]) != (a.strips, a.seed, a.push):
                raise SystemExit(f"{a.out / f'{c}.json'} holds strips={prior['strips']} seed={prior['seed']} push={prior['push_m']}; "
                                 f"rerunning some probes needs the same, got {a.strips} {a.seed} {a.push}")  # fmt: skip
            keep = prior["rows"]
        res = {"command": cmd, "revision": rev, "environment": env,
               **run(c, a.strips, a.seed, a.workers, a.push, probes=tuple(a.probes), keep=keep)}  # fmt: skip
        if prior:  # what made the kept rows
            res["earlier"] = [*prior.get("earlier", []), {k: prior.get(k) for k in ("command", "revision", "seconds")}]
        print(c, json.dumps(res["summary"], indent=1))
        write_json_atomic(a.out / f"{c}.json", res)
    run_info = write_run(a.out, TASK, {"name": TASK, "out": str(a.out), "candidates": {c: CANDIDATES[c][0] for c in CANDIDATES},
                                       "strips": a.strips, "seed": a.seed, "push_m": a.push})  # fmt: skip
    build(a.out, run_info)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
