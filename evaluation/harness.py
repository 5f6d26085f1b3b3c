"""Resumable trial runs with provenance, shared by the replay harnesses.

A report folder holds ``trials.jsonl`` (one JSON line per finished trial, appended and flushed
as each ends, so a killed run continues where it stopped and ends with the same rows) and
``manifest.json``: one entry per run that added rows, with its code revision, its environment
(library versions, CPU: simulated rows are deterministic per machine and library build), the hash of the
*row config* (the settings that decide a row's content: the replay world's and controller's,
not the trial counts or worker count) and how many rows it added, in file order. Resuming
refuses to add rows beside rows of another row config or revision unless ``resume=any`` (then
the manifest still says which rows came from where); a run with nothing left to run only
reports the rows there. Every trial runs in a fresh spawned process.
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


def load_rows(path: Path, key: Callable[[dict], str]) -> dict[str, dict]:
    """The rows already in ``path`` by ``key(row)``; a last line cut by a kill is skipped."""
    done: dict[str, dict] = {}
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            done[key(row)] = row
    return done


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
    ``row_config`` is what decides a row's content; ``resume`` is ``same`` or ``any``."""

    def __init__(self, out: Path, key: Callable[[dict], str], row_config: dict, resume: str = "same"):
        self.out, self.key, self.resume = Path(out), key, resume
        self.path, self.manifest_path = self.out / TRIALS, self.out / MANIFEST
        self.row_config, self.hash, self.revision = row_config, config_hash(row_config), revision()
        self.done = load_rows(self.path, key)
        self.manifest = read_json(self.manifest_path) or {"runs": []}
        self._run: dict | None = None
        self._t0 = time.perf_counter()

    def check(self) -> None:
        """Raise `ConfigError` if rows here came from another row config or code revision
        (unless ``resume=any``): new rows may not be added beside them."""
        if not self.done or self.resume == "any":
            return
        runs = self.manifest["runs"]
        if not runs:
            raise ConfigError(f"{self.path} holds {len(self.done)} rows but no {MANIFEST} says which code and config made them; "
                              "pass resume=any to keep them, or use another out=")  # fmt: skip
        other = [r for r in runs if r.get("rows") and (r["config_hash"] != self.hash or r["revision"] != self.revision)]
        if other:
            r = other[0]
            raise ConfigError(f"{self.path}: {r['rows']} rows were made by revision {r['revision']} with row config {r['config_hash']}, "
                              f"this run is revision {self.revision} with row config {self.hash}; pass resume=any to keep them "
                              "(the manifest records both), or use another out=")  # fmt: skip

    def run(self, specs: list, spec_key: Callable, fn: Callable, args: Callable, workers: int,
            preload: list[str] | None = None) -> dict[str, dict]:  # fmt: skip
        """Run the trials of ``specs`` without a row (``args(spec)`` is what ``fn`` gets, in a
        fresh process each: `pool_map`), appending each row as it ends; returns every row by key."""
        self._t0 = time.perf_counter()
        todo = [s for s in specs if spec_key(s) not in self.done]
        log.info("%s: %d trials to run, %d already done", self.out, len(todo), len(specs) - len(todo))
        if not todo:
            return self.done
        self.check()
        self.out.mkdir(parents=True, exist_ok=True)
        with self.path.open("a") as fh, Progress(len(todo), str(self.out)) as bar:
            for row in pool_map(fn, [args(s) for s in todo], workers, preload):
                fh.write(json.dumps(row) + "\n")
                fh.flush()
                self.done[self.key(row)] = row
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

    def rows(self, specs: list, spec_key: Callable) -> list[dict]:
        """The rows of ``specs`` that exist, in the order of ``specs``."""
        return [self.done[spec_key(s)] for s in specs if spec_key(s) in self.done]


def write_run(out: Path, task: str, config: dict, seconds: float | None = None) -> dict:
    """``out/run.json``: the task, the command, the resolved config, the revision and the
    generator; what `make report` rebuilds a report from."""
    from datasets.provenance import generator_string

    run = {"task": task, "command": command_line(), "config": config, "revision": revision(), "generator": generator_string(),
           "environment": environment(), "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}  # fmt: skip
    if seconds is not None:
        run["seconds"] = round(seconds, 1)
    runs = [r for r in (read_json(out / MANIFEST) or {}).get("runs", []) if r.get("rows")]
    if runs:  # the trials' time over every invocation that added rows (a resumed run has several)
        run["trials"] = {"invocations": len(runs), "rows": sum(r["rows"] for r in runs),
                         "seconds": round(sum(r.get("seconds", 0.0) for r in runs), 1),
                         "invocations_without_seconds": sum("seconds" not in r for r in runs)}  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / RUN, run)
    return run
