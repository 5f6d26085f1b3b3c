"""The cloth bake-off (a physics measurement, not a speed benchmark): the same probes for each
candidate deformable model of the replay worlds, printed as one table and written as JSON.

    python -m evaluation.diagnostics.cloth_bakeoff [--engines pybullet mujoco] [--probes ...] [--out FILE]

Candidates: ``pybullet`` (PyBullet's mass-spring cloth in its deformable world, tuned: a 2 cm
mesh, a 2 mm collision margin, grasps of several nodes, a sole of friction 0.05 on a board of
friction 1.0) and ``mujoco`` (`synth.flex.FlexCloth`: MuJoCo's flex with edge constraints,
shell bending and vertex-sphere contacts of 2 mm radius).

Probes, each on a fresh 0.5 x 0.4 m panel meshed at ``--edge`` (2 cm) on a flat static board
(top at z = 0):

- ``fold``: the panel turned over like a page about its middle (the half x > 0 held and
  rotated about a hinge two contact thicknesses above the board in 2 s), released and left to
  settle 2 s: the flap's height above the lower layer beneath it (median, 90th percentile),
  the crease's highest point above the board, and the flap vertices below the lower layer
  (interpenetration).
- ``grasp``: the folded panel; a two-finger pinch (the top layer's vertices within 1.5 cm of a
  point 3 cm inside the flap's free edge) lifts 5 cm and turns the flap back over the crease:
  how far the lower layer's vertices moved (median, max) and how many of the pinched vertices
  were lower-layer ones.
- ``press``: a 14 x 9 x 3 cm rigid sole of 1.2 kg on three slide joints, lowered onto the flat
  panel, pressed at 20 N (a joint force beside its weight's compensation) and dragged 10 cm
  along x at 5 cm/s by a stiff x joint: the smallest gap between the sole's bottom and the
  cloth's surface under it (negative: the sole is inside the cloth; at minus the cloth's
  thickness it rests on the board), the share of steps the sole touches the board, and how far
  the panel's vertices were dragged (median x displacement).
- ``heat_set``: a panel with a 2 cm high ridge in its rest shape (sigma 1.5 cm, across the
  panel); the sole pressed on it at 20 N for 1 s, then the heat-set (the pressed vertices'
  current shape made their rest shape: MuJoCo by `FlexCloth.set_rest`, PyBullet by reloading
  the soft body from its current shape), the sole lifted and the panel settled 1 s: the ridge's
  height above the flat panel, with and without the heat-set.
- ``determinism``: the fold probe twice in this process and once in a child process: the final
  vertex positions' SHA-256 equal or not.
- ``cost``: wall seconds per simulated second of each probe's stepping (on this machine, as it
  is loaded when run).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

SIZE = (0.5, 0.4)  # m, the panel
SOLE = (0.07, 0.045, 0.015)  # m, half extents
SOLE_MASS = 1.2  # kg
PRESS_N = 20.0
MASS_PER_M2 = 0.45  # kg/m^2, as the replay scenes
ENGINES = ("pybullet", "mujoco")
#: MuJoCo's contact impedance of the sole (its default; stiffer ones, tried by hand, made the
#: sole bounce on the 0.1 g vertices)
SOLIMP = "0.9 0.95 0.001"


def panel(edge: float, ridge: float = 0.0, crease_edge: float = 0.0, crease_band: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """The panel's rest vertices (V, 3) m, centred at the origin on z = 0, with a ridge of height
    ``ridge`` m along y at x = 0 (sigma 1.5 cm), and its (T, 3) triangles; with ``crease_edge``
    > 0 the mesh refined to that edge within ``crease_band`` of x = 0 (the fold probe's line),
    as the unfolding replay refines a garment along its scripted creases."""
    from synth.replay.garments import mesh_outline, refine_near

    w, h = SIZE
    v2, tris = mesh_outline(np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2]]), edge)
    if crease_edge > 0:
        v2, tris = refine_near(v2, tris, lambda c: np.abs(c[:, 0]), crease_edge, crease_band, edge)
    z = ridge * np.exp(-(v2[:, 0] ** 2) / (2 * 0.015**2))
    return np.c_[v2, z], tris


# -- the candidates ---------------------------------------------------------------------------
class Panel:
    """What both candidates share: the sole's run."""

    def sole_run(self, seconds: float, x_target, fz: float | None, record) -> None:
        """The sole under joint forces for ``seconds``: x, y held by stiff PD to ``x_target(t)``
        and 0; z pressed by ``fz`` N beside its weight, or (None) held where it started;
        ``record(self)`` after every step."""
        self.sole_mode, self.t = (x_target, fz), 0.0
        for _ in range(int(round(seconds / self.dt))):
            self.step(1)
            record(self)
        self.sole_mode = (lambda t: 0.0, None)


class MujocoPanel(Panel):
    """A panel as `synth.flex.FlexCloth` on a static board (top at z = 0), optionally with the sole."""

    name = "mujoco"

    def __init__(self, rest: np.ndarray, tris: np.ndarray, sole: bool = False, lift: float | None = None):
        from synth.flex import FlexCloth, FlexConfig

        self.cfg = FlexConfig()
        self.thickness = self.cfg.radius  # the resting height of one layer's centre
        scene = '<geom name="board" type="plane" size="0.6 0.5 0.03" condim="3" priority="1" friction="1.0 0.005 0.0001"/>'
        extra = ""
        if sole:
            hx, hy, hz = SOLE
            z0 = (lift if lift is not None else 0.05) + hz
            scene += (f'<body name="sole" pos="0 0 {z0:g}"><joint name="sx" type="slide" axis="1 0 0"/>'
                      f'<joint name="sy" type="slide" axis="0 1 0"/><joint name="sz" type="slide" axis="0 0 1"/>'
                      f'<geom name="sole" type="box" size="{hx:g} {hy:g} {hz:g}" mass="{SOLE_MASS:g}" priority="1" condim="3" '
                      f'friction="0.05 0.005 0.0001" solimp="{SOLIMP}"/></body>')  # fmt: skip
        area = SIZE[0] * SIZE[1]
        self.sim = FlexCloth(rest + [0, 0, self.thickness], tris, MASS_PER_M2 * area, self.cfg, scene=scene, extra=extra)
        self.dt = self.cfg.dt
        self.has_sole, self.sole_mode, self.t = sole, (lambda t: 0.0, None), 0.0
        if sole:
            self.sole_geom, self.board_geom = self.sim.geom_id("sole"), self.sim.geom_id("board")
            self.z0 = z0

    def nodes(self) -> np.ndarray:
        return self.sim.nodes()

    def hold(self, idx) -> None:
        self.sim.hold(idx)

    def drive(self, targets, duration) -> None:
        self.sim.drive(targets, duration)

    def release(self) -> None:
        self.sim.release()

    def step(self, n: int) -> None:
        self.sim.step(n, before=self._sole_forces if self.has_sole else None)

    def _sole_forces(self) -> None:
        d = self.sim.data
        self.sim.data.qfrc_applied[:3] = sole_forces(self.sole_mode, d.qpos[:3].copy(), d.qvel[:3].copy(), self.t)
        self.t += self.dt

    def sole_bottom(self) -> np.ndarray:
        q = self.sim.data.qpos[:3]
        return np.array([q[0], q[1], self.z0 + q[2] - SOLE[2]])

    def sole_on_board(self) -> bool:
        return self.sim.touching(self.sole_geom, self.board_geom)

    def heat_set(self) -> None:
        self.sim.set_rest()


class PybulletPanel(Panel):
    """A panel as PyBullet mass-spring cloth (the replays' settings, tuned as the module says)."""

    name = "pybullet"
    MARGIN = 0.002

    def __init__(self, rest: np.ndarray, tris: np.ndarray, sole: bool = False, lift: float | None = None):
        from synth.world import World

        self.w = World(1.0 / 960.0, prefix="laundrylab-bakeoff-")
        pb, c = self.w.pb, self.w.cid
        self.pb, self.c, self.dt, self.tris = pb, c, 1.0 / 960.0, tris
        self.thickness = self.MARGIN
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.6, 0.5, 0.03], physicsClientId=c)
        self.board = pb.createMultiBody(0, col, -1, basePosition=[0, 0, -0.03], physicsClientId=c)
        pb.changeDynamics(self.board, -1, lateralFriction=1.0, physicsClientId=c)
        self._load(rest + [0, 0, 1.05 * self.MARGIN])
        self.grips: list[int] = []
        self.has_sole, self.sole_mode, self.t = sole, (lambda t: 0.0, None), 0.0
        if sole:
            shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=list(SOLE), physicsClientId=c)
            z0 = (lift if lift is not None else 0.05) + SOLE[2]
            self.z0 = z0
            self.sole = pb.createMultiBody(
                0, -1, -1, basePosition=[0, 0, z0], linkMasses=[0.001, 0.001, SOLE_MASS],
                linkCollisionShapeIndices=[-1, -1, shape], linkVisualShapeIndices=[-1, -1, -1],
                linkPositions=[[0, 0, 0]] * 3, linkOrientations=[[0, 0, 0, 1]] * 3,
                linkInertialFramePositions=[[0, 0, 0]] * 3, linkInertialFrameOrientations=[[0, 0, 0, 1]] * 3,
                linkParentIndices=[0, 1, 2], linkJointTypes=[pb.JOINT_PRISMATIC] * 3,
                linkJointAxis=[[1, 0, 0], [0, 1, 0], [0, 0, 1]], physicsClientId=c)  # fmt: skip
            pb.changeDynamics(self.sole, 2, lateralFriction=0.05, physicsClientId=c)
            for j in range(3):
                pb.setJointMotorControl2(self.sole, j, pb.VELOCITY_CONTROL, force=0, physicsClientId=c)

    def _load(self, shape: np.ndarray, rest: np.ndarray | None = None) -> None:
        pb, c = self.pb, self.c
        rest = shape if rest is None else rest
        obj = self.w.tmp / f"panel_{time.perf_counter_ns()}.obj"
        obj.write_text("".join(f"v {x:.7f} {y:.7f} {z:.7f}\n" for x, y, z in rest)
                       + "".join(f"f {a + 1} {b + 1} {d + 1}\n" for a, b, d in self.tris))  # fmt: skip
        area = SIZE[0] * SIZE[1]
        self.cloth = pb.loadSoftBody(
            str(obj), basePosition=[0, 0, 0], mass=MASS_PER_M2 * area, useNeoHookean=0, useMassSpring=1,
            useBendingSprings=1, springElasticStiffness=120.0, springDampingStiffness=0.1, springDampingAllDirections=1,
            springBendingStiffness=0.4, useSelfCollision=1, frictionCoeff=1.0, collisionMargin=self.MARGIN,
            useFaceContact=1, physicsClientId=c)  # fmt: skip
        if rest is not shape:
            pb.resetMeshData(self.cloth, vertices=shape.tolist(), physicsClientId=c)

    def nodes(self) -> np.ndarray:
        pb = self.pb
        return np.asarray(pb.getMeshData(self.cloth, -1, flags=pb.MESH_DATA_SIMULATION_MESH, physicsClientId=self.c)[1], float)

    def step(self, n: int) -> None:
        for _ in range(n):
            self._drive_grips()
            if self.has_sole:
                self._sole_forces()
            self.pb.stepSimulation(physicsClientId=self.c)
        x = self.nodes()
        if not np.isfinite(x).all() or np.abs(x).max() > 5:
            from synth.world import PhysicsFailure

            raise PhysicsFailure("explosion", "the PyBullet panel exploded")

    def hold(self, idx) -> None:
        pb, c = self.pb, self.c
        x = self.nodes()
        self.release()
        self.grips, self.anchors = [], []
        shape = pb.createCollisionShape(pb.GEOM_SPHERE, radius=0.002, physicsClientId=c)
        for k in np.asarray(idx).ravel():
            b = pb.createMultiBody(0.01, shape, -1, basePosition=x[k].tolist(), physicsClientId=c)
            pb.setCollisionFilterGroupMask(b, -1, 0, 0, physicsClientId=c)
            self.grips.append(b)
            self.anchors.append(pb.createSoftBodyAnchor(self.cloth, int(k), b, -1, physicsClientId=c))
        self.targets, self.vel = x[np.asarray(idx).ravel()].copy(), np.zeros((len(self.grips), 3))

    def _drive_grips(self) -> None:
        pb, c = self.pb, self.c
        for i, b in enumerate(self.grips):
            pos = np.asarray(pb.getBasePositionAndOrientation(b, physicsClientId=c)[0])
            self.targets[i] = self.targets[i] + self.vel[i] * self.dt
            pb.resetBaseVelocity(b, ((self.targets[i] - pos) / self.dt).tolist(), [0, 0, 0], physicsClientId=c)

    def drive(self, targets, duration) -> None:
        n = max(1, int(round(duration / self.dt)))
        self.vel = (np.asarray(targets) - self.targets) / (n * self.dt)
        self.step(n)
        self.vel = np.zeros_like(self.vel)

    def release(self) -> None:
        pb, c = self.pb, self.c
        for a in getattr(self, "anchors", []):
            pb.removeConstraint(a, physicsClientId=c)
        for b in self.grips:
            pb.removeBody(b, physicsClientId=c)
        self.grips, self.anchors = [], []

    def _sole_forces(self) -> None:
        pb, c = self.pb, self.c
        st = pb.getJointStates(self.sole, [0, 1, 2], physicsClientId=c)
        f = sole_forces(self.sole_mode, np.array([s[0] for s in st]), np.array([s[1] for s in st]), self.t)
        pb.setJointMotorControlArray(self.sole, [0, 1, 2], pb.TORQUE_CONTROL, forces=f.tolist(), physicsClientId=c)
        self.t += self.dt

    def sole_bottom(self) -> np.ndarray:
        q = np.array([s[0] for s in self.pb.getJointStates(self.sole, [0, 1, 2], physicsClientId=self.c)])
        return np.array([q[0], q[1], self.z0 + q[2] - SOLE[2]])

    def sole_on_board(self) -> bool:
        return bool(self.pb.getContactPoints(self.sole, self.board, physicsClientId=self.c))

    def heat_set(self) -> None:
        """Reload the soft body with its current shape as rest shape (velocities are lost)."""
        x = self.nodes()
        rest = x.copy()
        self.pb.removeBody(self.cloth, physicsClientId=self.c)
        self._load(rest)


