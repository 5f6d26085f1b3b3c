"""Physics probe of the ironing scene (not a speed benchmark): replays the harness's ironing
trial ``--index`` in PyBullet's scene (scan, plan, pass, settle, as `evaluation.iron.trials.ironing_trial`) and prints,
every simulated second of a pass and every 0.05 s of the settle after it, how many garment
nodes lie inside the board's outline below its top and how deep the deepest is; on a physics
failure, where the offending nodes are (depth, distance inside the outline) and where the sole is.

    python -m evaluation.diagnostics.iron_tunnelling --index 4 --band 0 0.85 --board-depth 0.03   # the 3 cm slab
    python -m evaluation.diagnostics.iron_tunnelling --index 4                                     # thesis band, deep hull

Measured (docs/iron.md): over a 3 cm slab, cloth draped over the edge after trial 4's first
pass fell through the board within 0.1 s of the settle; over the 12 cm hull the same trial's
second pass pressed one node at the sole's corner 3.7 cm into the board.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np


def inside_distance(points: np.ndarray, outline: np.ndarray) -> np.ndarray:
    """(N,) m: how far each point's (x, y) lies inside the convex counter-clockwise ``outline``
    (negative outside)."""
    a, b = outline, np.roll(outline, -1, axis=0)
    e = b - a
    n = np.c_[-e[:, 1], e[:, 0]] / np.linalg.norm(e, axis=1)[:, None]  # inward normals
    return ((points[:, None, :2] - a[None]) * n[None]).sum(-1).min(1)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--index", type=int, default=4)
    ap.add_argument("--band", type=float, nargs=2, default=None, help="WiLD band (default: the thesis's)")
    ap.add_argument("--force", type=float, default=-20.0)
    ap.add_argument("--board-depth", type=float, default=None, help="collision depth of the board, m (default: the scene's)")
    ap.add_argument("--passes", type=int, default=3)
    a = ap.parse_args(argv)
    from evaluation.iron.trials import IronSpec, world_for
    from pipelines.iron import ControllerConfig, IroningController, plan_ironing
    from pipelines.iron.path import BAND
    from synth.replay.iron import IroningSceneConfig, IroningWorld
    from synth.world import PhysicsFailure

    scene = IroningSceneConfig(engine="pybullet")
    if a.board_depth is not None:
        scene = dataclasses.replace(scene, board_collision_depth=a.board_depth)
    band = tuple(a.band) if a.band else BAND
    state = {"phase": "settle", "calls": 0, "on": False}

    class TracedWorld(IroningWorld):
        """The trial's world, reporting the nodes inside the board as it steps."""

        def step(self, n: int, dt: float | None = None) -> None:
            if not state["on"]:  # the initial settle is not traced
                return super().step(n, dt)
            try:
                super().step(n, dt)
            except PhysicsFailure:
                x = self.nodes()
                depth = scene.board_height - x[:, 2]
                bad = np.flatnonzero(self.through_board(x))
                s = self.iron_position()
                for i in bad:
                    print(f"  FAILED at t {self.time:.3f} s ({state['phase']}): node {i} at x, y {np.round(x[i, :2], 3).tolist()} m, "
                          f"{100 * depth[i]:.1f} cm into the board, {100 * inside_distance(x[i:i + 1], outline)[0]:.1f} cm inside its "
                          f"outline; sole centre x, y {np.round(s[:2], 3).tolist()} m, "
                          f"sole bottom {100 * (s[2] - scene.board_height):+.2f} cm")  # fmt: skip
                raise
            state["calls"] += 1
            if state["calls"] % every[state["phase"]] == 0:
                report(state["phase"])

    world, rng = world_for(IronSpec("ironing", a.index, 1 if a.index < 3 else 2, 0), scene, TracedWorld)
    print(f"trial {a.index}, band {band}, {a.force} N, board collision depth {scene.board_collision_depth} m")
    outline = world.board_outline()
    every = {"iron": int(round(scene.control_hz)), "settle": 1}  # calls of step: one per control period / per settle chunk
    chunk = int(round(0.05 / scene.dt))

    def report(tag: str) -> None:
        x = world.nodes()
        depth = scene.board_height - x[:, 2]
        inside = world.on_board(x) & (depth > 0)
        deep = f"{100 * depth[inside].max():.1f} cm" if inside.any() else "-"
        print(f"  {tag:>12} t {world.time:6.2f} s: {int(inside.sum()):3d} nodes inside the board (deepest {deep}), "
              f"off the board {100 * world.off_board_share():.1f}%, min z {x[:, 2].min():+.3f} m", flush=True)

    state["on"] = True
    try:
        for it in range(a.passes):
            scan = world.scan(rng)
            plan = plan_ironing(scan.points, scan.colors, band=band)
            print(f"scan {it}: {len(plan.waypoints)} waypoints")
            if len(plan.waypoints) == 0:
                break
            state.update(phase="iron", calls=0)
            out = world.iron_path(IroningController(plan.waypoints, ControllerConfig(approach_height=0.03, target_force=a.force)))
            print(f"  pass {it}: {out}")
            state.update(phase="settle", calls=0)
            for _ in range(4):  # the harness's settle, its first 0.2 s in steps of 0.05 s
                world.step(chunk)
            world.step(int(round(scene.settle_s / scene.dt)) - 4 * chunk)
    except PhysicsFailure as e:
        print(f"physics failure: {e}")
    finally:
        world.close()


if __name__ == "__main__":
    main()
