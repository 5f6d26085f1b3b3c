"""Calibration probe of the folding controller's training world (not a speed benchmark): the
chain of balls (`synth.replay.chain`) folded along the triangular and circular paths on the
same strips as a committed cloth-strip report (its `trials.jsonl`), for a
grid of the chain's joint stiffness and damping, against the misalignment d those strips gave
in the strip scene. Prints, per grid point, the chain's mean d per path, its mean absolute
difference from the cloth's d on the same strips, and the correlation across strips.

    python -m evaluation.diagnostics.fold_chain [--report reports/fold_control]

Chain properties of a strip (drawn as the environment draws it, from the row's seed and
attempt): its length and mass, joint stiffness = ``stiffness_scale`` x its bending stiffness
(the mass-spring model's springBendingStiffness; the two models' units differ, hence the
scale), joint damping = ``damping_scale`` x its stiffness. The chosen pair is
`synth.replay.chain.CALIBRATED` (docs/fold.md has the table).
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np


def cloth_rows(report: Path) -> list[dict]:
    """The rows of the baselines that reached contact in a committed report."""
    rows = [json.loads(line) for line in (report / "trials.jsonl").read_text().splitlines() if line.strip()]
    return [r for r in rows if r["method"] in ("triangular", "circular") and r["contact"]]


def strip_params(rows: list[dict]) -> list[dict]:
    """Each row's strip as the environment drew it (seed, then [seed, attempt] for redraws)."""
    from omegaconf import OmegaConf

    from synth.config import StripConfig
    from synth.replay.fold import draw_strip
    from synth.scenes.strip import plain

    cfg = plain(OmegaConf.structured(StripConfig))
    return [draw_strip(cfg, r["episode"], r["seed"], int(r["attempts"]) - 1).params for r in rows]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--report", default="reports/fold_control")
    ap.add_argument("--stiffness", type=float, nargs="+", default=[0.002, 0.005, 0.01, 0.02, 0.05])
    ap.add_argument("--damping", type=float, nargs="+", default=[0.001, 0.1, 1.0])
    a = ap.parse_args(argv)
    from synth.replay.chain import chain_properties, fold_batch, path_policy

    rows = cloth_rows(Path(a.report))
    params = strip_params(rows)
    kinds = [r["method"] for r in rows]
    d_cloth = np.array([r["misalignment_m"] for r in rows])
    print(f"{len(rows)} strips with contact in the strip scene ({a.report}); cloth mean d (mm): "
          + ", ".join(f"{k} {1e3 * d_cloth[np.array(kinds) == k].mean():.1f}" for k in ("triangular", "circular")))  # fmt: skip
    print("stiffness_scale damping_scale | chain mean d tri / circ (mm) | mean |chain - cloth| (mm) | corr | no contact")
    for s, dmp in itertools.product(a.stiffness, a.damping):
        props = chain_properties(params, s, dmp)
        out = fold_batch(props, path_policy(kinds), step_m=0.0025, max_steps=480)
        d = out["misalignment_m"]
        ok = np.isfinite(d)
        m = {k: 1e3 * np.nanmean(np.where(np.array(kinds) == k, d, np.nan)) for k in ("triangular", "circular")}
        diff = 1e3 * np.abs(d - d_cloth)[ok].mean()
        corr = np.corrcoef(d[ok], d_cloth[ok])[0, 1] if ok.sum() > 2 and np.std(d[ok]) > 0 else float("nan")
        print(f"{s:15g} {dmp:13g} | {m['triangular']:8.1f} / {m['circular']:6.1f} | {diff:8.1f} | "
              f"{corr:+.2f} | {(~ok).sum()}")

if __name__ == "__main__":
    main()