def sole_forces(mode, q: np.ndarray, qd: np.ndarray, t: float) -> np.ndarray:
    """(3,) N on the sole's x, y, z joints: stiff PD on x (to ``mode[0](t)``) and y (to 0); on z
    the weight's compensation and ``mode[1]`` N (negative: down) with a little damping, or with
    ``mode[1]`` None a PD holding z at 0 (where the sole started)."""
    x_target, fz = mode
    k, c = 4000.0, 2 * np.sqrt(4000.0 * SOLE_MASS)
    z = SOLE_MASS * 9.81 + (fz - 20.0 * qd[2] if fz is not None else -k * q[2] - c * qd[2])
    return np.array([k * (x_target(t) - q[0]) - c * qd[0], -k * q[1] - c * qd[1], z])


def make(engine: str, rest, tris, **kw):
    if engine == "mujoco":
        return MujocoPanel(rest, tris, **kw)
    if engine == "pybullet":
        return PybulletPanel(rest, tris, **kw)
    raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")


# -- the probes ---------------------------------------------------------------------------------
def turn_page(sim, x_line: float, duration: float, steps: int = 40, lift: float | None = None) -> np.ndarray:
    """Hold the vertices beyond ``x_line`` (+x side, beyond one mesh edge of clearance is not
    needed: all of them) and turn them over the line x = ``x_line`` about a hinge at height
    ``lift`` (two thicknesses above the highest vertex), like a page; release. Returns the held
    indices."""
    x = sim.nodes()
    held = np.flatnonzero(x[:, 0] > x_line + 0.02)
    h = float(x[:, 2].max()) + 2 * sim.thickness if lift is None else lift
    sim.hold(held)
    p0 = x[held]
    for k in range(1, steps + 1):
        a = np.pi * k / steps
        rel = p0 - [x_line, 0.0, h]
        tgt = np.c_[x_line + rel[:, 0] * np.cos(a) - rel[:, 2] * np.sin(a), p0[:, 1], h + rel[:, 0] * np.sin(a) + rel[:, 2] * np.cos(a)]
        sim.drive(tgt, duration / steps)
    sim.release()
    return held


