"""Resumable trial runs with provenance, shared by the replay harnesses.

A report folder holds ``trials.jsonl`` (one JSON line per finished trial, appended and flushed
as each ends, so a killed run continues where it stopped and ends with the same rows) and
``manifest.json``: one entry per run that added rows, with its code revision, its environment
(library versions, CPU: simulated rows are deterministic per machine and library build), the hash of the
*row config* (the settings that decide a row's content: the replay world's and controller's,
not the trial counts or worker count) and how many rows it added, in file order.

Every row carries its ``provenance`` (the code revision and row config that made it; rows
written before rows carried it are attributed from the manifest, in file order). A folder holds
rows of one row config: a run with another is refused whatever ``resume`` says (use another
``out=``), even when it has nothing left to run, so a report never relabels rows it did not
make. Rows of another code revision are refused with ``resume=same``; ``resume=any`` joins them
only after a *spot rerun* (`spot_rerun`: the first row of each such revision in the run's
order, run again under this revision) gives the same row, wall-clock fields aside; a differing
spot rerun is an error naming the field. ``resume=rerun`` runs those rows again under this
revision instead (the new row supersedes the old one: the last row of a key wins). The
verdicts are kept in the manifest's ``spot_reruns`` and shown on the report.

A last line without its newline (a kill during a write) is set aside as
``trials.jsonl.partial-<k>`` before a run appends (`TrialLog.set_aside_partial`) and reported;
any other line that is not a JSON object with the trial's fields is an error naming the file
and the line. Every trial runs in a fresh spawned process.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from evaluation.config import ConfigError

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parent.parent
TRIALS, MANIFEST, RUN = "trials.jsonl", "manifest.json", "run.json"
RESUME = ("same", "any", "rerun")


#: What a row, a policy or a report's numbers cannot depend on: a commit touching only these
#: keeps the code revision (so a documentation commit does not orphan resumable rows).
NOT_CODE = ("reports", "docs", "tests", "*.md", "LICENSE", "CITATION.cff")


def revision() -> str:
    """The code's git revision: the last commit that changed anything outside `NOT_CODE`;
    ``+dirty.<hash>`` when such files differ from it (the hash of that diff, so two different
    dirty trees never compare equal)."""
    spec = [".", *(f":(exclude){p}" for p in NOT_CODE)]
    try:
        rev = subprocess.run(["git", "log", "-1", "--format=%H", "--", *spec], cwd=ROOT, capture_output=True, text=True, timeout=10).stdout
        diff = subprocess.run(["git", "diff", "HEAD", "--", *spec], cwd=ROOT, capture_output=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    rev = rev.strip()[:12] or "unknown"
    return f"{rev}+dirty.{hashlib.sha256(diff).hexdigest()[:8]}" if diff else rev


def environment() -> dict:
    """What besides the code and config can change a simulated row's last bits (and then, as a
    cloth's motion amplifies them, its values): the Python and library versions, the machine."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    env = {"python": platform.python_version(), "machine": platform.machine()}
    for dist in ("numpy", "scipy", "pybullet", "opencv-python-headless", "scikit-image", "torch"):
        try:
            env[dist] = version(dist)
        except PackageNotFoundError:
            env[dist] = None
    try:
        cpu = [ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines() if ln.startswith("model name")]
        env["cpu"] = cpu[0] if cpu else platform.processor()
    except OSError:
        env["cpu"] = platform.processor()
    return env


def config_hash(config: dict) -> str:
    """sha256 (16 hex digits) of a JSON-able config, key order ignored."""
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:16]


def command_line() -> str:
    return " ".join(["python", Path(sys.argv[0]).name, *sys.argv[1:]]) if sys.argv and sys.argv[0] else ""


#: Fields that differ on every run of the same trial (wall-clock) or that say where a row came
#: from: left out when two runs of a trial are compared.
TIMING = frozenset({"seconds", "perception_s", "ironing_s", "wall_s", "provenance"})


def without_timing(x):
    """``x`` (a row, or part of one) without the `TIMING` fields, at every depth."""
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


