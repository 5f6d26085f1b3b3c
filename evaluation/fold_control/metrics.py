"""Per method: how well the folds line up (|d|, eq. 6.6's misalignment at first contact, m),
how often contact came, and what the strip suffered (the fixed end's force, N; the slip on the
table, m)."""

from __future__ import annotations

import numpy as np

WITHIN_M = (0.005, 0.01)


def method_summary(rows: list[dict]) -> dict:
    """Over the episodes of one method. ``misalignment_*`` over the episodes with contact;
    ``within_*`` shares over all episodes (no contact and physics failures count as misses)."""
    n = len(rows)
    contact = [r for r in rows if r["contact"]]
    d = np.array([abs(r["misalignment_m"]) for r in contact], float)
    out = {"episodes": n, "contact_rate": len(contact) / n if n else None,
           "failures": sum(1 for r in rows if r.get("failure")),
           "failures_by_reason": {f: sum(r.get("failure") == f for r in rows) for f in sorted({r.get("failure") for r in rows} - {None})},
           "timeouts": sum(1 for r in rows if r.get("ended") == "timeout"),
           "misalignment_mean_m": float(d.mean()) if len(d) else None, "misalignment_std_m": float(d.std()) if len(d) else None,
           "misalignment_median_m": float(np.median(d)) if len(d) else None,
           "signed_misalignment_mean_m": float(np.mean([r["misalignment_m"] for r in contact])) if contact else None,
           "fx_max_n": max((r["fx_max_abs_n"] for r in rows), default=None),
           "fx_mean_n": float(np.mean([r["fx_mean_abs_n"] for r in rows])) if n else None,
           "slip_mean_m": float(np.mean([r["slip_m"] for r in rows])) if n else None,
           "slip_max_m": max((r["slip_m"] for r in rows), default=None),
           "reward_mean": float(np.mean([r["reward"] for r in rows])) if n else None}  # fmt: skip
    for t in WITHIN_M:
        out[f"within_{round(t * 1000)}mm"] = (float(np.sum(d <= t)) / n) if n else None
    return out


def compute(rows: list[dict], methods: list[str]) -> dict:
    return {"methods": {m: method_summary([r for r in rows if r["method"] == m]) for m in methods}}
