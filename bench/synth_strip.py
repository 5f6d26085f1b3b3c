"""Benchmark of strip synthesis: where a frame's time goes, and frames/s end to end.

    python bench/synth_strip.py [--frames 60] [--trajectories 4] [--skip-cli] [--engine mujoco|pybullet]

1. Per frame, in-process, on the same scene and draws: CPU ms of one simulated frame, and of
   rendering it two ways: ours (one albedo pass of TinyRenderer without the segmentation
   pass, three point lights shaded from the depth buffer, mask from depth) and the baseline
   the issue describes (TinyRenderer lights one direction per pass: three lit passes, one
   per light, summed, plus the segmentation pass for the mask). Prints the ratio.
2. End to end: `python -m synth dataset=strip` with workers=1 and workers=2 on the same
   trajectories: wall frames/s and the projected time of the full set (116 trajectories,
   29,116 frames; target 15 minutes on this 2-core machine), and the CPU split per phase
   from the shard logs.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

FULL_FRAMES = 116 * 251


def baseline_render(world, pose, intr, fd, cfg, centre) -> np.ndarray:
    """Three lit TinyRenderer passes (one per light, ambient in the first) plus the
    segmentation pass; the image is their sum."""
    from pipelines.geometry import TINY_RENDERER_ROW_SHIFT, opengl_projection_matrix, opengl_view_matrix
    from synth.scenes.strip import spherical

    pb, c = world.pb, world.cid
    p = fd.params
    view = opengl_view_matrix(pose).T.ravel().tolist()
    proj = opengl_projection_matrix(intr, cfg.camera.near, cfg.camera.far, TINY_RENDERER_ROW_SHIFT).T.ravel().tolist()
    acc = np.zeros((intr.height, intr.width, 3))
    for k in range(cfg.lights.count):
        light = spherical(centre, p[f"light{k}_distance"], p[f"light{k}_elevation_deg"], p[f"light{k}_azimuth_deg"])
        _, _, rgba, _, _ = pb.getCameraImage(
            intr.width,
            intr.height,
            viewMatrix=view,
            projectionMatrix=proj,
            renderer=pb.ER_TINY_RENDERER,
            lightDirection=(light - centre).tolist(),
            lightColor=[p[f"light{k}_intensity"]] * 3,
            lightAmbientCoeff=p["ambient"] if k == 0 else 0.0,
            lightDiffuseCoeff=1.0,
            lightSpecularCoeff=0.0,
            shadow=0,
            flags=pb.ER_NO_SEGMENTATION_MASK,
            physicsClientId=c,
        )
        acc += np.asarray(rgba, np.float64).reshape(intr.height, intr.width, 4)[..., :3]
    _, _, _, _, seg = pb.getCameraImage(
        intr.width, intr.height, viewMatrix=view, projectionMatrix=proj, renderer=pb.ER_TINY_RENDERER, physicsClientId=c
    )
    _ = np.asarray(seg) == getattr(world, "strip", getattr(world, "_strip_body", -1))
    return np.clip(acc, 0, 255).astype(np.uint8)


def per_frame(frames: int, seed: int = 3, engine: str = "mujoco") -> dict[str, float]:
    from hydra import compose, initialize_config_dir

    from synth.config import register
    from synth.randomization import example_seed
    from synth.scenes import strip

    register()
    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base="1.3"):
        cfg = strip.plain(compose(config_name="synth", overrides=["dataset=strip", f"dataset.cloth.engine={engine}"]).dataset)
    s = example_seed(seed, 1, 0)
    td = strip.sample_trajectory(cfg, 1, np.random.default_rng(s))
    world = strip.make_world(cfg, td)
    t = {"sim": 0.0, "ours": 0.0, "baseline": 0.0}
    try:
        for f in range(1, frames + 1):
            t0 = time.process_time()
            world.advance(td.path[f - 1], td.path[f])
            mid = world.midline()
            t["sim"] += time.process_time() - t0
            fd = strip.sample_frame(cfg, td, s, f, [])
            p = fd.params
            centre = 0.5 * (mid.min(axis=0) + mid.max(axis=0))
            target = centre + [p["camera_target_x"], p["camera_target_y"], p["camera_target_z"]]
            pose = strip.look_at_pose(
                strip.spherical(target, p["camera_distance"], p["camera_elevation_deg"], p["camera_azimuth_deg"]), target
            )
            intr = strip.frame_intrinsics(cfg, p["camera_fov_deg"])
            t0 = time.process_time()
            strip.compose(cfg, world, pose, intr, fd, centre)
            t["ours"] += time.process_time() - t0
            t0 = time.process_time()
            baseline_render(world, pose, intr, fd, cfg, centre)
            t["baseline"] += time.process_time() - t0
    finally:
        world.close()
    return {k: 1e3 * v / frames for k, v in t.items()}


def cli(trajectories: int, workers: int, out: Path, engine: str = "mujoco") -> tuple[float, dict[str, float]]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "synth", "dataset=strip", f"dataset.cloth.engine={engine}", f"num_trajectories={trajectories}", "seed=11",
           f"out={out}"]  # fmt: skip
    subprocess.run([*cmd, f"workers={workers}", "progress=false", "overwrite=true"], cwd=ROOT, env=env, check=True, capture_output=True)
    wall = time.perf_counter() - t0
    cpu: dict[str, float] = {}
    for log in sorted(Path(str(out) + ".logs").glob("shard-*.log")):
        for key, value in re.findall(r"(setup|sim|render) ([0-9.]+)", log.read_text()):
            cpu[key] = cpu.get(key, 0.0) + float(value)
    return wall, cpu


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=60, help="frames for the per-frame profile")
    ap.add_argument("--trajectories", type=int, default=4, help="trajectories for the end-to-end runs")
    ap.add_argument("--skip-cli", action="store_true")
    ap.add_argument("--engine", choices=["mujoco", "pybullet"], default="mujoco", help="the strip's simulator")
    a = ap.parse_args()
    ms = per_frame(a.frames, engine=a.engine)
    print(f"per frame (CPU ms, {a.frames} frames, 224 x 224, 3 lights, engine {a.engine}):")
    print(f"  simulate {ms['sim']:.1f}")
    print(f"  render, ours (1 albedo pass + deferred point lights, mask from depth): {ms['ours']:.1f}")
    print(f"  render, baseline (3 lit passes + segmentation pass): {ms['baseline']:.1f}")
    print(f"  ratio baseline / ours: {ms['baseline'] / ms['ours']:.2f}x")
    if a.skip_cli:
        return 0
    frames = a.trajectories * 251
    with tempfile.TemporaryDirectory() as d:
        rate = {}
        for w in (1, 2):
            wall, cpu = cli(a.trajectories, w, Path(d) / f"w{w}.h5", a.engine)
            rate[w] = frames / wall
            split = ", ".join(f"{k} {1e3 * v / frames:.1f} ms" for k, v in cpu.items())
            print(f"workers={w}: {frames} frames in {wall:.1f} s wall = {rate[w]:.1f} frames/s (with start-up and merge)")
            print(f"  CPU per frame: {split}")
        print(f"workers=2 / workers=1: {rate[2] / rate[1]:.2f}x")
        print(f"projected full set ({FULL_FRAMES} frames) at workers=2: {FULL_FRAMES / rate[2] / 60:.1f} min (target 15)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
