"""`python -m datasets.examples FILE.h5 OUT.npz [n=2]`: a few test-split depth images to try a
model on without the dataset.

Writes a compressed ``.npz`` with ``depth`` (n, 240, 320) float32 metric z-depth in metres from
the dataset's camera (no-return pixels hold the far clip, as in the file), ``fell`` (n,) uint8
(1: the cloth fell to the floor), ``com_trajectory`` (n, 51, 3) metres, world frame, ``row``
(n,) the rows in FILE, and ``source`` (the file's content fingerprint). The examples alternate
between the classes: the first hanged and the first fell example of the test split, then the
next of each.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from datasets.schema import open_checked
from datasets.splits import fingerprint, load_split


def write_examples(data: str | Path, out: str | Path, n: int = 2) -> Path:
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    data, out = Path(data), Path(out)
    if out.suffix != ".npz":
        raise ValueError(f"out must end with .npz, got {out}")
    test = load_split(data)["test"]
    with open_checked(data, kind="hanging") as f:
        fell = f["fell"][:].astype(np.uint8)  # the whole column: h5py wants increasing indices, a split's are not
        by_class = [test[fell[test] == 0].tolist(), test[fell[test] == 1].tolist()]
        rows = []
        for k in range(n):
            pool = by_class[k % 2] if by_class[k % 2] else by_class[1 - k % 2]
            if pool:
                rows.append(pool.pop(0))
        rows = sorted(rows, key=lambda r: (int(fell[r]), r))

        def take(name: str, dtype) -> np.ndarray:
            return np.stack([f[name][r] for r in rows]).astype(dtype)

        arrays = {"depth": take("depth", np.float32), "fell": fell[rows],
                  "com_trajectory": take("com_trajectory", np.float32), "row": np.asarray(rows, np.int64),
                  "source": np.asarray(fingerprint(f))}  # fmt: skip
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp.npz")
    try:
        np.savez_compressed(tmp, **arrays)
        tmp.replace(out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return out


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if {"-h", "--help"} & set(args):
        print(__doc__)
        return 0
    opts = [a for a in args if a.startswith("n=")]
    pos = [a for a in args if not a.startswith("n=")]
    if len(pos) != 2 or not pos[0].endswith(".h5") or not pos[1].endswith(".npz"):
        print("usage: python -m datasets.examples FILE.h5 OUT.npz [n=2]", file=sys.stderr)
        return 2
    try:
        n = int(opts[-1].removeprefix("n=")) if opts else 2
        print(write_examples(pos[0], pos[1], n))
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
