"""Probes of the simulated cloth strip against the thesis's fig. 6.3, on strips drawn by the
dataset's randomisation from training seeds (never the evaluation's, which start at
`evaluation.fold_control.config.EVAL_SEED_OFFSET`):

    python -m evaluation.diagnostics.strip_bakeoff [--strips 20] [--seed 0] [--workers 2] [--out FILE.json]

For each strip (drawn as episode ``k`` of seed ``seed + k`` by `synth.replay.fold.draw_strip`):

- **paths**: each of the four folding paths, planned from the grasp (L, 0, 0) to above the fixed
  end (0, 0, ``target_height_m``) as the folding environment's baselines are (triangular: apex
  above the fold line at height L / 2; circular: the half circle about the fold line;
  trapezoidal: lift and lowering angles drawn for the strip, height L / 2 where they allow it;
  polygonal: the strip's drawn number of waypoints on the half circle), run in the folding
  environment (`synth.replay.fold.run_episode`): the signed layer misalignment d (eq. 6.6, m;
  > 0 the moving end falls short, < 0 it overshoots) at the first contact, and after the fold
  is finished (read at the settled strip's own contact), and any physics failure. Fig. 6.3:
  the triangular path under-extends (d > 0), the circular one over-extends (d < 0).
- **push**: the grasped end moved 3 cm towards the fixed end along the table (``push_m``):
  the midline's peak compression (a share of its length, > 0 shorter) and its peak height
  above the table (a buckle: a point more than 5 mm up); a fabric strip buckles at once.

Each episode runs in a fresh process (PyBullet's self-collision leaks state between
connections). Lengths m. Today's candidate is the dataset's PyBullet strip (the scene in
``configs/dataset/strip.yaml``); the output is a JSON of rows and per-path summaries.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

PATHS = ("triangular", "trapezoidal", "circular", "polygonal")
BUCKLE_M = 0.005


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


def _strip_cfg():
    from hydra import compose, initialize_config_dir

    from synth.config import register
    from synth.scenes.strip import plain

    register()
    root = Path(__file__).resolve().parents[2]
    with initialize_config_dir(config_dir=str(root / "configs"), version_base="1.3"):
        return plain(compose(config_name="synth", overrides=["dataset=strip"]).dataset)


def path_probe(args: tuple) -> dict:
    """One strip, one path (in a worker): ``(strip index, seed, kind, env)``."""
    from pipelines.fold import layer_misalignment, self_contact
    from synth.replay.fold import draw_strip, run_episode

    index, seed, kind, env = args
    cfg = _strip_cfg()
    params = draw_strip(cfg, index, seed).params
    t0 = time.perf_counter()
    ep = run_episode(cfg, env, index, seed, follow(kind, params, env.step_m, env.target_height_m))
    after = float("nan")
    if len(ep.midlines) and np.isfinite(ep.strip_length_m):
        last = ep.midlines[-1].astype(float)
        c = self_contact(last, env.contact_gap_m, env.contact_min_arc_ratio * ep.strip_length_m)
        after = layer_misalignment(last, c) if c is not None else float("nan")
    return {"probe": "path", "path": kind, "index": index, "seed": seed, "contact": ep.contact,
            "d_first_contact_m": ep.misalignment_m, "d_after_fold_m": after, "failure": ep.failure,
            "strip_length_m": ep.strip_length_m, "wall_s": round(time.perf_counter() - t0, 2)}  # fmt: skip


def push_probe(args: tuple) -> dict:
    """One strip pushed ``push_m`` towards its fixed end along the table: ``(index, seed, env, push_m)``."""
    from pipelines import paths
    from synth.replay.fold import FoldingEnv
    from synth.world import PhysicsFailure

    index, seed, env, push_m = args
    cfg = _strip_cfg()
    sim = FoldingEnv(cfg, env, index, seed)
    compression, height, failure = 0.0, 0.0, None
    try:
        for _ in range(int(round(push_m / env.step_m))):
            sim.step(0.0)  # phi = 0: towards the fixed end, level
            mid = sim.world.midline()
            compression = max(compression, 1.0 - paths.length(mid) / sim.length)
            height = max(height, float(mid[:, 2].max()))
    except PhysicsFailure as e:
        failure = e.reason
    finally:
        sim.world.close()
    return {"probe": "push", "index": index, "seed": seed, "push_m": push_m, "peak_compression": compression,
            "peak_height_m": height, "buckled": height > BUCKLE_M, "failure": failure}  # fmt: skip


def summarise(rows: list[dict]) -> dict:
    """Per path: contacts, the signed mean and median d at first contact and after the fold, the
    share of contacts with d > 0 and with d < 0, failures; the push's compression and buckles."""
    out: dict = {}
    for kind in PATHS:
        rs = [r for r in rows if r["probe"] == "path" and r["path"] == kind]
        d = np.array([r["d_first_contact_m"] for r in rs if r["contact"]], float)
        after = np.array([r["d_after_fold_m"] for r in rs], float)
        after = after[np.isfinite(after)]
        out[kind] = {"strips": len(rs), "contacts": len(d),
                     "d_mean_m": float(d.mean()) if len(d) else None, "d_median_m": float(np.median(d)) if len(d) else None,
                     "short_share": float((d > 0).mean()) if len(d) else None, "over_share": float((d < 0).mean()) if len(d) else None,
                     "d_after_mean_m": float(after.mean()) if len(after) else None,
                     "failures": sorted({r["failure"] for r in rs if r["failure"]})}  # fmt: skip
    ps = [r for r in rows if r["probe"] == "push"]
    if ps:
        out["push"] = {"strips": len(ps), "peak_compression_max": max(r["peak_compression"] for r in ps),
                       "peak_compression_mean": float(np.mean([r["peak_compression"] for r in ps])),
                       "buckled": sum(r["buckled"] for r in ps), "failures": sum(bool(r["failure"]) for r in ps)}  # fmt: skip
    return out


