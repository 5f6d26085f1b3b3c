"""`python -m synth.preview FILE.h5 out=PNG [n=8] [seed=0]`: look at a hanging dataset.

Top: a grid of depth maps (gist_stern colour map, metres, clipped at 2 m as the network sees
them) with their label, as thesis figure 3.6. Bottom: the CoM trajectories of those examples
(height z against time, and the y-z side view), coloured by label, with t_floor.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from datasets.schema import open_checked


def preview(path: str | Path, out: str | Path, n: int = 8, seed: int = 0) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open_checked(path) as f:
        total = f["depth"].shape[0]
        rows = np.sort(np.random.default_rng(seed).choice(total, size=min(n, total), replace=False))
        depth = f["depth"][rows.tolist()]
        traj = f["com_trajectory"][rows.tolist()]
        fell = f["fell"][rows.tolist()]
        t_floor, fps = float(f.attrs["t_floor"]), float(f.attrs["fps"])
        hanged_fraction = float((f["fell"][:] == 0).mean())
    cols = 4
    grid_rows = int(np.ceil(len(rows) / cols))
    fig = plt.figure(figsize=(3.2 * cols, 2.6 * grid_rows + 3.4))
    gs = fig.add_gridspec(grid_rows + 1, cols, height_ratios=[1] * grid_rows + [1.3])
    for k, r in enumerate(rows):
        ax = fig.add_subplot(gs[k // cols, k % cols])
        im = ax.imshow(np.clip(depth[k], 0, 2.0), cmap="gist_stern", vmin=0, vmax=2.0)
        ax.set_title(f"#{r}: {'fell' if fell[k] else 'hanged'}", fontsize=9, color="tab:red" if fell[k] else "tab:green")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(im, ax=fig.axes, shrink=0.6, label="depth (m), clipped at 2 m")
    t = np.arange(traj.shape[1]) / fps
    ax_z = fig.add_subplot(gs[grid_rows, : cols // 2])
    ax_yz = fig.add_subplot(gs[grid_rows, cols // 2 :])
    for k in range(len(rows)):
        c = "tab:red" if fell[k] else "tab:green"
        ax_z.plot(t, traj[k, :, 2], color=c, lw=1)
        ax_yz.plot(traj[k, :, 1], traj[k, :, 2], color=c, lw=1)
        ax_yz.plot(traj[k, 0, 1], traj[k, 0, 2], "o", color=c, ms=3)
    for ax in (ax_z, ax_yz):
        ax.axhline(t_floor, color="k", ls="--", lw=0.8)
        ax.set_ylabel("CoM z (m)")
    ax_z.set_xlabel("time after release (s)")
    ax_yz.set_xlabel("CoM y (m), world")
    ax_z.set_title(f"CoM height; dashed: t_floor = {t_floor} m", fontsize=9)
    ax_yz.set_title(f"side view; file hanged fraction {hanged_fraction:.1%} of {total}", fontsize=9)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def _parse(argv: list[str]) -> tuple[str, dict[str, str]]:
    if not argv or "=" in argv[0]:
        raise SystemExit("usage: python -m synth.preview FILE.h5 out=PNG [n=8] [seed=0]")
    opts = {}
    for a in argv[1:]:
        key, sep, value = a.partition("=")
        if not sep or key not in ("out", "n", "seed"):
            raise SystemExit(f"unknown argument {a!r}; expected out=PNG, n=INT, seed=INT")
        opts[key] = value
    return argv[0], opts


def main(argv: list[str] | None = None) -> int:
    path, opts = _parse(sys.argv[1:] if argv is None else argv)
    out = opts.get("out", str(Path(path).with_suffix(".png")))
    try:
        n, seed = int(opts.get("n", 8)), int(opts.get("seed", 0))
    except ValueError as e:
        raise SystemExit(f"n and seed must be integers ({e})") from None
    if n < 1:
        raise SystemExit(f"n must be >= 1, got {n}")
    print(f"wrote {preview(path, out, n, seed)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