def read_lines(path: Path) -> tuple[list[tuple[int, dict]], str]:
    """The rows of a ``trials.jsonl`` as (line number, row), and the partial last line (``""``
    when the file ends with a newline). A complete line that is not a JSON object is a
    ValueError naming the file and the line."""
    if not path.exists():
        return [], ""
    text = path.read_text()
    cut = text.rfind("\n")
    body, partial = text[: max(cut, 0)], text[cut + 1 :]
    rows = []
    for i, line in enumerate(body.split("\n") if body else [], start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as e:
            raise ValueError(f"{path}:{i}: not a JSON line ({e.msg} at column {e.colno}): a corrupt trial log; "
                             "move the line out of the file to rerun its trial") from None  # fmt: skip
        if not isinstance(row, dict):
            raise ValueError(f"{path}:{i}: expected a JSON object (one trial's row), got {type(row).__name__} {line[:60]!r}")
        rows.append((i, row))
    return rows, partial


def keyed(path: Path, lines: list[tuple[int, dict]], key: Callable[[dict], str]) -> dict[str, dict]:
    """``{key(row): row}``, the last row of a key winning; a row ``key`` cannot read (a field
    missing or of the wrong type) is a ValueError naming the file and the line."""
    done: dict[str, dict] = {}
    for i, row in lines:
        try:
            done[key(row)] = row
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            what = f"no field {e}" if isinstance(e, KeyError) else str(e)
            raise ValueError(f"{path}:{i}: not a row of this report's trials ({what}); fields present: {sorted(row)[:12]}") from None
    return done


def load_rows(path: Path, key: Callable[[dict], str]) -> dict[str, dict]:
    """The rows in ``path`` by ``key(row)`` (the last row of a key wins); a last line cut by a
    kill is left out (`read_lines`); a malformed line is a ValueError naming the line."""
    lines, _ = read_lines(path)
    return keyed(path, lines, key)


def attribute(lines: list[tuple[int, dict]], manifest: dict) -> list[dict]:
    """Each row's provenance ``{"revision", "row_config"}``: its own, or (rows written before
    rows carried it) that of the manifest run which added it, counting rows in file order
    (``"attributed": true``; ``revision`` ``unknown`` past the manifest's count)."""
    runs = [r for r in manifest.get("runs", []) if r.get("rows")]
    bounds, total = [], 0
    for r in runs:
        total += r["rows"]
        bounds.append((total, r))
    out = []
    for n, (_, row) in enumerate(lines):
        if isinstance(row.get("provenance"), dict):
            out.append(row["provenance"])
            continue
        run = next((r for b, r in bounds if n < b), None)
        out.append({"revision": run["revision"] if run else "unknown", "row_config": run["config_hash"] if run else "unknown",
                    "attributed": True})  # fmt: skip
    return out


def machines(manifest: dict, rev: str) -> dict:
    """A spot rerun's machine beside the one(s) that made revision ``rev``'s rows (from the
    manifest's runs): ``environment`` (this process's), ``rows_environment`` and
    ``same_environment``. A cloth's motion amplifies last-bit differences of another CPU or
    library build, so a rerun on another machine can differ with the code unchanged."""
    here = environment()
    theirs = [r["environment"] for r in manifest.get("runs", []) if r.get("revision") == rev and r.get("environment")]
    return {"environment": here, "rows_environment": theirs[0] if theirs else None,
            "same_environment": bool(theirs) and all(e == here for e in theirs)}  # fmt: skip


def provenance(folder: Path) -> dict:
    """What made the rows of report ``folder``: rows per code revision and per row config (the
    last row of each line's position counted; see `attribute`), the manifest's row count
    against the file's, the spot reruns and the partial lines set aside."""
    lines, partial = read_lines(folder / TRIALS)
    manifest = read_json(folder / MANIFEST) or {}
    prov = attribute(lines, manifest)
    revs: dict[str, int] = {}
    cfgs: dict[str, int] = {}
    for p in prov:
        revs[p["revision"]] = revs.get(p["revision"], 0) + 1
        cfgs[p["row_config"]] = cfgs.get(p["row_config"], 0) + 1
    counted = sum(r.get("rows", 0) for r in manifest.get("runs", []))
    return {"rows": len(lines), "manifest_rows": counted, "revisions": revs, "row_configs": cfgs,
            "attributed": sum(bool(p.get("attributed")) for p in prov), "spot_reruns": manifest.get("spot_reruns", []),
            "set_aside": manifest.get("set_aside", []), "partial_last_line": bool(partial)}  # fmt: skip


def read_json(path: Path) -> dict:
    return json.loads(path.read_text()) if path.exists() else {}


def write_json_atomic(path: Path, obj) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, path)


