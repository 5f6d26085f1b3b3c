"""Which code made a file: package version and git revision."""

from __future__ import annotations

import subprocess
from pathlib import Path


def generator_string() -> str:
    """Package version and git revision of the code that wrote a file."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        ver = version("laundrylab")
    except PackageNotFoundError:
        ver = "0+unknown"
    root = Path(__file__).resolve().parent.parent
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "--short=12", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=root, capture_output=True, text=True, timeout=10
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        rev, dirty = "", ""
    return f"laundrylab {ver} git {rev or 'unknown'}{'+dirty' if dirty else ''}"
