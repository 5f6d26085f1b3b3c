"""FoldNet's report: ``metrics.json``, ``tables.md``, ``index.html``, the error breakdowns
(cf. thesis figure 7.14) and a grid of test frames with the predicted and true midlines."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
from omegaconf import OmegaConf

from evaluation import report
from evaluation.fold.metrics import THESIS
from evaluation.tables import Table

LABEL = "FoldNet on the test trajectories of the synthesised strip set (thesis 7.4)"


def _provenance_note(m: dict) -> str:
    """The checkpoint's training point and the test file's backgrounds (absent in older metrics)."""
    if "training" not in m:
        return ""
    tr, pics, q = m["training"], m.get("background_pictures", []), m.get("photo_probability")
    opts = []
    if tr.get("batch_norm"):
        opts.append("batch_norm")
    if tr.get("head_init", "kaiming") != "kaiming":
        opts.append(f"head_init={tr['head_init']}")
    if not pics:
        bg = "procedural only"
    else:
        share = "" if q is None else f"{q:.0%} of frames on "
        bg = f"{share}{len(pics)} pictures ({', '.join(pics[:3])}{', ...' if len(pics) > 3 else ''}), the rest procedural"
    same = "the file it was trained on" if m.get("trained_on_this_file") else "NOT the file it was trained on (another fingerprint)"
    ep = "?" if tr.get("epoch") is None else tr["epoch"] + 1  # Lightning stores the 0-based epoch it was saved in
    return (f" Checkpoint after {ep} epochs (step {tr.get('global_step')}){', options: ' + ', '.join(opts) if opts else ''};"
            f" test file: {same}; backgrounds: {bg}.")


def _mm(v) -> str:
    return "" if v is None else f"{1000 * v:.1f}"


def _path_types(m: dict) -> list[str]:
    """The path types of ``m`` in their code order (metrics.json stores keys sorted)."""
    from pipelines.paths import PathType

    return sorted(m["by_path_type"], key=lambda n: PathType[n].value)


def tables(m: dict) -> list[Table]:
    head = Table(["", "mean mm", "std mm", "best mm", "worst mm", "frames"], title="Eq. 7.8 on the test frames")
    head.add(["FoldNet (ours)", _mm(m["mean_error_m"]), _mm(m["std_m"]), _mm(m["best_m"]), _mm(m["worst_m"]), m["num_test"]])
    names = (("mean training shape", "mean_shape"), ("mean shape of the path type and frame", "mean_shape_per_path_type_and_frame"))
    for name, key in names:
        b = m["baselines"][key]
        head.add([f"baseline: {name}", _mm(b["mean_m"]), _mm(b["std_m"]), _mm(b["best_m"]), _mm(b["worst_m"]), b["num"]])
    head.add(["thesis (its synthetic test set)", _mm(THESIS["mean_error_m"]), _mm(THESIS["std_m"]), "2-3", "30-40", 5712], emphasis=True)
    head.note = f"Initialisation: {m['initialisation']}; input {m['input_size']} px." + _provenance_note(m)
    out = [head]
    t = Table(["path type", "mean mm", "std mm", "frames"], title="By folding path")
    for name in _path_types(m):
        s = m["by_path_type"][name]
        t.add([name, _mm(s.get("mean_m")), _mm(s.get("std_m")), s["num"]])
    out.append(t)
    for key, title, unit in (("by_frame", "By simulation frame", "frame"), ("by_elevation_deg", "By camera elevation", "deg"),
                             ("by_azimuth_deg", "By camera azimuth", "deg")):  # fmt: skip
        t = Table([f"{unit} from", f"{unit} to", "mean mm", "std mm", "frames"], title=title)
        for b in m[key]:
            t.add([f"{b['from']:g}", f"{b['to']:g}", _mm(b.get("mean_m")), _mm(b.get("std_m")), b["num"]])
        out.append(t)
    return out


def breakdown_figure(m: dict, path: Path) -> None:
    """Mean error (mm) by path type, frame, elevation and azimuth (cf. thesis figure 7.14)."""
    plt = report.plt()
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.2))
    names = _path_types(m)
    axes[0].bar(names, [1000 * (m["by_path_type"][n].get("mean_m") or 0) for n in names])
    axes[0].set_title("by folding path", fontsize=9)
    panels = (("by_frame", "by frame"), ("by_elevation_deg", "by elevation (deg)"), ("by_azimuth_deg", "by azimuth (deg)"))
    for ax, (key, title) in zip(axes[1:], panels):
        bins = m[key]
        ax.bar([f"{b['from']:g}-{b['to']:g}" for b in bins], [1000 * (b.get("mean_m") or 0) for b in bins])
        ax.set_title(title, fontsize=9)
    for ax in axes:
        ax.set_ylabel("mean error (mm)")
        ax.axhline(1000 * THESIS["mean_error_m"], color="k", ls="--", lw=0.8, label="thesis mean")
        ax.tick_params(axis="x", labelsize=7, rotation=30)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def grid_figure(data: Path, rows: np.ndarray, pred: np.ndarray, path: Path) -> None:
    """Test frames with the true (white) and predicted (red) midlines projected."""
    plt = report.plt()
    with h5py.File(data, "r") as f:
        idx = rows.tolist()
        rgb, mid, pose, intr = f["rgb"][idx], f["midline"][idx], f["camera_pose"][idx], f["camera_intrinsics"][idx]
    cols = 4
    fig, axes = plt.subplots(int(np.ceil(len(idx) / cols)), cols, figsize=(3 * cols, 3 * int(np.ceil(len(idx) / cols))), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, k in zip(axes.ravel(), range(len(idx))):
        ax.imshow(rgb[k])
        for pts, colour in ((mid[k], "w"), (pred[k], "r")):
            cam = (pts - pose[k][:3, 3]) @ pose[k][:3, :3]
            fx, fy, cx, cy = intr[k]
            ax.plot(fx * cam[:, 0] / cam[:, 2] + cx, fy * cam[:, 1] / cam[:, 2] + cy, color=colour, lw=1)
        err = np.linalg.norm(pred[k] - mid[k], axis=-1).mean()
        ax.set_title(f"row {idx[k]}: {1000 * err:.1f} mm", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def headline(m: dict) -> list[dict]:
    ok = m["mean_error_m"] <= THESIS["mean_error_m"] and m["mean_error_m"] <= 0.5 * m["baseline_mean_error_m"]
    return [{"what": "FoldNet mean error, eq. 7.8 (m)", "thesis": THESIS["mean_error_m"], "ours": round(m["mean_error_m"], 4),
             "verdict": "reproduced (<= thesis and <= half the mean-shape baseline)" if ok else "not reproduced"}]  # fmt: skip


def build(out: Path, m: dict, run: dict) -> dict:
    cfg = OmegaConf.create(run["config"])
    m = dict(m)
    m["label"] = cfg.label or LABEL
    m["summary"] = headline(m)
    tabs = tables(m)
    breakdown_figure(m, out / "breakdown.png")
    sections = [report.setup_section(run), *[(t.title, t.html(title=False)) for t in tabs],
                ("Figure 7.14: the error by path, frame and viewpoint", "<p><img src='breakdown.png'></p>")]  # fmt: skip
    if (out / "test_frames.png").exists():
        sections.append(("Test frames: true (white) and predicted (red) midlines", "<p><img src='test_frames.png'></p>"))
    report.publish(out, m, run, sections, tabs)
    return m


def rebuild(folder: Path, run: dict) -> dict:
    """The report from the committed ``metrics.json`` and ``run.json``."""
    return report.rebuild_from_metrics(folder, run, build)