def discard_unused(out: Path, keep: tuple[str, ...] = (".hydra",)) -> bool:
    """After a failed run: remove ``out`` when nothing in it outside ``keep`` (Hydra's composed
    config) is a non-empty file (an empty ``trials.jsonl`` or TensorBoard folder is what a run
    that failed before its first result leaves), so a failure leaves no half-made output behind;
    an output with any result in it stays. Returns whether ``out`` was removed."""
    import shutil

    out = Path(out)
    if not out.is_dir():
        return False
    for p in out.rglob("*"):
        if p.relative_to(out).parts[0] not in keep and (p.is_symlink() or (p.is_file() and p.stat().st_size > 0)):
            return False
    shutil.rmtree(out)
    return True


def pool_map(fn: Callable, items: list, workers: int, preload: list[str] | None = None) -> Iterator:
    """``fn`` over ``items`` in fresh processes, one item per process: PyBullet's
    self-collision leaks state between connections of one process (the same unfolding trial
    run twice in one process differed in the 4th digit of its coverage), so every trial gets a
    new process; results come back in completion order. Spawned, or with ``preload`` (module
    names) forked from a forkserver that imported them once (a fresh process too, without
    the seconds of imports per trial; no PyBullet connection exists before the fork)."""
    from multiprocessing import get_context

    ctx = get_context("forkserver" if preload else "spawn")
    if preload:
        ctx.set_forkserver_preload(list(preload))
    with ctx.Pool(max(1, workers), maxtasksperchild=1) as pool:
        yield from pool.imap_unordered(fn, items)


