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

LABEL = "FoldNet on the test frames of the synthesised strip set, by test protocol (thesis 7.4)"
#: what each protocol must reach: the frame protocol the thesis's mean, the trajectory protocol half the
#: per-(path type, frame) mean-shape baseline of the same test frames
PROTOCOL_GOALS = {"frame": "<= thesis 8 mm", "trajectory": "<= half the per-(path, frame) baseline"}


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


def _precision_note(m: dict) -> str:
    if m.get("precision", "fp32") == "fp32":
        return ""
    c = m.get("precision_check")
    tail = "" if not c else (f" On {c['frames']} of the test frames fp32 gives {_mm(c['mean_error_fp32_m'])} mm against "
                             f"{_mm(c['mean_error_m'])} mm (points up to {_mm(c['max_point_shift_m'])} mm apart).")  # fmt: skip
    return f" Predicted under {m['precision']} autocast (the exported model runs fp32).{tail}"


def _mm(v) -> str:
    return "" if v is None else f"{1000 * v:.1f}"


def _path_types(m: dict) -> list[str]:
    """The path types of ``m`` in their code order (metrics.json stores keys sorted)."""
    from pipelines.paths import PathType

    return sorted(m["by_path_type"], key=lambda n: PathType[n].value)


def _protocols(m: dict) -> dict:
    """``protocols`` of ``m`` in `PROTOCOLS` order (metrics.json stores keys sorted; a report
    from before them: its one, the trajectory protocol)."""
    from datasets.splits import PROTOCOLS

    got = m.get("protocols") or {"trajectory": m}
    return {k: got[k] for k in PROTOCOLS if k in got}


def _goal_met(protocol: str, p: dict) -> bool:
    if protocol == "frame":
        return p["mean_error_m"] <= THESIS["mean_error_m"]
    return p["mean_error_m"] <= 0.5 * p["baselines"]["mean_shape_per_path_type_and_frame"]["mean_m"]


def protocol_table(m: dict) -> Table:
    t = Table(["protocol", "test frames", "FoldNet mm", "mean shape mm", "per (path, frame) mm", "goal", "met"],
              title="Eq. 7.8 by test protocol (each with the model trained on its training part)")  # fmt: skip
    for name, p in _protocols(m).items():
        b = p["baselines"]
        met = "yes" if _goal_met(name, p) else "no"
        t.add([name, p["num_test"], _mm(p["mean_error_m"]), _mm(b["mean_shape"]["mean_m"]),
               _mm(b["mean_shape_per_path_type_and_frame"]["mean_m"]), PROTOCOL_GOALS[name], met])  # fmt: skip
    t.add(["thesis (its 5,712 test frames)", 5712, _mm(THESIS["mean_error_m"]), "", "", "", ""], emphasis=True)
    t.note = ("trajectory: whole held-out strips (what a robot meets); frame: 5,712 frames drawn at random, the rest "
              "train/val (our reading of the thesis's 5,712, not a whole number of 251-frame trajectories).")
    return t


def tables(m: dict) -> list[Table]:
    head = Table(["", "mean mm", "std mm", "best mm", "worst mm", "frames"],
                 title=f"Eq. 7.8 on the test frames ({m.get('protocol', 'trajectory')} protocol)")  # fmt: skip
    head.add(["FoldNet (ours)", _mm(m["mean_error_m"]), _mm(m["std_m"]), _mm(m["best_m"]), _mm(m["worst_m"]), m["num_test"]])
    names = (("mean training shape", "mean_shape"), ("mean shape of the path type and frame", "mean_shape_per_path_type_and_frame"))
    for name, key in names:
        b = m["baselines"][key]
        head.add([f"baseline: {name}", _mm(b["mean_m"]), _mm(b["std_m"]), _mm(b["best_m"]), _mm(b["worst_m"]), b["num"]])
    head.add(["thesis (its synthetic test set)", _mm(THESIS["mean_error_m"]), _mm(THESIS["std_m"]), "2-3", "30-40", 5712], emphasis=True)
    head.note = f"Initialisation: {m['initialisation']}; input {m['input_size']} px." + _provenance_note(m) + _precision_note(m)
    out = [protocol_table(m), head] if "protocols" in m else [head]
    for name, p in _protocols(m).items():
        t = Table(["path type", "mean mm", "std mm", "frames"], title=f"By folding path ({name} protocol)")
        for n in _path_types(p):
            s = p["by_path_type"][n]
            t.add([n, _mm(s.get("mean_m")), _mm(s.get("std_m")), s["num"]])
        out.append(t)
        for key, title, unit in BREAKDOWNS:
            if key not in p:
                continue
            t = Table([f"{unit} from", f"{unit} to", "mean mm", "std mm", "frames"], title=f"{title} ({name} protocol)")
            for b in p[key]:
                t.add([f"{b['from']:g}", f"{b['to']:g}", _mm(b.get("mean_m")), _mm(b.get("std_m")), b["num"]])
            out.append(t)
    return out


