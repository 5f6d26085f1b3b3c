"""What every report shares: a page of sections (``index.html`` with a small stylesheet),
``metrics.json`` with the generator, the revision and the resolved config of the run, and
matplotlib set up headless. `python -m evaluation.report` (``make report``) rebuilds every
report under ``reports/`` from its committed files (``run.json``, ``trials.jsonl``,
``metrics.json``) without running a trial, and writes ``reports/index.html`` linking them with
their headline numbers."""

from __future__ import annotations

import html
import importlib
import json
import sys
from pathlib import Path

from evaluation.harness import RUN, TRIALS, provenance, read_json, write_json_atomic

STYLE = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222;line-height:1.4}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em}th,td{border:1px solid #bbb;padding:.25em .55em;text-align:right}
th{background:#eee}td:first-child,th:first-child{text-align:left}tr.thesis td{font-style:italic;color:#555;background:#fafafa}
h1{font-size:1.5em}h2{font-size:1.2em;margin-top:1.6em;border-bottom:1px solid #ddd}img{max-width:100%}
pre{background:#f6f6f6;padding:.6em;overflow-x:auto;font-size:.85em}.label{font-weight:bold}
td.text{text-align:left;font-family:ui-monospace,monospace;font-size:.85em;word-break:break-all}table.setup th{text-align:left}
.ok{color:#176317;font-weight:bold}.no{color:#a11;font-weight:bold}"""


def plt():
    """matplotlib.pyplot on the Agg backend (no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as pyplot

    return pyplot


def write_html(out: Path, title: str, label: str, sections: list[tuple[str, str]]) -> Path:
    """``out/index.html``: the title, the label and (heading, HTML body) sections."""
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>{STYLE}</style></head><body>",
             f"<h1>{html.escape(title)}</h1><p class='label'>{html.escape(label)}</p>"]  # fmt: skip
    for heading, body in sections:
        parts.append(f"<h2>{html.escape(heading)}</h2>{body}")
    parts.append("</body></html>")
    path = out / "index.html"
    path.write_text("\n".join(parts))
    return path


def write_metrics(out: Path, metrics: dict, run: dict) -> Path:
    """``out/metrics.json``: ``metrics`` with ``generator``, ``revision``, ``command`` and the
    resolved ``config`` of the run (``run``, as `evaluation.harness.write_run` wrote it)."""
    full = dict(metrics)
    full.update({k: run.get(k) for k in ("generator", "revision", "command", "config")})
    path = out / "metrics.json"
    write_json_atomic(path, full)
    return path


def headline_cells(items: list[dict]) -> list[str]:
    """Headline items ({what, thesis, ours, verdict}) as the cells of one table row each, the
    verdict marked."""
    rows = []
    for it in items:
        v = it.get("verdict", "")
        mark = f"<span class='ok'>&#10003; {html.escape(v)}</span>" if v.startswith("reproduced") else (
            f"<span class='no'>&#10007; {html.escape(v)}</span>" if v else "")  # fmt: skip
        rows.append(f"<td>{html.escape(it['what'])}</td><td>{html.escape(str(it.get('thesis', '')))}</td>"
                    f"<td>{html.escape(str(it['ours']))}</td><td class='text'>{mark}</td>")  # fmt: skip
    return rows


def summary_section(items: list[dict]) -> tuple[str, str]:
    """The page's first section: each headline number beside the thesis's, reproduced or not."""
    return ("Summary", "<table><thead><tr><th>measure</th><th>thesis</th><th>ours</th><th>reproduced</th></tr></thead>"
                       f"<tbody>{''.join(f'<tr>{r}</tr>' for r in headline_cells(items))}</tbody></table>")  # fmt: skip


def machine_note(v: dict) -> str:
    """How a spot rerun's machine and row config compare with the rows' (`evaluation.harness.machines`)."""
    here, theirs = v.get("environment"), v.get("rows_environment")
    note = ""
    if here and theirs and v.get("same_environment"):
        note = " on the rows' machine and libraries"
    elif here and theirs:
        parts = [f"{k} {theirs.get(k)} -> {here.get(k)}" for k in sorted(set(here) | set(theirs)) if here.get(k) != theirs.get(k)]
        note = f" on another machine ({', '.join(parts)}: a difference may be the machine's, not the code's)"
    return note + (", with the report's later row config" if v.get("same_row_config") is False else "")


def provenance_section(prov: dict) -> tuple[str, str]:
    """Which code revision made how many of the trial rows, and whether a spot rerun under a
    later revision gave the same rows (`evaluation.harness.provenance`)."""
    e = html.escape
    spots: dict[str, list[dict]] = {}
    for v in prov.get("spot_reruns", []):
        spots.setdefault(v["revision"], []).append(v)
    rows = []
    for rev, n in prov["revisions"].items():
        verdicts = "; ".join(
            f"{'identical' if v['identical'] else 'differs'} under {v['rerun_at']}{machine_note(v)} ({', '.join(v['keys'])}"
            + (f": {'; '.join(v['differences'][:3])}" if v["differences"] else "") + ")"
            for v in spots.get(rev, [])
        )  # fmt: skip
        rows.append(f"<tr><td class='text'>{e(rev)}</td><td>{n}</td><td class='text'>{e(verdicts or 'not rerun')}</td></tr>")
    notes = []
    if prov["attributed"]:
        notes.append(f"{prov['attributed']} rows predate the rows' own provenance field: their revision is read from the "
                     "manifest, counting rows in file order.")  # fmt: skip
    if prov["manifest_rows"] != prov["rows"]:
        notes.append(f"The manifest counts {prov['manifest_rows']} rows added, the file holds {prov['rows']}: the "
                     "attribution by file order may be off where the counts part.")  # fmt: skip
    for a in prov.get("set_aside", []):
        notes.append(f"A partial last line ({a['bytes']} bytes, a kill during its write) was set aside as {a['file']} ({a['at']}).")
    if len(prov.get("row_configs", {})) > 1:
        notes.append(f"The rows come from {len(prov['row_configs'])} row configs: {e(json.dumps(prov['row_configs']))}.")
    body = ("<p>Every row records the code revision that made it. A spot rerun runs a revision's first row again under a "
            "later revision (<code>resume=any</code>, or <code>python -m evaluation.diagnostics.rerun REPORT --spot N</code>) "
            "and compares it with the stored row, wall-clock fields aside.</p>"
            "<table><thead><tr><th>revision</th><th>rows</th><th>spot rerun</th></tr></thead>"
            f"<tbody>{''.join(rows)}</tbody></table>" + "".join(f"<p>{e(n)}</p>" for n in notes))  # fmt: skip
    return ("Rows and code revisions", body)


def publish(out: Path, metrics: dict, run: dict, sections: list[tuple[str, str]], tables: list | None = None) -> Path:
    """Write a report: ``tables.md`` (from `evaluation.tables.Table` objects, when given),
    ``metrics.json`` (`write_metrics`) and ``index.html`` titled by the run's task and name, its
    headline numbers (``metrics["summary"]``: a list, or a dict with ``headline``) first."""
    if tables is not None:
        (out / "tables.md").write_text("\n".join(t.markdown() for t in tables))
    if (out / TRIALS).exists():
        metrics = {**metrics, "provenance": provenance(out)}
        sections = [*sections, provenance_section(metrics["provenance"])]
    write_metrics(out, metrics, run)
    cfg = run.get("config", {})
    s = metrics.get("summary")
    items = s.get("headline") if isinstance(s, dict) else s
    if items:
        sections = [summary_section(items), *sections]
    page = write_html(out, f"laundrylab: {run.get('task')} ({cfg.get('name')})", metrics.get("label", ""), sections)
    print(f"report written to {page}")
    return page


def rebuild_from_metrics(folder: Path, run: dict, build) -> dict:
    """A report whose numbers live in its ``metrics.json`` (no trials): ``build(folder, metrics,
    run)`` again from it; returns the headline summary."""
    m = read_json(folder / "metrics.json")
    if not m:
        raise FileNotFoundError(f"{folder / 'metrics.json'} is missing")
    for k in ("generator", "revision", "command", "config", "summary", "label"):
        m.pop(k, None)
    return {"headline": build(folder, m, run)["summary"]}


def run_time(run: dict) -> str:
    """How long the run took, from ``run.json``: the trials' wall time summed over every
    invocation that added rows (`evaluation.harness.write_run`), else the last invocation's."""
    t = run.get("trials")
    if t:
        missing = t.get("invocations_without_seconds", 0)
        gap = f" ({missing} of them did not record their time)" if missing else ""
        return f"trials: {t['rows']} rows in {t['seconds'] / 60:.1f} min of wall time over {t['invocations']} invocation(s){gap}"
    if run.get("seconds") is not None:
        return f"{run['seconds'] / 60:.1f} min of wall time (one invocation)"
    return "run time not recorded"


def setup_section(run: dict, facts: list[tuple[str, str]] | None = None) -> tuple[str, str]:
    """The run's setup: ``facts`` (name, value) read from its resolved config, the run time
    (`run_time`), the command and revision, and the resolved config itself."""
    cfg = json.dumps(run.get("config", {}), indent=1, sort_keys=True)
    c = run.get("config", {})
    rows = [*(facts or []), ("output", str(c.get("out") or f"reports/{c.get('name') or c.get('task')}")), ("run time", run_time(run)),
            ("command", run.get("command", "")), ("revision", str(run.get("revision")))]  # fmt: skip
    body = "".join(f"<tr><th>{html.escape(k)}</th><td class='text'>{html.escape(v)}</td></tr>" for k, v in rows)
    return ("Setup", f"<table class='setup'>{body}</table>"
                     f"<details><summary>resolved config</summary><pre>{html.escape(cfg)}</pre></details>")  # fmt: skip


TASK_MODULES = {"hang": "evaluation.hang.report", "unfold": "evaluation.unfold.report", "iron": "evaluation.iron.report",
                "fold": "evaluation.fold.report", "fold_control": "evaluation.fold_control.report",
                "strip_bakeoff": "evaluation.diagnostics.strip_bakeoff"}


def rebuild(folder: Path) -> dict:
    """Rebuild one report folder from its ``run.json`` (and trials or metrics); returns its
    headline summary."""
    run = read_json(folder / RUN)
    if not run:
        raise FileNotFoundError(f"{folder / RUN} is missing: not a report folder written by evaluate.py")
    task = run.get("task")
    if task not in TASK_MODULES:
        raise ValueError(f"{folder / RUN}: task must be one of {tuple(TASK_MODULES)}, got {task!r}")
    return importlib.import_module(TASK_MODULES[task]).rebuild(folder, run)


def write_index(root: Path, summaries: dict[str, dict]) -> Path:
    """``root/index.html``: one row per report with its headline numbers beside the thesis's."""
    rows = []
    for name, s in sorted(summaries.items()):
        link = f"<td><a href='{html.escape(name)}/index.html'>{html.escape(name)}</a></td>"
        rows += [f"<tr>{link}{r}</tr>" for r in headline_cells(s.get("headline", []))]
    body = ("<table><thead><tr><th>report</th><th>measure</th><th>thesis</th><th>ours</th><th>reproduced</th></tr></thead>"
            f"<tbody>{''.join(rows)}</tbody></table>")  # fmt: skip
    path = root / "index.html"
    path.write_text(f"<!doctype html><html><head><meta charset='utf-8'><title>laundrylab reports</title><style>{STYLE}</style></head>"
                    f"<body><h1>laundrylab reports</h1><p>Rebuilt from the committed files by <code>make report</code>.</p>{body}"
                    "</body></html>")  # fmt: skip
    return path


def main(argv: list[str] | None = None) -> int:
    """``python -m evaluation.report [REPORTS_DIR]`` (default ``reports``)."""
    argv = sys.argv[1:] if argv is None else argv
    if {"-h", "--help"} & set(argv):
        print(__doc__)
        return 0
    root = Path(argv[0] if argv else "reports")
    if not root.is_dir():
        print(f"{root} is not a folder of reports", file=sys.stderr)
        return 2
    summaries = {}
    for folder in sorted(p.parent for p in root.glob(f"*/{RUN}")):
        summaries[folder.name] = rebuild(folder)
        print(f"rebuilt {folder}/index.html")
    print(f"index: {write_index(root, summaries)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
