"""`python -m synth.summary FILE.h5 [out=JSON]`: print (and save) the summary of a dataset."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from datasets.schema import open_checked


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if not args or not args[0].endswith(".h5") or any(not a.startswith("out=") for a in args[1:]):
        print("usage: python -m synth.summary FILE.h5 [out=JSON]", file=sys.stderr)
        return 2
    with open_checked(args[0], kind=None) as f:
        summary = json.loads(f.attrs.get("summary", "{}"))
    text = json.dumps(summary, indent=1, sort_keys=True)
    print(text)
    for a in args[1:]:
        out = Path(a.removeprefix("out="))
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