def fold_probe(engine: str, edge: float, crease_edge: float = 0.0, crease_band: float = 0.02) -> dict:
    rest, tris = panel(edge, crease_edge=crease_edge, crease_band=crease_band)
    sim = make(engine, rest, tris)
    t0 = time.perf_counter()
    sim.step(int(round(0.2 / sim.dt)))
    turn_page(sim, 0.0, 2.0)
    sim.step(int(round(2.0 / sim.dt)))
    wall = time.perf_counter() - t0
    y = sim.nodes()
    s = rest[:, 0]
    flap, lower = s > 3 * edge, s < -3 * edge
    from scipy.spatial import cKDTree

    _, j = cKDTree(y[lower, :2]).query(y[flap, :2])
    h = y[flap, 2] - y[lower][j, 2]
    crease = np.abs(s) <= 2 * edge
    return {
        "vertices": int(len(rest)),
        "flap_above_lower_median_mm": 1e3 * float(np.median(h)),
        "flap_above_lower_p90_mm": 1e3 * float(np.percentile(h, 90)),
        "crease_height_mm": 1e3 * float(y[crease, 2].max()),
        "interpenetrating_vertices": int((h < 0).sum()),
        "flap_vertices": int(flap.sum()),
        "wall_per_sim_s": wall / 4.2,
        "sha256": hashlib.sha256(np.ascontiguousarray(y).tobytes()).hexdigest(),
    }


