"""Rerun committed trials and compare them with their rows in the report's ``trials.jsonl``.

    python -m evaluation.diagnostics.rerun reports/unfold skirt/12/3d/ours/0
    python -m evaluation.diagnostics.rerun reports/iron ironing/0/1/0/thesis
    python -m evaluation.diagnostics.rerun reports/iron --spot 1      # each code revision's first row

A trial runs in a fresh process with the report's ``run.json`` config, as the harness runs it;
the rows are compared with the wall-clock and provenance fields left out (``seconds``,
``perception_s``, ``ironing_s``, ``wall_s``, ``provenance``: `evaluation.harness.TIMING`).
Prints ``identical`` or each differing field with both values; a field that the committed row
lacks (it predates the field) is listed apart. Exit status 0 when identical, 1 otherwise.

``--spot N`` reruns the first N rows (in file order) of every code revision that made rows of
the report and records each revision's verdict in the report's ``manifest.json``
(``spot_reruns``: the revision, the revision it was rerun under, the keys, identical or the
differences, whether the rows' row config is the one ``run.json`` reruns them with, and the
machine beside the rows'), which the report page shows (`make report`). Tasks with trials: unfold, iron,
fold_control (a controller row needs its policy and FoldNet files where ``run.json`` says).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from omegaconf import OmegaConf

from evaluation import harness as h
from evaluation.harness import MANIFEST, RUN, TRIALS, differences, pool_map, read_json, without_timing


def runner(folder: Path) -> tuple[Callable, Callable, Callable, dict[str, dict], str | None]:
    """(the task's ``row_key``, ``args(row)`` for its ``run_one``, ``run_one``, the rows by key,
    the hash of the row config the reruns use, the report's ``run.json``'s; None where a file it
    hashes is missing) of report ``folder``."""
    run = read_json(folder / RUN)
    if not run:
        raise FileNotFoundError(f"{folder / RUN} is missing: not a report folder written by evaluate.py")
    cfg = OmegaConf.create(run["config"])
    for key, default in (("resume", "same"), ("spot_rerun", 1)):  # keys added after older reports were made
        if key not in cfg:
            cfg[key] = default
    task = run["task"]
    if task == "unfold":
        from evaluation.unfold.config import check, row_config
        from evaluation.unfold.trials import TrialSpec, row_key, run_one

        scene, u = check(cfg), cfg.unfold
        rows = h.load_rows(folder / TRIALS, row_key)
        path, actions = u.get("path", "trapezoidal"), u.get("max_actions", 3)
        rc = h.config_hash(row_config(scene, path, actions))
        return row_key, lambda r: (TrialSpec(**r["spec"]), scene, False, path, actions), run_one, rows, rc
    if task == "iron":
        from evaluation.iron.config import check, row_config
        from evaluation.iron.metrics import calibrate
        from evaluation.iron.trials import IronSpec, row_key, run_one
        from pipelines.iron.path import BAND

        scene, controller = check(cfg)
        rows = h.load_rows(folder / TRIALS, row_key)

        def iron_args(r: dict):
            spec = IronSpec(**r["spec"])
            bands = {"thesis": BAND, "raw": BAND}
            if spec.band == "calibrated":
                bands["calibrated"] = calibrate([x for x in rows.values() if x["spec"]["kind"] == "calibration"])["wild_voxel_band"]
            return (spec, scene, cfg.iron.max_iterations, controller, bands)

        return row_key, iron_args, run_one, rows, h.config_hash(row_config(scene, controller, cfg.iron.max_iterations))
    if task == "fold_control":
        from evaluation.fold_control.config import check, row_config
        from evaluation.fold_control.trials import Spec, row_key, run_one

        env = check(cfg)
        strip = OmegaConf.to_container(cfg.strip, resolve=True)
        rows = h.load_rows(folder / TRIALS, row_key)
        files = (cfg.policy, cfg.state, cfg.foldnet)
        try:
            rc = h.config_hash(row_config(cfg, env))
        except FileNotFoundError:  # a policy or FoldNet file not on this machine: the baselines' rows still rerun
            rc = None
        return row_key, lambda r: (Spec(r["method"], r["episode"], r["seed"]), strip, env, *files), run_one, rows, rc
    raise ValueError(f"{folder}: only the unfold, iron and fold_control replays have trials to rerun, this report is task {task!r}")


def rerun(folder: Path, key: str) -> tuple[dict, dict]:
    """(the committed row, the rerun row) of trial ``key`` of report ``folder``."""
    _, args, fn, rows, _ = runner(folder)
    if key not in rows:
        raise ValueError(f"{folder / TRIALS} has no trial {key!r}; keys look like {next(iter(rows), '?')!r}")
    (new,) = list(pool_map(fn, [args(rows[key])], 1))
    return rows[key], new


def spot(folder: Path, n: int = 1, workers: int = 1) -> list[dict]:
    """Rerun the first ``n`` rows of every code revision of report ``folder``; record and
    return the verdicts (one per revision) in its manifest's ``spot_reruns``."""
    if n < 1:
        raise ValueError(f"--spot must be >= 1 (rows per revision), got {n}")
    key, args, fn, rows, row_hash = runner(folder)
    lines, _ = h.read_lines(folder / TRIALS)
    manifest = read_json(folder / MANIFEST) or {"runs": []}
    last = {key(row): i for i, (_, row) in enumerate(lines)}
    picks: dict[str, list[str]] = {}
    configs: dict[str, set[str]] = {}
    for i, ((_, row), p) in enumerate(zip(lines, h.attribute(lines, manifest))):
        k = key(row)
        if last[k] == i and len(picks.setdefault(p["revision"], [])) < n:  # a row not superseded later in the file
            picks[p["revision"]].append(k)
            configs.setdefault(p["revision"], set()).add(p["row_config"])
    todo = [k for ks in picks.values() for k in ks]
    got = {key(r): r for r in pool_map(fn, [args(rows[k]) for k in todo], workers)}
    now, verdicts = h.revision(), []
    for rev, ks in picks.items():
        diffs = [f"{k}: {d}" for k in ks for d in differences(without_timing(rows[k]), without_timing(got[k]))[0]]
        verdicts.append({"revision": rev, "rerun_at": now, "keys": ks, "identical": not diffs, "differences": diffs[:10],
                         "same_row_config": None if row_hash is None else configs[rev] == {row_hash},
                         **h.machines(manifest, rev)})  # fmt: skip
    kept = [v for v in manifest.get("spot_reruns", []) if (v["revision"], v["rerun_at"]) not in {(x["revision"], now) for x in verdicts}]
    manifest["spot_reruns"] = kept + verdicts
    h.write_json_atomic(folder / MANIFEST, manifest)
    return verdicts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", type=Path, help="a report folder with run.json and trials.jsonl")
    ap.add_argument("key", nargs="?", help="the trial's key, e.g. skirt/12/3d/ours/0 (unfold) or ironing/0/1/0/thesis (iron)")
    ap.add_argument("--spot", type=int, help="rerun the first N rows of every code revision and record the verdicts")
    ap.add_argument("--workers", type=int, default=1)
    a = ap.parse_args(argv)
    if (a.key is None) == (a.spot is None):
        ap.error("give a trial's key or --spot N (not both)")
    if a.spot is not None:
        verdicts = spot(a.report, a.spot, a.workers)
        for v in verdicts:
            what = "identical" if v["identical"] else "differs: " + "; ".join(v["differences"][:3])
            print(f"revision {v['revision']} ({', '.join(v['keys'])}) under {v['rerun_at']}: {what}")
        return 0 if all(v["identical"] for v in verdicts) else 1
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
