"""Physics probe of the simulated iron (not a speed benchmark): one ironing pass of the
harness's ironing trial ``--index`` (thesis band, -20 N), printing where the cloth is at each
controller phase and every ``--every`` s of the follow phase: its highest node above the board
top, the share of nodes raised more than 1 cm, the share below the board top (hanging over its
edge), its x, y extent, and how far its nodes moved in x, y since the pass began (median, 90th
percentile, max).

    python -m evaluation.diagnostics.iron_drag [--index 4] [--force -20] [--law velocity] [--gain K] \
        [--every 2] [--set engine=mujoco flex_sole=rounded ...]

``--set`` takes `IroningSceneConfig` fields (tuples written ``[a,b,c]``).
Measured (docs/iron.md, docs/cloth.md): on PyBullet's cloth the sole reaches the board through
the cloth and drags the panel along its path instead of flattening the wrinkle.
"""

from __future__ import annotations

import argparse

import numpy as np


def scene_overrides(pairs: list[str], cls):
    """`cls` (a scene dataclass) with ``FIELD=VALUE`` overrides, typed and checked as the
    evaluate config's scene (`evaluation.config.to_dataclass`); tuples as ``[a,b,c]``."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    from evaluation.config import to_dataclass

    try:
        node = OmegaConf.merge(OmegaConf.structured(cls), OmegaConf.from_dotlist(pairs))
    except OmegaConfBaseException as e:
        raise SystemExit(f"--set: {str(e).splitlines()[0]}") from None
    return to_dataclass(cls, node, "--set")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--index", type=int, default=4)
    ap.add_argument("--force", type=float, default=-20.0)
    ap.add_argument("--law", default="velocity", help="the controller's force law: velocity (eq. 5.6) or displacement")
    ap.add_argument("--gain", type=float, default=None, help="its force_gain (default: the controller's)")
    ap.add_argument("--every", type=float, default=2.0, help="s of the follow phase between reports")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE", help="IroningSceneConfig overrides")
    a = ap.parse_args(argv)
    from evaluation.iron.trials import IronSpec, world_for
    from pipelines.iron import ControllerConfig, IroningController, plan_ironing
    from synth.replay.iron import IroningSceneConfig

    scene = scene_overrides(a.set, IroningSceneConfig)
    world, rng = world_for(IronSpec("ironing", a.index, 1 if a.index < 3 else 2, 0), scene)
    start = {"x": world.nodes()}

    def report(tag: str) -> None:
        x = world.nodes()
        z = x[:, 2] - scene.board_height
        moved = np.linalg.norm((x - start["x"])[:, :2], axis=1)
        print(f"{tag:>30}: highest {100 * z.max():.2f} cm, raised > 1 cm {100 * np.mean(z > 0.01):.1f}%, "
              f"below the top {100 * np.mean(z < 0):.1f}%, x {x[:, 0].min():+.3f}..{x[:, 0].max():+.3f}, "
              f"y {x[:, 1].min():+.3f}..{x[:, 1].max():+.3f} m, moved median {1000 * np.median(moved):.1f} "
              f"p90 {1000 * np.percentile(moved, 90):.1f} max {1000 * moved.max():.1f} mm", flush=True)  # fmt: skip

    report("settled")
    scan = world.scan(rng)
    plan = plan_ironing(scan.points, scan.colors)
    length = float(np.linalg.norm(np.diff(plan.waypoints, axis=0), axis=1).sum()) if len(plan.waypoints) else 0.0
    print(f"{len(plan.waypoints)} waypoints, path {100 * length:.1f} cm")
    if not len(plan.waypoints):
        return
    start["x"] = world.nodes()
    seen: list[str] = []
    clock = {"t": 0.0}

    class Traced(IroningController):
        """The controller, reporting the cloth at each change of phase and every ``--every`` s."""

        def step(self, position, force, dt):
            d = super().step(position, force, dt)
            if self.phase == "follow":
                clock["t"] += dt
            if not seen or seen[-1] != self.phase or clock["t"] >= a.every:
                tag = self.phase if not seen or seen[-1] != self.phase else f"  follow, waypoint {self.index}"
                seen.append(self.phase)
                clock["t"] = 0.0
                report(f"{tag} (F_z {force[2]:+.1f} N, sole z {100 * (position[2] - scene.board_height):.1f} cm)")
            return d

    gain = {} if a.gain is None else {"force_gain": a.gain}
    ctl = Traced(plan.waypoints, ControllerConfig(target_force=a.force, approach_height=0.03, force_law=a.law, **gain))
    result = world.iron_path(ctl)
    world.settle()
    report("settled after the pass")
    print({k: (round(v, 3) if isinstance(v, float) else v) for k, v in result.items()})


if __name__ == "__main__":
    main()
