"""Probe of the ironing controller's z law on the simulated contact (not a speed benchmark):
the first pass of the harness's ironing trial ``--index`` in PyBullet's scene (thesis band, the replay's controller
settings) once per ``force_law`` of `pipelines.iron.ControllerConfig`, each in a fresh scene,
printing the pressing force while following (mean, std, 1st-99th percentiles), whether the path
was completed, and the deepest node below the board top.

    python -m evaluation.diagnostics.iron_force_law [--index 0] [--gain 0.005] [--force -20]

Each law takes about 4 minutes of one core (a 17 s simulated pass at 1/960 s).
"""

from __future__ import annotations

import argparse

import numpy as np


def run(index: int, law: str, gain: float, force: float) -> dict:
    """The first pass of ironing trial ``index`` under ``law``: the force statistics."""
    from evaluation.iron.config import IronConfig
    from evaluation.iron.trials import IronSpec, world_for
    from pipelines.iron import ControllerConfig, IroningController, plan_ironing
    from synth.replay.iron import IroningSceneConfig

    scene = IroningSceneConfig(engine="pybullet")
    # the replay's controller settings (configs/task/iron.yaml: a 3 cm approach)
    cfg = ControllerConfig(force_law=law, force_gain=gain, target_force=force, approach_height=0.03)
    n = IronConfig().ironing_trials
    world, rng = world_for(IronSpec("ironing", index, 1 if index < (n + 1) // 2 else 2, 0), scene)
    try:
        scan = world.scan(rng)
        plan = plan_ironing(scan.points, scan.colors)
        if len(plan.waypoints) == 0:
            raise SystemExit(f"ironing trial {index}: the first scan gives no path")
        ctl = IroningController(plan.waypoints, cfg)
        out = world.iron_path(ctl)
    finally:
        world.close()
    f = np.array([e[2][2] for e in ctl.log if e[0] == "follow"])
    return {**out, "waypoints": int(len(plan.waypoints)), "force_percentiles_1_50_99": np.percentile(f, [1, 50, 99]).round(2).tolist()}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--index", type=int, default=0)
    ap.add_argument("--gain", type=float, default=0.005)
    ap.add_argument("--force", type=float, default=-20.0)
    a = ap.parse_args(argv)
    for law in ("velocity", "displacement"):
        r = run(a.index, law, a.gain, a.force)
        print(f"{law:>12}: force {r['force_mean_N']:.2f} +- {r['force_std_N']:.2f} N (1st/50th/99th percentile "
              f"{r['force_percentiles_1_50_99']}), completed {r['completed']} in {r['sim_s']:.1f} simulated s, "
              f"sole on the board {100 * r['sole_on_board_share']:.0f}% of periods, deepest node "
              f"{1e3 * r['deepest_node_below_top_m']:.1f} mm below the board top")


if __name__ == "__main__":
    main()