def grasp_probe(engine: str, edge: float) -> dict:
    rest, tris = panel(edge)
    sim = make(engine, rest, tris)
    sim.step(int(round(0.2 / sim.dt)))
    held_fold = turn_page(sim, 0.0, 2.0)
    sim.step(int(round(1.0 / sim.dt)))
    x = sim.nodes()
    flap = np.zeros(len(x), bool)
    flap[held_fold] = True
    edge_x = x[flap, 0].min()  # the flap's free edge lies at -x after the turn
    point = np.array([edge_x + 0.03, 0.0])
    near = np.linalg.norm(x[:, :2] - point, axis=1) <= 0.015
    ztop = x[near, 2].max()
    pinch = np.flatnonzero(near & (x[:, 2] >= ztop - 1.5 * sim.thickness))
    lower = ~flap & (rest[:, 0] < -2 * edge)
    before = x[lower].copy()
    t0 = time.perf_counter()
    sim.hold(pinch)
    p = x[pinch]
    sim.drive(p + [0, 0, 0.05], 0.5)
    # back over the crease: the pinch point goes to its unfolded place (mirror about x = 0)
    for k in range(1, 21):
        a = np.pi * k / 20
        c = np.c_[-p[:, 0] * np.cos(a), p[:, 1], 0.05 + p[:, 2] + (-p[:, 0]) * np.sin(a) * 0.5]
        sim.drive(c, 1.5 / 20)
    sim.drive(np.c_[-p[:, 0], p[:, 1], np.full(len(p), sim.thickness + 0.01)], 0.5)
    sim.release()
    sim.step(int(round(1.0 / sim.dt)))
    wall = time.perf_counter() - t0
    after = sim.nodes()[lower]
    disp = np.linalg.norm(after[:, :2] - before[:, :2], axis=1)
    return {
        "pinched_vertices": int(len(pinch)),
        "pinched_lower_layer": int((~flap[pinch]).sum()),
        "lower_layer_moved_median_mm": 1e3 * float(np.median(disp)),
        "lower_layer_moved_max_mm": 1e3 * float(disp.max()),
        "wall_per_sim_s": wall / 3.5,
    }