class Progress:
    """k of N items with the time left: a tqdm bar on a terminal, else one log line per item
    (``trial KEY done (k/N, 3.2 min elapsed, ~10.5 min left)``), and every error logged."""

    def __init__(self, total: int, desc: str, unit: str = "trial"):
        self.total, self.k, self.t0 = total, 0, time.perf_counter()
        self.bar = None
        if sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=desc, unit=unit, dynamic_ncols=True)

    def done(self, what: str, error: str = "") -> None:
        self.k += 1
        if self.bar is not None:
            self.bar.update()
            if error:
                self.bar.write(f"{what}: {error}")
            return
        el = time.perf_counter() - self.t0
        left = el / self.k * (self.total - self.k)
        log.info("%s done (%d/%d, %.1f min elapsed, ~%.1f min left)%s", what, self.k, self.total, el / 60, left / 60,
                 f" {error}" if error else "")  # fmt: skip

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class TrialLog:
    """``out/trials.jsonl`` with its manifest. ``key(row)`` identifies a row's trial;
    ``row_config`` is what decides a row's content; ``resume`` is ``same``, ``any`` or
    ``rerun`` (the module's docstring); ``spot`` rows of each other revision are rerun before
    ``any`` joins them."""

    def __init__(self, out: Path, key: Callable[[dict], str], row_config: dict, resume: str = "same", spot: int = 1):
        if resume not in RESUME:
            raise ConfigError(f"resume: expected one of {RESUME}, got {resume!r}")
        self.out, self.key, self.resume, self.spot = Path(out), key, resume, int(spot)
        self.path, self.manifest_path = self.out / TRIALS, self.out / MANIFEST
        self.row_config, self.hash, self.revision = row_config, config_hash(row_config), revision()
        lines, self.partial = read_lines(self.path)
        self.done = keyed(self.path, lines, key)
        self.manifest = read_json(self.manifest_path) or {"runs": []}
        self.prov = {key(row): p for (_, row), p in zip(lines, attribute(lines, self.manifest))}
        self._run: dict | None = None
        self._t0 = time.perf_counter()

    def check(self) -> None:
        """Raise `ConfigError` if rows here came from another row config (always), or from
        another code revision with ``resume=same``: a report may not put rows of two
        experiments under one label."""
        if not self.done:
            return
        if not self.manifest["runs"] and any(p.get("attributed") for p in self.prov.values()):
            raise ConfigError(f"{self.path} holds {len(self.done)} rows but no {MANIFEST} says which code and config made them; "
                              "use another out=")  # fmt: skip
        other = [(k, p) for k, p in self.prov.items() if p["row_config"] != self.hash]
        if other:
            k, p = other[0]
            raise ConfigError(f"{self.path}: {len(other)} rows (e.g. {k}) were made with row config {p['row_config']}, this run's is "
                              f"{self.hash} (another replay world, controller, policy or limit): a folder holds one experiment, "
                              "use another out=")  # fmt: skip
        if self.resume == "same":
            old = sorted({p["revision"] for p in self.prov.values() if p["revision"] != self.revision})
            if old:
                n = sum(p["revision"] in old for p in self.prov.values())
                raise ConfigError(f"{self.path}: {n} rows were made by revision(s) {', '.join(old)}, this run is revision {self.revision}; "
                                  "pass resume=any to join them after a spot rerun shows them unchanged, resume=rerun to "
                                  "run them again, or use another out=")  # fmt: skip

    def stale(self, specs: list, spec_key: Callable) -> dict[str, list]:
        """The specs whose row exists but was made by another code revision, by revision, in
        the order of ``specs``."""
        out: dict[str, list] = {}
        for s in specs:
            p = self.prov.get(spec_key(s))
            if p is not None and p["revision"] != self.revision:
                out.setdefault(p["revision"], []).append(s)
        return out

    def set_aside_partial(self) -> Path | None:
        """Move a partial last line of ``trials.jsonl`` (a kill during its write) to
        ``trials.jsonl.partial-<k>`` and cut it from the file (atomically), so that the next row
        starts on a line of its own; recorded in the manifest's ``set_aside``. Returns the file
        it went to (None when there was none)."""
        if not self.partial:
            return None
        k = 1
        while (aside := self.out / f"{TRIALS}.partial-{k}").exists():
            k += 1
        aside.write_text(self.partial)
        text = self.path.read_text()
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(text[: len(text) - len(self.partial)])
        os.replace(tmp, self.path)
        log.warning("%s: its last line was cut by a kill during its write (%d bytes); set aside as %s, its trial runs again",
                    self.path, len(self.partial), aside.name)  # fmt: skip
        self.manifest.setdefault("set_aside", []).append({"file": aside.name, "bytes": len(self.partial),
                                                          "at": time.strftime("%Y-%m-%dT%H:%M:%S%z")})  # fmt: skip
        write_json_atomic(self.manifest_path, self.manifest)
        self.partial = ""
        return aside

    def spot_rerun(self, stale: dict[str, list], spec_key: Callable, fn: Callable, args: Callable, workers: int,
                   preload: list[str] | None) -> None:  # fmt: skip
        """For each other revision in ``stale``, rerun its first `spot` specs under this one
        (unless the manifest already holds that verdict) and record the verdict; raise
        `ConfigError` naming the field when a rerun row differs from its stored row."""
        verdicts = self.manifest.setdefault("spot_reruns", [])
        todo = []
        for rev, ss in stale.items():
            known = [v for v in verdicts if v["revision"] == rev and v["rerun_at"] == self.revision]
            if not known:
                todo += [(rev, s) for s in ss[: self.spot]]
        if todo:
            log.info("%s: spot rerun of %d rows of %d other revision(s) before joining them", self.out, len(todo), len(stale))
            got = {self.key(r): r for r in pool_map(fn, [args(s) for _, s in todo], workers, preload)}
            by_rev: dict[str, dict] = {}
            for rev, s in todo:
                k = spec_key(s)
                diff, _ = differences(without_timing(self.done[k]), without_timing(got[k]))
                v = by_rev.setdefault(rev, {"revision": rev, "rerun_at": self.revision, "keys": [], "identical": True, "differences": [],
                                            **machines(self.manifest, rev)})  # fmt: skip
                v["keys"].append(k)
                v["identical"] &= not diff
                v["differences"] += [f"{k}: {d}" for d in diff[:5]]
            verdicts += list(by_rev.values())
            write_json_atomic(self.manifest_path, self.manifest)
        bad = [v for v in verdicts if v["revision"] in stale and v["rerun_at"] == self.revision and not v["identical"]]
        if bad:
            v = bad[0]
            raise ConfigError(f"{self.path}: rows of revision {v['revision']} do not rerun identical under {self.revision} "
                              f"({'; '.join(v['differences'][:3])}): they cannot be joined; pass resume=rerun to run them "
                              "again, or use another out=")  # fmt: skip

    def run(self, specs: list, spec_key: Callable, fn: Callable, args: Callable, workers: int,
            preload: list[str] | None = None) -> dict[str, dict]:  # fmt: skip
        """Run the trials of ``specs`` without a row (``args(spec)`` is what ``fn`` gets, in a
        fresh process each: `pool_map`), appending each row (with its provenance) as it ends;
        returns every row by key. Checks first (`check`, also when nothing is left to run);
        rows of other revisions are spot-rerun (``resume=any``) or rerun (``resume=rerun``)."""
        self._t0 = time.perf_counter()
        self.check()
        stale = self.stale(specs, spec_key)
        if stale and self.resume == "any":
            self.spot_rerun(stale, spec_key, fn, args, workers, preload)
        redo = {spec_key(s) for ss in stale.values() for s in ss} if self.resume == "rerun" else set()
        todo = [s for s in specs if spec_key(s) not in self.done or spec_key(s) in redo]
        log.info("%s: %d trials to run, %d already done%s", self.out, len(todo), len(specs) - len(todo),
                 f" ({len(redo)} of other revisions run again)" if redo else "")  # fmt: skip
        if not todo:
            return self.done
        self.out.mkdir(parents=True, exist_ok=True)
        self.set_aside_partial()
        stamp = {"revision": self.revision, "row_config": self.hash}
        with self.path.open("a") as fh, Progress(len(todo), str(self.out)) as bar:
            for row in pool_map(fn, [args(s) for s in todo], workers, preload):
                row = {**row, "provenance": stamp}
                fh.write(json.dumps(row) + "\n")
                fh.flush()
                self.done[self.key(row)] = row
                self.prov[self.key(row)] = stamp
                self._count()
                bar.done(f"trial {self.key(row)}", row.get("error", ""))
        return self.done

    def _count(self) -> None:
        if self._run is None:
            self._run = {"revision": self.revision, "config_hash": self.hash, "config": self.row_config, "rows": 0,
                         "command": command_line(), "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                         "environment": environment()}  # fmt: skip
            self.manifest["runs"].append(self._run)
        self._run["rows"] += 1
        self._run["seconds"] = round(time.perf_counter() - self._t0, 1)  # this invocation's, up to its last row
        write_json_atomic(self.manifest_path, self.manifest)

    def summary(self, specs: list, spec_key: Callable) -> dict:
        """What made the rows of ``specs`` (the rows a report shows): how many, per code
        revision (``attributed``: how many of them from the manifest, not their own field), the
        row config, the rows in the file, the spot-rerun verdicts and the lines set aside."""
        prov = [self.prov[spec_key(s)] for s in specs if spec_key(s) in self.done]
        revs: dict[str, int] = {}
        for p in prov:
            revs[p["revision"]] = revs.get(p["revision"], 0) + 1
        return {"reported": len(prov), "revisions": revs, "attributed": sum(bool(p.get("attributed")) for p in prov),
                "row_config": self.hash, "in_file": len(self.done), "spot_reruns": self.manifest.get("spot_reruns", []),
                "set_aside": self.manifest.get("set_aside", [])}  # fmt: skip

    def rows(self, specs: list, spec_key: Callable) -> list[dict]:
        """The rows of ``specs`` that exist, in the order of ``specs``."""
        return [self.done[spec_key(s)] for s in specs if spec_key(s) in self.done]


def claim(out: Path, task: str) -> None:
    """Refuse (`ConfigError`) a report folder that holds another task's report: its files would
    be mixed with this one's."""
    old = read_json(Path(out) / RUN)
    if old and old.get("task") != task:
        raise ConfigError(f"{out} holds a {old.get('task')!r} report (its {RUN}); this is task {task!r}: use another out=")


def write_run(out: Path, task: str, config: dict, seconds: float | None = None, rows: dict | None = None) -> dict:
    """``out/run.json``: the task, the command, the resolved config, the revision and the
    generator; what `make report` rebuilds a report from. ``rows``: what made the rows the
    report shows (`TrialLog.summary`), and the trials' time over every invocation that added
    rows. A folder holding another task's report is refused (`ConfigError`)."""
    from datasets.provenance import generator_string

    claim(out, task)
    run = {"task": task, "command": command_line(), "config": config, "revision": revision(), "generator": generator_string(),
           "environment": environment(), "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}  # fmt: skip
    if seconds is not None:
        run["seconds"] = round(seconds, 1)
    runs = [r for r in (read_json(out / MANIFEST) or {}).get("runs", []) if r.get("rows")]
    if runs:  # the trials' time over every invocation that added rows (a resumed run has several)
        run["trials"] = {"invocations": len(runs), "rows": sum(r["rows"] for r in runs),
                         "seconds": round(sum(r.get("seconds", 0.0) for r in runs), 1),
                         "invocations_without_seconds": sum("seconds" not in r for r in runs)}  # fmt: skip
        if rows is not None:
            run["trials"]["rows"] = rows["in_file"]  # valid rows, one per trial: not the manifest's count
    if rows is not None:
        run["rows"] = rows
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / RUN, run)
    return run
