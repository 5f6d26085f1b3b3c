"""The shared evaluation layer: typed task configs, resumable trials with provenance, tables,
and rebuilding the committed reports."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest
from conftest import ROOT, compose_evaluate

from evaluation.config import ConfigError
from evaluation.harness import MANIFEST, TRIALS, TrialLog, config_hash
from evaluation.tables import Table


def _square(args):
    spec, k = args
    return {"spec": spec, "value": spec * k}


@pytest.mark.parametrize("task", ["hang", "unfold", "iron"])
def test_every_task_config_composes_and_passes_its_checks(task, tmp_path):
    import importlib

    cfg = compose_evaluate(task, tmp_path)
    assert cfg.task == task and cfg.resume == "same"
    importlib.import_module(f"evaluation.{task}.config").check(cfg)


@pytest.mark.parametrize(
    "overrides, key",
    [
        (["task=unfold", "unfold.workers=two"], "unfold.workers"),
        (["task=iron", "iron.max_iterations=many"], "iron.max_iterations"),
        (["task=unfold", "unfold.scene.max_edg=0.04"], "unfold.scene.max_edg"),
        (["task=iron", "+iron.scene.max_edg=0.04"], "iron.scene.max_edg"),
        (["task=unfold", "unfold.trials_7_3=-5"], "unfold.trials_7_3"),
        (["task=iron", "iron.scene.image_size=[1,2,3]"], "iron.scene.image_size"),
        (["task=iron", "iron.controller.target_force=20"], "iron.controller.target_force"),
        (["task=unfold", "resume=sometimes"], "resume"),
        (["release.episodes=-1"], "release.episodes"),
    ],
)
def test_bad_evaluate_settings_fail_before_any_trial_naming_the_key(overrides, key, tmp_path):
    out = tmp_path / "r"
    r = subprocess.run([sys.executable, "evaluate.py", *overrides, f"out={out}"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and key in r.stderr, r.stderr[-1500:]
    assert not (out / TRIALS).exists()


def test_trial_log_resumes_and_refuses_rows_of_another_config_or_revision(tmp_path, monkeypatch):
    key = lambda row: str(row["spec"])  # noqa: E731
    log = TrialLog(tmp_path, key, {"k": 2})
    done = log.run([1, 2, 3], str, _square, lambda s: (s, 2), workers=2)
    assert sorted(r["value"] for r in done.values()) == [2, 4, 6]
    manifest = json.loads((tmp_path / MANIFEST).read_text())
    (run,) = manifest["runs"]
    assert run["rows"] == 3 and run["config_hash"] == config_hash({"k": 2}) and run["revision"] == log.revision
    lines = (tmp_path / TRIALS).read_text().splitlines()
    assert all(json.loads(x)["provenance"] == {"revision": log.revision, "row_config": config_hash({"k": 2})} for x in lines)
    # the same config and revision: resumed, only the missing trial runs
    again = TrialLog(tmp_path, key, {"k": 2})
    again.run([1, 2, 3, 4], str, _square, lambda s: (s, 2), workers=1)
    assert (tmp_path / TRIALS).read_text().splitlines()[:3] == lines and len(again.done) == 4
    # another row config: refused whatever resume says, even with nothing left to run (no relabelling)
    for resume in ("same", "any", "rerun"):
        with pytest.raises(ConfigError, match="row config"):
            TrialLog(tmp_path, key, {"k": 3}, resume=resume).run([1, 2], str, _square, lambda s: (s, 3), workers=1)
    # another revision: refused with resume=same, also with nothing left to run
    monkeypatch.setattr("evaluation.harness.revision", lambda: "0123abcd")
    for specs in ([1, 2], [5]):
        with pytest.raises(ConfigError, match="revision 0123abcd"):
            TrialLog(tmp_path, key, {"k": 2}).run(specs, str, _square, lambda s: (s, 2), workers=1)
    assert len((tmp_path / TRIALS).read_text().splitlines()) == 4
    # rows without a manifest are refused too
    (tmp_path / MANIFEST).rename(tmp_path / "m.json")
    for row in (json.loads(x) for x in (tmp_path / TRIALS).read_text().splitlines()):
        row.pop("provenance")
    (tmp_path / TRIALS).write_text("".join(json.dumps({k: v for k, v in json.loads(x).items() if k != "provenance"}) + "\n"
                                           for x in (tmp_path / TRIALS).read_text().splitlines()))  # fmt: skip
    with pytest.raises(ConfigError, match="no manifest.json"):
        TrialLog(tmp_path, key, {"k": 2}).run([6], str, _square, lambda s: (s, 2), workers=1)


def test_resume_any_joins_other_revisions_only_after_a_spot_rerun_gives_the_same_rows(tmp_path, monkeypatch):
    key = lambda row: str(row["spec"])  # noqa: E731
    monkeypatch.setattr("evaluation.harness.revision", lambda: "aaaa")
    TrialLog(tmp_path, key, {"k": 2}).run([1, 2, 3], str, _square, lambda s: (s, 2), workers=1)
    monkeypatch.setattr("evaluation.harness.revision", lambda: "bbbb")
    # the code changed what a row holds (simulated: another factor): the spot rerun differs, joining is refused
    with pytest.raises(ConfigError, match=r"revision aaaa do not rerun identical under bbbb \(1: value: committed 2, rerun 5"):
        TrialLog(tmp_path, key, {"k": 2}, resume="any").run([1, 2, 3, 4], str, _square, lambda s: (s, 5), workers=1)
    assert len((tmp_path / TRIALS).read_text().splitlines()) == 3  # nothing added
    # the verdict is kept: the same two revisions are refused again without a rerun
    with pytest.raises(ConfigError, match="do not rerun identical"):
        TrialLog(tmp_path, key, {"k": 2}, resume="any").run([1, 2, 3, 4], str, _square, lambda s: (s, 2), workers=1)
    # under a revision whose rows rerun the same, they are joined, and the verdict recorded
    monkeypatch.setattr("evaluation.harness.revision", lambda: "bbbc")
    log = TrialLog(tmp_path, key, {"k": 2}, resume="any", spot=2)
    log.run([1, 2, 3, 4], str, _square, lambda s: (s, 2), workers=1)
    m = json.loads((tmp_path / MANIFEST).read_text())
    v = m["spot_reruns"][-1]
    assert (v["revision"], v["rerun_at"], v["keys"], v["identical"], v["differences"]) == ("aaaa", "bbbc", ["1", "2"], True, [])
    s = log.summary([1, 2, 3, 4], str)
    assert s["revisions"] == {"aaaa": 3, "bbbc": 1} and s["reported"] == 4 and s["in_file"] == 4
    # resume=rerun runs the rows of other revisions again: the new rows supersede the old
    monkeypatch.setattr("evaluation.harness.revision", lambda: "cccc")
    log = TrialLog(tmp_path, key, {"k": 2}, resume="rerun")
    done = log.run([1, 2, 3, 4], str, _square, lambda s: (s, 2), workers=1)
    assert {k: r["provenance"]["revision"] for k, r in done.items()} == {"1": "cccc", "2": "cccc", "3": "cccc", "4": "cccc"}
    assert log.summary([1, 2, 3, 4], str)["revisions"] == {"cccc": 4}
    assert len((tmp_path / TRIALS).read_text().splitlines()) == 8 and len(TrialLog(tmp_path, key, {"k": 2}).done) == 4


def test_a_last_line_cut_by_a_kill_is_set_aside_and_the_counts_come_from_valid_rows(tmp_path):
    from evaluation.harness import provenance, write_run

    key = lambda row: str(row["spec"])  # noqa: E731
    TrialLog(tmp_path, key, {"k": 2}).run([1, 2], str, _square, lambda s: (s, 2), workers=1)
    with (tmp_path / TRIALS).open("a") as fh:
        fh.write('{"spec": 3, "val')  # a kill during the write of row 3
    log = TrialLog(tmp_path, key, {"k": 2})
    assert len(log.done) == 2 and log.partial
    log.run([1, 2, 3], str, _square, lambda s: (s, 2), workers=1)
    lines = (tmp_path / TRIALS).read_text().splitlines()
    assert [json.loads(x)["spec"] for x in lines] == [1, 2, 3]  # row 3 on a line of its own, readable
    assert (tmp_path / f"{TRIALS}.partial-1").read_text() == '{"spec": 3, "val'
    m = json.loads((tmp_path / MANIFEST).read_text())
    assert m["set_aside"][0]["file"] == f"{TRIALS}.partial-1" and m["set_aside"][0]["bytes"] == 16
    run = write_run(tmp_path, "unfold", {"task": "unfold"}, rows=log.summary([1, 2, 3], str))
    assert run["trials"]["rows"] == 3 and run["rows"]["reported"] == 3 and run["rows"]["set_aside"]
    assert provenance(tmp_path)["rows"] == 3


@pytest.mark.parametrize("line, what", [("null", "got NoneType"), ("[1, 2]", "got list"), ('{"value": 4}', "no field 'spec'"),
                                        ('{"spec": 1, "value": 2', "not a JSON line")])  # fmt: skip
def test_a_malformed_trial_line_is_an_error_naming_the_file_and_line(tmp_path, line, what):
    from evaluation.harness import load_rows

    (tmp_path / TRIALS).write_text('{"spec": 1, "value": 2}\n' + line + '\n{"spec": 2, "value": 4}\n')
    key = lambda row: str(row["spec"])  # noqa: E731
    with pytest.raises(ValueError, match=rf"{TRIALS}:2: .*{what}"):
        load_rows(tmp_path / TRIALS, key)
    with pytest.raises(ValueError, match=rf"{TRIALS}:2: "):
        TrialLog(tmp_path, key, {"k": 2})


def test_a_folder_of_another_task_is_refused(tmp_path):
    from evaluation.harness import write_run

    write_run(tmp_path, "iron", {"task": "iron"})
    with pytest.raises(ConfigError, match="holds a 'iron' report"):
        write_run(tmp_path, "fold", {"task": "fold"})


def test_the_run_time_sums_every_invocation_and_the_page_opens_with_the_summary(tmp_path):
    from evaluation.harness import write_run
    from evaluation.report import publish, run_time

    key = lambda row: str(row["spec"])  # noqa: E731
    TrialLog(tmp_path, key, {"k": 2}).run([1, 2], str, _square, lambda s: (s, 2), workers=1)
    TrialLog(tmp_path, key, {"k": 2}).run([1, 2, 3], str, _square, lambda s: (s, 2), workers=1)  # resumed: one more row
    runs = json.loads((tmp_path / MANIFEST).read_text())["runs"]
    assert [r["rows"] for r in runs] == [2, 1] and all(r["seconds"] > 0 for r in runs)
    run = write_run(tmp_path, "unfold", {"task": "unfold", "name": "x"}, seconds=0.5)
    assert run["trials"]["invocations"] == 2 and run["trials"]["rows"] == 3
    assert run["trials"]["seconds"] == pytest.approx(sum(r["seconds"] for r in runs), abs=0.11)
    assert "3 rows" in run_time(run) and "over 2 invocation(s)" in run_time(run)
    items = [{"what": "m1", "thesis": "70%", "ours": "71%", "verdict": "reproduced"},
             {"what": "m2", "thesis": "5 of 5", "ours": "1 of 5", "verdict": "not reproduced"}]
    metrics = {"label": "L", "summary": {"headline": items}}
    page = publish(tmp_path, metrics, run, [("Setup", "<p>s</p>"), ("Tables", "<p>t</p>")]).read_text()
    assert page.index("<h2>Summary</h2>") < page.index("<h2>Setup</h2>")
    assert "&#10003; reproduced" in page and "&#10007; not reproduced" in page


def test_table_renders_markdown_and_html_and_checks_its_rows():
    t = Table(["stage", "skirt", "all"], title="T <1>")
    t.add(["segmentation", 100.0, 93.3])
    t.add(["segmentation, thesis", 80, None], emphasis=True)
    md = t.markdown()
    assert "| segmentation | 100 | 93.3 |" in md and "| *segmentation, thesis* | 80 |  |" in md
    h = t.html()
    assert "<h3>T &lt;1&gt;</h3>" in h and "<tr class='thesis'><td>segmentation, thesis</td><td>80</td><td></td></tr>" in h
    with pytest.raises(ValueError, match="needs 3 cells, got 2"):
        t.add(["x", 1])


def test_make_report_rebuilds_the_committed_reports_without_running_a_trial(tmp_path):
    from evaluation.report import main

    for name in ("unfold", "iron"):
        shutil.copytree(ROOT / "reports" / name, tmp_path / name, ignore=shutil.ignore_patterns("*.png", "index.html", "tables.md"))
    before = {p.name: p.read_bytes() for p in (tmp_path / "unfold").iterdir() if p.name in (TRIALS, MANIFEST, "run.json")}
    assert main([str(tmp_path)]) == 0
    assert {p.name: p.read_bytes() for p in (tmp_path / "unfold").iterdir() if p.name in before} == before  # no trial ran
    for name in ("unfold", "iron"):
        assert (tmp_path / name / "index.html").exists()
        committed = (ROOT / "reports" / name / "tables.md").read_text()
        assert (tmp_path / name / "tables.md").read_text() == committed
        m = json.loads((tmp_path / name / "metrics.json").read_text())
        assert m["revision"] and m["config"]["task"] in ("unfold", "iron") and m["summary"]
    summary = json.loads((tmp_path / "unfold" / "metrics.json").read_text())["summary"]["table_7_4"]
    for method in ("thesis", "ours"):
        assert {"pick_place_pct", "unfolded_pct", "coverage_gain_first_action"} <= set(summary[method])
    summary = json.loads((tmp_path / "iron" / "metrics.json").read_text())["summary"]
    assert summary["table_7_5"]["calibrated thresholds"]["wild_voxel"] > 0
    for band, row in summary["table_7_6"].items():
        assert {"path_found_first_scan_pct", "flattened_within_2_pct"} <= set(row)
        assert (tmp_path / "iron" / f"figure_7_10_{band}.png").read_bytes()[:4] == b"\x89PNG"
    index = (tmp_path / "index.html").read_text()
    assert "iron/index.html" in index and "table 7.4 pick_place" in index


@pytest.mark.slow
@pytest.mark.parametrize("report, key", [("unfold", "skirt/0/colour/ours/0"), ("iron", "perception/6/2/0")])
def test_a_committed_trial_reruns_to_its_row(report, key):
    """Slow (10-15 s each) and machine-bound: rows are deterministic per machine, and a last-bit
    difference in the settled cloth grows along a trial (docs/unfold.md, "Reproducing a row")."""
    from evaluation.diagnostics.rerun import differences, rerun, without_timing

    old, new = rerun(ROOT / "reports" / report, key)
    diff, extra = differences(without_timing(old), without_timing(new))
    assert diff == [] and set(extra) <= {"observations"}


def test_the_code_revision_ignores_documentation_commits(tmp_path, monkeypatch):
    import subprocess

    from evaluation import harness

    def git(*a):
        return subprocess.run(["git", *a], cwd=tmp_path, check=True, capture_output=True, text=True).stdout.strip()

    git("init", "-q")
    git("config", "user.email", "t@example.org")
    git("config", "user.name", "t")
    (tmp_path / "docs").mkdir()
    (tmp_path / "code.py").write_text("x = 1\n")
    (tmp_path / "docs" / "a.md").write_text("a\n")
    git("add", "-A")
    git("commit", "-qm", "code")
    first = git("rev-parse", "HEAD")[:12]
    monkeypatch.setattr(harness, "ROOT", tmp_path)
    assert harness.revision() == first
    (tmp_path / "docs" / "a.md").write_text("b\n")
    (tmp_path / "README.md").write_text("readme\n")
    assert harness.revision() == first  # uncommitted documentation: not dirty
    git("add", "-A")
    git("commit", "-qm", "docs")
    assert harness.revision() == first  # a documentation commit keeps the code revision
    (tmp_path / "code.py").write_text("x = 2\n")
    assert harness.revision().startswith(first + "+dirty.")
    git("commit", "-qam", "code 2")
    assert harness.revision() == git("rev-parse", "HEAD")[:12] != first