def press_probe(engine: str, edge: float) -> dict:
    rest, tris = panel(edge)
    sim = make(engine, rest, tris, sole=True, lift=0.03)
    sim.step(int(round(0.3 / sim.dt)))
    x0 = sim.nodes()
    gaps, board = [], []
    state = {"on": False}

    def record(s) -> None:
        if not state["on"]:
            return
        b = s.sole_bottom()
        x = s.nodes()
        under = (np.abs(x[:, 0] - b[0]) < SOLE[0] - 0.01) & (np.abs(x[:, 1] - b[1]) < SOLE[1] - 0.01)
        if under.any():
            gaps.append(b[2] - (x[under, 2].max() + s.thickness))
        board.append(s.sole_on_board())

    t0 = time.perf_counter()
    sim.sole_run(1.0, lambda t: 0.0, -PRESS_N, record)  # down and pressing
    state["on"] = True
    sim.sole_run(2.0, lambda t: 0.05 * t, -PRESS_N, record)  # 10 cm at 5 cm/s
    wall = time.perf_counter() - t0
    dx = sim.nodes()[:, 0] - x0[:, 0]
    g = np.asarray(gaps)
    return {
        "min_gap_mm": 1e3 * float(g.min()) if len(g) else None,
        "median_gap_mm": 1e3 * float(np.median(g)) if len(g) else None,
        "cloth_thickness_mm": 1e3 * 2 * sim.thickness,
        "sole_on_board_share": float(np.mean(board)),
        "cloth_dragged_median_mm": 1e3 * float(np.median(dx)),
        "cloth_dragged_max_mm": 1e3 * float(dx.max()),
        "wall_per_sim_s": wall / 3.0,
    }


