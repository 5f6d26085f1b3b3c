"""Two unfolding runs compared on the trials they share (same category, index, variant, method
and seed), from their ``trials.jsonl`` alone: no simulation, and a run still in progress (rows
only, no ``run.json``) can be read.

    python -m evaluation.diagnostics.unfold_paired reports/unfold_crease reports/unfold [--indices 0-4]

``--indices A-B`` keeps the trials of indices A to B only (0-4: table 7.3's trials, as
`evaluation.unfold.trials.plan_specs` numbers them), so a comparison stays the same while a run
adds rows.

Prints a Markdown table, one row per variant, method and run: the shared trials, the thesis's
three stages' successes (segmentation, clustering, pick & place; `evaluation.unfold.metrics`
defines them), how many were unfolded (true coverage >= 95% when the trial ended) within three
actions, the trials that ended in an error or a physics failure, and the median and the sum of
the rows' wall seconds (``seconds.total``: set-up, sensing, planning and actions; the sum in
hours). A second table says where each failed pick & place failed, first stage first, on the
trials whose first plan had an action: the method's own fold edge off the scripted line (25
degrees, 5 cm), the gripper at the pick closing mostly on cloth other than the flap, or the
place more than 5 cm from the pick's mirror. A third counts the first observations on which the
method's own fold edge lay on the scripted line, and the pick & place successes with and
without it.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from evaluation.harness import TRIALS, load_rows
from evaluation.unfold.config import PLACE_TOLERANCE
from pipelines.unfold import METHODS

STAGES = ("segmentation", "clustering", "pick_place")
#: why a first plan's pick & place failed, in the order they are checked
CAUSES = ("no action", "fold edge off the line", "pick off the flap", "place off")


def spec_key(row: dict) -> tuple:
    s = row["spec"]
    return s["category"], s["index"], s["variant"], s["method"], s["seed"]


def read_trials(folder: Path) -> dict[tuple, dict]:
    path = Path(folder) / TRIALS
    if not path.is_file():
        raise FileNotFoundError(f"{path}: expected the trials.jsonl of an unfolding run, found none")
    rows = {}
    for row in load_rows(path, lambda r: repr(r.get("spec"))).values():
        if "spec" not in row or "success" not in row:
            raise ValueError(f"{path}: expected unfolding rows (with 'spec' and 'success'), got keys {sorted(row)[:8]}")
        rows[spec_key(row)] = row
    return rows


def paired(runs: dict[str, dict[tuple, dict]], max_actions: int = 3) -> tuple[int, dict[tuple, Counter]]:
    """(shared trials, {(variant, method, run name): counts}) over the specs every run has."""
    shared = set.intersection(*(set(r) for r in runs.values()))
    counts: dict[tuple, Counter] = defaultdict(Counter)
    seconds: dict[tuple, list[float]] = defaultdict(list)
    for key in shared:
        for name, rows in runs.items():
            r, c = rows[key], counts[(key[2], key[3], name)]
            c["trials"] += 1
            c["errors"] += bool(r.get("error")) or r.get("stop") == "physics failure"
            seconds[(key[2], key[3], name)].append(float(r.get("seconds", {}).get("total", float("nan"))))
            for st in STAGES:
                c[st] += bool(r["success"].get(st))
            on = bool(r.get("fold_edge_on_line", {}).get(own_rule(r)))
            c["edge on the line"] += on
            c["pick & place, edge on"] += on and bool(r["success"].get("pick_place"))
            c["pick & place, edge off"] += not on and bool(r["success"].get("pick_place"))
            c["unfolded"] += bool(r.get("unfolded")) and r.get("actions", max_actions + 1) <= max_actions
            if not r["success"].get("pick_place"):
                c[failure_cause(r)] += 1
    for k, v in seconds.items():
        counts[k]["median_s"] = float(np.median(v))
        counts[k]["total_h"] = float(np.sum(v)) / 3600
    return len(shared), dict(counts)


def own_rule(row: dict) -> str:
    """The row's method's clustering and fold-edge rule, as ``fold_edge_on_line`` keys them."""
    opts = METHODS[row["spec"]["method"]]
    return f"{opts['clustering']}+{opts['rule']}"


def failure_cause(row: dict) -> str:
    """The first of `CAUSES` that a row whose pick & place failed shows: its method's own fold
    edge (`pipelines.unfold.METHODS`) judged against the scripted line, then the grasp, then the
    place (the tolerance `evaluation.unfold.config.PLACE_TOLERANCE`)."""
    if row.get("place_error_m") is None:
        return CAUSES[0]
    rule = own_rule(row)
    got = row.get("fold_edge_on_line", {})
    if rule not in got:
        raise ValueError(f"{spec_key(row)}: expected the fold edge of rule {rule!r} in 'fold_edge_on_line', got {sorted(got)}")
    if not got[rule]:
        return CAUSES[1]
    if not row.get("pick_on_flap"):
        return CAUSES[2]
    if row["place_error_m"] > PLACE_TOLERANCE:
        return CAUSES[3]
    raise ValueError(f"{spec_key(row)}: pick & place marked failed but every part of it passed")


def table(n: int, counts: dict[tuple, Counter]) -> str:
    lines = [f"{n} shared trials", "",
             "| variant | method | run | trials | segmentation | clustering | pick & place | unfolded within 3 actions | errors"
             " | median wall s | total wall h |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for (variant, method, name), c in sorted(counts.items()):
        cells = [variant, method, name, c["trials"], *(c[s] for s in STAGES), c["unfolded"], c["errors"], f"{c['median_s']:.0f}",
                 f"{c['total_h']:.2f}"]  # fmt: skip
        lines.append("| " + " | ".join(str(x) for x in cells) + " |")
    lines += ["", "Failed pick & place, by the first part that failed:", "",
              "| variant | method | run | failed | " + " | ".join(CAUSES) + " |", "|---|---|---|---|" + "---|" * len(CAUSES)]  # fmt: skip
    for (variant, method, name), c in sorted(counts.items()):
        cells = [variant, method, name, c["trials"] - c["pick_place"], *(c[k] for k in CAUSES)]
        lines.append("| " + " | ".join(str(x) for x in cells) + " |")
    edge = ("edge on the line", "pick & place, edge on", "pick & place, edge off")
    lines += ["", "The method's own fold edge on the scripted line at the first observation:", "",
              "| variant | method | run | trials | " + " | ".join(edge) + " |", "|---|---|---|---|" + "---|" * len(edge)]  # fmt: skip
    for (variant, method, name), c in sorted(counts.items()):
        cells = [variant, method, name, c["trials"], *(c[k] for k in edge)]
        lines.append("| " + " | ".join(str(x) for x in cells) + " |")
    return "\n".join(lines)


def index_range(text: str) -> range:
    """``"A-B"`` (or ``"A"``), trial indices, -> ``range(A, B + 1)``."""
    lo, _, hi = text.partition("-")
    try:
        a, b = int(lo), int(hi or lo)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected trial indices A-B (e.g. 0-4), got {text!r}") from None
    if a < 0 or b < a:
        raise argparse.ArgumentTypeError(f"expected 0 <= A <= B in A-B, got {text!r}")
    return range(a, b + 1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m evaluation.diagnostics.unfold_paired", description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="report folders holding trials.jsonl (two or more)")
    ap.add_argument("--indices", type=index_range, default=None, help="only trial indices A-B (0-4: table 7.3's trials)")
    args = ap.parse_args(argv)
    if len(args.runs) < 2:
        print(f"expected two or more report folders, got {len(args.runs)}", file=sys.stderr)
        return 2
    try:
        runs = {p.name: read_trials(p) for p in args.runs}
        if args.indices is not None:
            runs = {name: {k: r for k, r in rows.items() if k[1] in args.indices} for name, rows in runs.items()}
        text = table(*paired(runs))
    except (FileNotFoundError, ValueError) as e:
        print(e, file=sys.stderr)
        return 2
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
