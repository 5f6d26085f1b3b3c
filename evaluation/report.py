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

from evaluation.harness import RUN, read_json, write_json_atomic

STYLE = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222;line-height:1.4}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em}th,td{border:1px solid #bbb;padding:.25em .55em;text-align:right}
th{background:#eee}td:first-child,th:first-child{text-align:left}tr.thesis td{font-style:italic;color:#555;background:#fafafa}
h1{font-size:1.5em}h2{font-size:1.2em;margin-top:1.6em;border-bottom:1px solid #ddd}img{max-width:100%}
pre{background:#f6f6f6;padding:.6em;overflow-x:auto;font-size:.85em}.label{font-weight:bold}"""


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


def publish(out: Path, metrics: dict, run: dict, sections: list[tuple[str, str]], tables: list | None = None) -> Path:
    """Write a report: ``tables.md`` (from `evaluation.tables.Table` objects, when given),
    ``metrics.json`` (`write_metrics`) and ``index.html`` titled by the run's task and name."""
    if tables is not None:
        (out / "tables.md").write_text("\n".join(t.markdown() for t in tables))
    write_metrics(out, metrics, run)
    cfg = run.get("config", {})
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


def setup_section(run: dict) -> tuple[str, str]:
    """The run's command, revision and resolved config, as written in ``run.json``."""
    cfg = json.dumps(run.get("config", {}), indent=1, sort_keys=True)
    return ("Setup", f"<p>Command: <code>{html.escape(run.get('command', ''))}</code><br>revision {html.escape(str(run.get('revision')))}"
                     f"</p><details><summary>resolved config</summary><pre>{html.escape(cfg)}</pre></details>")  # fmt: skip


TASK_MODULES = {"hang": "evaluation.hang.report", "unfold": "evaluation.unfold.report", "iron": "evaluation.iron.report",
                "fold": "evaluation.fold.report", "fold_control": "evaluation.fold_control.report"}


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
        for item in s.get("headline", []):
            rows.append(f"<tr><td><a href='{html.escape(name)}/index.html'>{html.escape(name)}</a></td><td>{html.escape(item['what'])}</td>"
                        f"<td>{html.escape(str(item.get('thesis', '')))}</td><td>{html.escape(str(item['ours']))}</td>"
                        f"<td>{html.escape(item.get('verdict', ''))}</td></tr>")  # fmt: skip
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
