"""Physics probe of the MuJoCo ironing scene's force sensing (not a speed benchmark): the iron,
driven by the emulated arm to press at ``--force`` N on the flat garment (a trial without
wrinkles) for 1 s, read two ways every control period over the last 0.5 s: MuJoCo's contact
forces on the sole (``mj_contactForce`` summed) and the sole's momentum balance (the scene's
`synth.replay.iron.FlexIroningWorld.iron_force`).

    python -m evaluation.diagnostics.iron_sensor [--force 20]

Measured (docs/cloth.md): under the discrete integrator the contact forces are not the ones
that moved the sole; the momentum balance reads the arm's press.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np


def reported_contact_force(world) -> float:
    """N, z: MuJoCo's contact forces on the sole, as it reports them, as the force the sole exerts."""
    import mujoco

    m, d = world.flex.model, world.flex.data
    if d.ncon == 0:
        return 0.0
    g, total, f6 = d.contact.geom, 0.0, np.zeros(6)
    for i in np.flatnonzero((g[:, 0] == world.sole_geom) | (g[:, 1] == world.sole_geom)):
        mujoco.mj_contactForce(m, d, int(i), f6)
        f = d.contact.frame[i].reshape(3, 3).T @ f6[:3]  # on geom[1] from geom[0]
        total += f[2] if g[i, 0] == world.sole_geom else -f[2]
    return float(total)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--force", type=float, default=20.0, help="the press, N (> 0)")
    a = ap.parse_args(argv)
    if not a.force > 0:
        raise SystemExit(f"--force must be > 0 N, got {a.force}")
    from synth.replay.iron import IroningSceneConfig, draw_trial, make_world

    cfg = dataclasses.replace(IroningSceneConfig(), engine="mujoco")
    w = make_world(draw_trial(np.random.default_rng(1), 0, cfg), cfg)
    w.settle(0.2)
    top = np.array([cfg.garment_x, 0.0, cfg.board_height + 2 * cfg.flex_radius])  # the garment's top
    w.teleport(top + [0, 0, cfg.sole_half_extents[2] + 0.003] - w.park)
    w.command = top + [0, 0, cfg.sole_half_extents[2] - a.force / cfg.arm_stiffness_z] - w.park
    n_sub = max(1, int(round(1.0 / (cfg.control_hz * cfg.flex_dt))))
    reported, balance = [], []
    for _ in range(int(round(1.0 / (n_sub * cfg.flex_dt)))):
        w.step(n_sub)
        balance.append(w.iron_force()[2])
        reported.append(reported_contact_force(w))
    half = len(balance) // 2
    for name, v in (("contact forces as reported", reported), ("momentum balance", balance)):
        v = np.asarray(v[half:])
        print(f"{name:>27}: {v.mean():+.1f} N mean, {v.std():.1f} N std over the last 0.5 s (the arm presses {-a.force:+.1f} N)")
    w.close()


if __name__ == "__main__":
    main()
