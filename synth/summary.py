"""`python -m synth.summary FILE.h5 [out=JSON]`: validate a dataset (`datasets.schema.validate`:
layout and content) and print (and save) its summary; a file that fails validation prints its
problems and exits with status 1."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from datasets.schema import open_checked, validate


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if {"-h", "--help"} & set(args):
        print(__doc__)
        return 0
    if not args or not args[0].endswith(".h5") or any(not a.startswith("out=") for a in args[1:]):
        print("usage: python -m synth.summary FILE.h5 [out=JSON]", file=sys.stderr)
        return 2
    try:
        with open_checked(args[0], kind=None) as f:
            problems = validate(f, args[0])
            summary = json.loads(f.attrs.get("summary", "{}"))
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    if problems:
        print("error: validation failed:\n  " + "\n  ".join(problems), file=sys.stderr)
        return 1
    text = json.dumps(summary, indent=1, sort_keys=True)
    print(text)
    for a in args[1:]:
        out = Path(a.removeprefix("out="))
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
