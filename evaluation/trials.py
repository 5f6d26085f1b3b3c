"""Resumable trial runs shared by the replay harnesses: one JSON line per finished trial in a
``trials.jsonl`` (a killed run continues where it stopped and ends with the same rows), each
trial in a fresh process."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from pathlib import Path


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


def pool_map(fn: Callable, items: list, workers: int) -> Iterator:
    """``fn`` over ``items`` in fresh spawned processes, one item per process: PyBullet's
    self-collision leaks state between connections of one process (measured here: the same
    unfolding trial run twice in one process differed in the 4th digit of its coverage), so
    every trial gets a new process; results come back in completion order."""
    from multiprocessing import get_context

    with get_context("spawn").Pool(max(1, workers), maxtasksperchild=1) as pool:
        yield from pool.imap_unordered(fn, items)
