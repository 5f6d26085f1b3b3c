"""Stopping rules for the unfolding loop, evaluated offline on a replay's logged trials (not a
speed benchmark). A trial is deterministic in its spec and a stopping rule only truncates it:
stopping before action k leaves the coverage where action k - 1 left it, so every rule that
reads what the robot saw (`TrialResult.observations`) can be scored exactly on the trials of
a method that logged them. Trials with a physics failure are left out (as in the tables).

    python -m evaluation.diagnostics.unfold_stopping [reports/unfold/trials.jsonl] [--method ours]

Rules: the method as run; at most one action; stop before a later action once the observed
garment area exceeds ``r`` times the first observation's (the garment already spread out);
stop when the highest region covers less than ``s`` of the garment. Printed per variant: mean
coverage at the end (top-view area over the flat garment's), unfolded share (>= 95%), actions.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def stop_index(obs: list[dict], rule: str, value: float) -> int | None:
    """The observation before whose action the rule stops (None: never)."""
    for k, o in enumerate(obs):
        if rule == "max_actions" and k >= value:
            return k
        if rule == "area" and k >= 1 and o["garment_area_m2"] > value * obs[0]["garment_area_m2"]:
            return k
        if rule == "share" and o.get("highest_region_share", 1.0) < value:
            return k
    return None


def score(rows: list[dict], rule: str, value: float) -> dict:
    end, actions = [], []
    for r in rows:
        cov = [r["coverage_folded"], *r["coverage_after"]]
        n = r["actions"]
        k = stop_index(r["observations"], rule, value) if rule != "as run" else None
        if k is not None and k < n:
            n = k
        end.append(cov[n] / r["coverage_flat"])
        actions.append(n)
    e = np.array(end)
    return {"coverage_end": float(e.mean()), "unfolded_pct": float(100 * np.mean(e >= 0.95)), "actions": float(np.mean(actions))}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("trials", nargs="?", default="reports/unfold/trials.jsonl")
    ap.add_argument("--method", default="ours")
    a = ap.parse_args(argv)
    rows = [json.loads(line) for line in Path(a.trials).read_text().splitlines() if line.strip()]
    rows = [r for r in rows if r["spec"]["method"] == a.method and not r["error"].startswith("PhysicsFailure")]
    if not rows or any("observations" not in r for r in rows):
        raise SystemExit(f"{a.trials}: no trials of method {a.method!r} with logged observations")
    shares = [o["highest_region_share"] for r in rows for o in r["observations"] if "highest_region_share" in o]
    first = [r["observations"][0].get("highest_region_share") for r in rows if r["observations"]]
    first = [v for v in first if v is not None]
    print(f"highest-region share of the garment, {len(shares)} observations: min {min(shares):.3f}, 5th percentile "
          f"{np.percentile(shares, 5):.3f}, median {np.median(shares):.3f}; first observations: median {np.median(first):.3f}")
    rules = [("as run", 0.0), ("max_actions", 1), ("area", 1.0), ("area", 1.1), ("area", 1.2), ("share", 0.1), ("share", 0.2)]
    for variant in sorted({r["spec"]["variant"] for r in rows}):
        sel = [r for r in rows if r["spec"]["variant"] == variant]
        print(f"{a.method}, {variant} variant, {len(sel)} trials")
        for k in range(3):  # what each action did: coverage change over the flat area
            d = [(r["coverage_after"][k] - ([r["coverage_folded"], *r["coverage_after"]][k])) / r["coverage_flat"]
                 for r in sel if len(r["coverage_after"]) > k]  # fmt: skip
            if d:
                lost = 100 * np.mean(np.array(d) < 0)
                print(f"  action {k + 1}: {len(d)} taken, mean coverage change {np.mean(d):+.3f}, lost coverage in {lost:.0f}%")
        for rule, value in rules:
            s = score(sel, rule, value)
            name = rule if rule == "as run" else f"{rule} {value}"
            print(f"  {name:>16}: coverage at the end {s['coverage_end']:.3f}, unfolded {s['unfolded_pct']:.1f}%, "
                  f"actions {s['actions']:.2f}")


if __name__ == "__main__":
    main()