BREAKDOWNS = (("by_frame", "By simulation frame", "frame"), ("by_elevation_deg", "By camera elevation", "deg"),
              ("by_azimuth_deg", "By camera azimuth", "deg"), ("by_distance_m", "By camera distance", "m"))  # fmt: skip


def breakdown_figure(m: dict, path: Path) -> None:
    """Mean error (mm) by path type, frame, camera elevation, azimuth and distance (cf. thesis
    figure 7.14), a bar per protocol."""
    plt = report.plt()
    protos = _protocols(m)
    panels = [("path", "by folding path")] + [(k, t.lower()) for k, t, _ in BREAKDOWNS]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.4 * len(panels), 3.2))
    width = 0.8 / len(protos)
    for j, (name, p) in enumerate(protos.items()):
        for ax, (key, title) in zip(axes, panels):
            if key == "path":
                labels = _path_types(p)
                vals = [1000 * (p["by_path_type"][n].get("mean_m") or 0) for n in labels]
            elif key in p:
                labels = [f"{b['from']:g}-{b['to']:g}" for b in p[key]]
                vals = [1000 * (b.get("mean_m") or 0) for b in p[key]]
            else:
                continue
            ax.bar(np.arange(len(vals)) + j * width, vals, width, label=name)
            ax.set_xticks(np.arange(len(vals)) + 0.4 - width / 2, labels)
            ax.set_title(title, fontsize=9)
    for ax in axes:
        ax.set_ylabel("mean error (mm)")
        ax.axhline(1000 * THESIS["mean_error_m"], color="k", ls="--", lw=0.8, label="thesis mean")
        ax.tick_params(axis="x", labelsize=7, rotation=30)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def grid_figure(data: Path, rows: np.ndarray, pred: np.ndarray, path: Path, cols: int = 4) -> None:
    """Test frames with the true (white) and predicted (red) midlines projected, ``cols`` a row
    (`evaluation.fold.trials.run`: the best, median and worst frames, a row each)."""
    plt = report.plt()
    with h5py.File(data, "r") as f:
        idx = rows.tolist()
        rgb, mid, pose, intr = (np.stack([f[k][i] for i in idx]) for k in ("rgb", "midline", "camera_pose", "camera_intrinsics"))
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
    """One line per protocol, its verdict from its goal (`PROTOCOL_GOALS`) on the same rows as its table."""
    out = []
    for name, p in _protocols(m).items():
        ok = _goal_met(name, p)
        out.append({"what": f"FoldNet mean error, eq. 7.8 (m), {name} protocol", "thesis": THESIS["mean_error_m"],
                    "ours": round(p["mean_error_m"], 4),
                    "verdict": f"{'met' if ok else 'not met'}: {PROTOCOL_GOALS[name]}"})  # fmt: skip
    return out


def build(out: Path, m: dict, run: dict) -> dict:
    cfg = OmegaConf.create(run["config"])
    m = dict(m)
    m["label"] = cfg.label or LABEL
    m["summary"] = headline(m)
    tabs = tables(m)
    breakdown_figure(m, out / "breakdown.png")
    sections = [report.setup_section(run), *[(t.title, t.html(title=False)) for t in tabs],
                ("Figure 7.14: the error by path, frame and viewpoint", "<p><img src='breakdown.png'></p>")]  # fmt: skip
    for name in _protocols(m):
        if (out / f"test_frames_{name}.png").exists():
            sections.append((f"Figure 7.13: best, median and worst test frames ({name} protocol), true (white), predicted (red)",
                             f"<p><img src='test_frames_{name}.png'></p>"))  # fmt: skip
    if (out / "test_frames.png").exists():
        sections.append(("Test frames: true (white) and predicted (red) midlines", "<p><img src='test_frames.png'></p>"))
    report.publish(out, m, run, sections, tabs)
    return m


def rebuild(folder: Path, run: dict) -> dict:
    """The report from the committed ``metrics.json`` and ``run.json``."""
    return report.rebuild_from_metrics(folder, run, build)
