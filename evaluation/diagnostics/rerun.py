"""Rerun one committed trial and compare it with its row in the report's ``trials.jsonl``.

    python -m evaluation.diagnostics.rerun reports/unfold skirt/12/3d/ours/0
    python -m evaluation.diagnostics.rerun reports/iron ironing/0/1/0/thesis

The trial runs in a fresh process with the report's ``run.json`` config, as the harness runs
it; the rows are compared with the wall-clock fields left out (``seconds``, ``perception_s``,
``ironing_s``, ``wall_s``: they differ on every run). Prints ``identical`` or each differing
field with both values; a field that the committed row lacks (it predates the field) is listed
apart. Exit status 0 when identical, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from omegaconf import OmegaConf

from evaluation.harness import RUN, TRIALS, load_rows, pool_map, read_json

TIMING = {"seconds", "perception_s", "ironing_s", "wall_s"}


def without_timing(x):
    if isinstance(x, dict):
        return {k: without_timing(v) for k, v in x.items() if k not in TIMING}
    if isinstance(x, list):
        return [without_timing(v) for v in x]
    return x


def differences(old, new, path: str = "") -> tuple[list[str], list[str]]:
    """(fields that differ, fields only the new row has), as dotted paths."""
    if isinstance(old, dict) and isinstance(new, dict):
        diff, extra = [], []
        for k in new:
            if k not in old:
                extra.append(f"{path}{k}")
            else:
                d, e = differences(old[k], new[k], f"{path}{k}.")
                diff += d
                extra += e
        diff += [f"{path}{k} (only in the committed row)" for k in old if k not in new]
        return diff, extra
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        diff, extra = [], []
        for i, (a, b) in enumerate(zip(old, new)):
            d, e = differences(a, b, f"{path}{i}.")
            diff += d
            extra += e
        return diff, extra
    if json.dumps(old) == json.dumps(new):
        return [], []
    shown = [json.dumps(v) if len(json.dumps(v)) <= 60 else json.dumps(v)[:57] + "..." for v in (old, new)]
    return [f"{path.rstrip('.')}: committed {shown[0]}, rerun {shown[1]}"], []


def rerun(folder: Path, key: str) -> tuple[dict, dict]:
    """(the committed row, the rerun row) of trial ``key`` of report ``folder``."""
    run = read_json(folder / RUN)
    if not run:
        raise FileNotFoundError(f"{folder / RUN} is missing: not a report folder written by evaluate.py")
    cfg = OmegaConf.create(run["config"])
    if run["task"] == "unfold":
        from evaluation.unfold.config import check
        from evaluation.unfold.trials import TrialSpec, row_key, run_one

        scene = check(cfg)
        rows = load_rows(folder / TRIALS, row_key)
        if key not in rows:
            raise ValueError(f"{folder / TRIALS} has no trial {key!r}; keys look like {next(iter(rows), '?')!r}")
        u = cfg.unfold
        args = (TrialSpec(**rows[key]["spec"]), scene, False, u.get("path", "trapezoidal"), u.get("max_actions", 3))
    elif run["task"] == "iron":
        from evaluation.iron.config import check
        from evaluation.iron.metrics import calibrate
        from evaluation.iron.trials import IronSpec, row_key, run_one
        from pipelines.iron.path import BAND

        scene, controller = check(cfg)
        rows = load_rows(folder / TRIALS, row_key)
        if key not in rows:
            raise ValueError(f"{folder / TRIALS} has no trial {key!r}; keys look like {next(iter(rows), '?')!r}")
        spec = IronSpec(**rows[key]["spec"])
        bands = {"thesis": BAND}
        if spec.band == "calibrated":
            bands["calibrated"] = calibrate([r for r in rows.values() if r["spec"]["kind"] == "calibration"])["wild_voxel_band"]
        args = (spec, scene, cfg.iron.max_iterations, controller, bands)
    else:
        raise ValueError(f"{folder}: only the unfold and iron replays have trials to rerun, this report is task {run['task']!r}")
    (new,) = list(pool_map(run_one, [args], 1))
    return rows[key], new


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", type=Path, help="a report folder with run.json and trials.jsonl")
    ap.add_argument("key", help="the trial's key, e.g. skirt/12/3d/ours/0 (unfold) or ironing/0/1/0/thesis (iron)")
    a = ap.parse_args(argv)
    old, new = rerun(a.report, a.key)
    diff, extra = differences(without_timing(old), without_timing(new))
    if extra:
        print(f"fields the committed row lacks (it predates them): {', '.join(extra)}")
    if not diff:
        print(f"{a.key}: identical to its committed row (wall-clock fields left out)")
        return 0
    for d in diff:
        print(f"{a.key}: differs at {d}")
    return 1


if __name__ == "__main__":
    raise SystemExit(main())