def heat_set_probe(engine: str, edge: float, heat_set: bool) -> dict:
    rest, tris = panel(edge, ridge=0.02)
    sim = make(engine, rest, tris, sole=True, lift=0.05)
    sim.step(int(round(0.5 / sim.dt)))
    before = float(sim.nodes()[:, 2].max() - sim.thickness)
    t0 = time.perf_counter()
    sim.sole_run(1.5, lambda t: 0.0, -PRESS_N, lambda s: None)
    pressed = float(sim.nodes()[:, 2].max() - sim.thickness)
    if heat_set:
        sim.heat_set()
    sim.sole_run(1.5, lambda t: 0.0, None, lambda s: None)  # back up where it started, the panel settling
    wall = time.perf_counter() - t0
    after = float(sim.nodes()[:, 2].max() - sim.thickness)
    return {"ridge_before_mm": 1e3 * before, "ridge_pressed_mm": 1e3 * pressed, "ridge_after_mm": 1e3 * after,
            "wall_per_sim_s": wall / 3.0}  # fmt: skip


def _child(engine: str, edge: float) -> str:
    out = subprocess.run([sys.executable, "-m", "evaluation.diagnostics.cloth_bakeoff", "--fold-hash", engine, "--edge", str(edge)],
                         capture_output=True, text=True, check=True)  # fmt: skip
    return out.stdout.strip().splitlines()[-1]


def guarded(probe, *args) -> dict:
    """The probe's result, or ``{"physics_failure": reason}`` when its simulation failed."""
    from synth.world import PhysicsFailure

    try:
        return probe(*args)
    except PhysicsFailure as e:
        return {"physics_failure": str(e)}


PROBES = ("fold", "grasp", "press", "heat_set", "determinism")


def run(engine: str, edge: float, probes=PROBES, crease_edge: float = 0.0, crease_band: float = 0.02) -> dict:
    """The ``probes`` (`PROBES`) of one engine (the fold probe's panel refined along its crease
    with ``crease_edge`` > 0)."""
    out: dict = {}
    fold = guarded(fold_probe, engine, edge, crease_edge, crease_band) if {"fold", "determinism"} & set(probes) else None
    if "fold" in probes:
        out["fold"] = fold
    if "grasp" in probes:
        out["grasp"] = guarded(grasp_probe, engine, edge)
    if "press" in probes:
        out["press"] = guarded(press_probe, engine, edge)
    if "heat_set" in probes:
        out["heat_set"] = {"with": guarded(heat_set_probe, engine, edge, True), "without": guarded(heat_set_probe, engine, edge, False)}
    if "determinism" in probes:
        again = guarded(fold_probe, engine, edge).get("sha256")
        child = _child(engine, edge)
        out["determinism"] = {"same_process": again == fold.get("sha256"), "two_processes": child == fold.get("sha256")}
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--engines", nargs="+", default=list(ENGINES), choices=ENGINES)
    ap.add_argument("--edge", type=float, default=0.02, help="mesh edge length, m")
    ap.add_argument("--probes", nargs="+", default=list(PROBES), choices=PROBES)
    ap.add_argument("--crease-edge", type=float, default=0.0, help="m: the fold probe's mesh refined to this edge along its crease")
    ap.add_argument("--crease-band", type=float, default=0.02, help="m: the refined band's half width")
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON here (updating the probes run)")
    ap.add_argument("--fold-hash", choices=ENGINES, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.fold_hash:
        print(fold_probe(a.fold_hash, a.edge)["sha256"])
        return
    if a.crease_edge and set(a.probes) != {"fold"}:
        ap.error("--crease-edge refines the fold probe's panel only: pass --probes fold")
    results = {e: run(e, a.edge, a.probes, a.crease_edge, a.crease_band) for e in a.engines}
    print(json.dumps(results, indent=1))
    if a.out:  # the probes run replace theirs in an existing file of the same mesh
        old = json.loads(a.out.read_text()) if a.out.exists() else {}
        mesh = {"edge_m": a.edge, **({"crease_edge_m": a.crease_edge, "crease_band_m": a.crease_band} if a.crease_edge else {})}
        if any(old.get(k, v) != v for k, v in mesh.items()) or (old and not a.crease_edge and "crease_edge_m" in old):
            raise SystemExit(f"{a.out} holds probes on another mesh ({ {k: old.get(k) for k in mesh} }), not {mesh}: write another file")
        merged = {**mesh, **{k: v for k, v in old.items() if k not in mesh}}
        for e, r in results.items():
            merged[e] = {**old.get(e, {}), **r}
        a.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = a.out.with_suffix(".tmp")
        tmp.write_text(json.dumps(merged, indent=1) + "\n")
        tmp.replace(a.out)


if __name__ == "__main__":
    main()
