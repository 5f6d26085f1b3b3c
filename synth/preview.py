"""`python -m synth.preview FILE.h5 out=PNG [n=8] [seed=0]`: look at a dataset.

Hanging: a grid of depth maps (gist_stern colour map, metres, clipped at 2 m as the network
sees them) with their label, as thesis figure 3.6; below, the CoM trajectories of those
examples (height z against time, and the y-z side view), coloured by label, with t_floor.

Strip: a grid of random frames as thesis figure 6.5; below, the same frames with their
241-point midline label projected through the stored camera (colour runs from the fixed end,
blue, to the moving end, red) and the strip mask's outline, then one trajectory's midlines
in the strip frame's x-z plane.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from datasets.schema import dataset_kind, open_checked


def preview(path: str | Path, out: str | Path, n: int = 8, seed: int = 0) -> Path:
    with open_checked(path, kind=None) as f:
        kind = dataset_kind(f)
    return (strip_preview if kind == "strip" else hanging_preview)(path, out, n, seed)


def strip_preview(path: str | Path, out: str | Path, n: int = 8, seed: int = 0) -> Path:
    import cv2
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pipelines.paths import PathType

    with open_checked(path, kind="strip") as f:
        total = f["rgb"].shape[0]
        rows = np.sort(np.random.default_rng(seed).choice(total, size=min(n, total), replace=False)).tolist()
        rgb, mask, mid = f["rgb"][rows], f["mask"][rows], f["midline"][rows]
        pose, intr = f["camera_pose"][rows], f["camera_intrinsics"][rows]
        pt, frame, traj = f["path_type"][rows], f["frame"][rows], f["trajectory"][rows]
        frames = int(f.attrs["frames_per_trajectory"])
        t0 = int(traj[0])
        one = f["midline"][t0 * frames : (t0 + 1) * frames] if (t0 + 1) * frames <= total else f["midline"][:frames]
    cols = 4
    grid_rows = int(np.ceil(len(rows) / cols))
    fig = plt.figure(figsize=(3.0 * cols, 3.0 * 2 * grid_rows + 3.0))
    gs = fig.add_gridspec(2 * grid_rows + 1, cols, height_ratios=[1] * (2 * grid_rows) + [0.9])
    for k, r in enumerate(rows):
        ax = fig.add_subplot(gs[k // cols, k % cols])
        ax.imshow(rgb[k])
        ax.set_title(f"#{r} {PathType(int(pt[k])).name} t{traj[k]} f{frame[k]}", fontsize=8)
        ax.axis("off")
        ax = fig.add_subplot(gs[grid_rows + k // cols, k % cols])
        ax.imshow((rgb[k] * 0.5).astype(np.uint8))
        contours, _ = cv2.findContours(mask[k], cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        for c in contours:
            ax.plot(c[:, 0, 0], c[:, 0, 1], color="w", lw=0.6)
        cam = (mid[k] - pose[k][:3, 3]) @ pose[k][:3, :3]
        fx, fy, cx, cy = intr[k]
        u, v = fx * cam[:, 0] / cam[:, 2] + cx, fy * cam[:, 1] / cam[:, 2] + cy
        ax.scatter(u, v, c=np.arange(len(u)), cmap="coolwarm", s=1.5)
        ax.set_xlim(0, rgb.shape[2])
        ax.set_ylim(rgb.shape[1], 0)
        ax.set_title("label projected, mask outline", fontsize=8)
        ax.axis("off")
    ax = fig.add_subplot(gs[2 * grid_rows, :])
    for i in range(0, len(one), max(1, len(one) // 12)):
        ax.plot(one[i, :, 0], one[i, :, 2], lw=1, color=plt.cm.viridis(i / max(1, len(one) - 1)))
    ax.set_aspect("equal")
    ax.set_xlabel("x (m), strip frame")
    ax.set_ylabel("z (m)")
    ax.set_title(f"trajectory {t0}: midline every {max(1, len(one) // 12)} frames (dark: early)", fontsize=9)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def hanging_preview(path: str | Path, out: str | Path, n: int = 8, seed: int = 0) -> Path:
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
    argv = sys.argv[1:] if argv is None else argv
    if {"-h", "--help"} & set(argv):
        print(__doc__)
        return 0
    path, opts = _parse(argv)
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
