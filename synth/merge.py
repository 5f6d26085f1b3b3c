"""`python -m synth.merge OUT.h5`: merge the committed shards of a (multirun) synthesis into
OUT.h5, validate it and print its summary. Refuses when a shard is missing. With no shards and
OUT.h5 already there, it validates OUT.h5 and prints its summary, or says why it is not one of
the project's datasets (exit status 1)."""

from __future__ import annotations

import sys

from synth.writer import merge


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if {"-h", "--help"} & set(args):
        print(__doc__)
        return 0
    if len(args) != 1 or not args[0].endswith(".h5"):
        print("usage: python -m synth.merge OUT.h5", file=sys.stderr)
        return 2
    try:
        merge(args[0])
    except (OSError, ValueError, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