def run(strips: int = 20, seed: int = 0, workers: int = 1, push_m: float = 0.03) -> dict:
    """The probes on ``strips`` strips (strip k: episode k of seed ``seed + k``)."""
    from evaluation.fold_control.config import EVAL_SEED_OFFSET
    from evaluation.harness import pool_map
    from synth.replay.fold import FoldEnvConfig

    if strips < 1 or seed < 0 or seed + strips > EVAL_SEED_OFFSET:
        raise ValueError(f"strips must be >= 1 and seeds [seed, seed + strips) inside the training range [0, {EVAL_SEED_OFFSET}), "
                         f"got strips={strips}, seed={seed}")  # fmt: skip
    env = FoldEnvConfig()
    jobs = [(k, seed + k, kind, env) for k in range(strips) for kind in PATHS]
    rows = sorted(pool_map(path_probe, jobs, workers), key=lambda r: (r["index"], PATHS.index(r["path"])))
    rows += sorted(pool_map(push_probe, [(k, seed + k, env, push_m) for k in range(strips)], workers), key=lambda r: r["index"])
    return {"strips": strips, "seed": seed, "push_m": push_m, "summary": summarise(rows), "rows": rows}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strips", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0, help="the first strip's seed (training range)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--push", type=float, default=0.03, help="m towards the fixed end")
    ap.add_argument("--out", type=Path, help="write the rows and summary as JSON")
    a = ap.parse_args(argv)
    from evaluation.harness import command_line, environment, revision

    res = {"command": command_line().replace("python strip_bakeoff.py", "python -m evaluation.diagnostics.strip_bakeoff"),
           "revision": revision(), "environment": environment(), "candidate": "pybullet (the dataset's strip scene)",
           **run(a.strips, a.seed, a.workers, a.push)}  # fmt: skip
    print(json.dumps(res["summary"], indent=1))
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
