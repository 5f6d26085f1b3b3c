"""Physics probe of the simulated iron (not a speed benchmark): one ironing pass of the
harness's ironing trial ``--index`` (thesis band, -20 N), printing where the cloth is at each
controller phase: its highest node above the board top, the share of nodes raised more than
1 cm, the share below the board top (hanging over its edge) and its x, y extent.

    python -m evaluation.diagnostics.iron_drag [--index 4] [--force -20]

Measured (docs/iron.md): the sole reaches the board through the cloth and drags the panel
along its path instead of flattening the wrinkle.
"""

from __future__ import annotations

import argparse

import numpy as np


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--index", type=int, default=4)
    ap.add_argument("--force", type=float, default=-20.0)
    a = ap.parse_args(argv)
    from evaluation.iron.trials import IronSpec, world_for
    from pipelines.iron import ControllerConfig, IroningController, plan_ironing
    from synth.replay.iron import IroningSceneConfig

    scene = IroningSceneConfig()
    world, rng = world_for(IronSpec("ironing", a.index, 1 if a.index < 3 else 2, 0), scene)

    def report(tag: str) -> None:
        x = world.nodes()
        z = x[:, 2] - scene.board_height
        print(f"{tag:>28}: highest {100 * z.max():.2f} cm, raised > 1 cm {100 * np.mean(z > 0.01):.1f}%, "
              f"below the board top {100 * np.mean(z < 0):.1f}%, x {x[:, 0].min():+.3f}..{x[:, 0].max():+.3f} m, "
              f"y {x[:, 1].min():+.3f}..{x[:, 1].max():+.3f} m")  # fmt: skip

    report("settled")
    scan = world.scan(rng)
    plan = plan_ironing(scan.points, scan.colors)
    length = float(np.linalg.norm(np.diff(plan.waypoints, axis=0), axis=1).sum()) if len(plan.waypoints) else 0.0
    print(f"{len(plan.waypoints)} waypoints, path {100 * length:.1f} cm")
    if not len(plan.waypoints):
        return
    seen: list[str] = []

    class Traced(IroningController):
        """The controller, reporting the cloth at each change of phase."""

        def step(self, position, force, dt):
            d = super().step(position, force, dt)
            if not seen or seen[-1] != self.phase:
                seen.append(self.phase)
                report(f"{self.phase} (F_z {force[2]:+.1f} N)")
            return d

    ctl = Traced(plan.waypoints, ControllerConfig(target_force=a.force, approach_height=0.03))
    result = world.iron_path(ctl)
    world.settle()
    report("settled after the pass")
    print({k: (round(v, 3) if isinstance(v, float) else v) for k, v in result.items()})


if __name__ == "__main__":
    main()
