"""MuJoCo flex cloth for the replay worlds: a triangle mesh simulated as MuJoCo's 2-D flex
(one point mass per vertex on three slide joints, every edge held at its rest length by an
equality constraint, shell bending from Young's modulus and thickness, vertex-sphere contacts
of ``radius`` with the scene and with itself).

Why not PyBullet's mass-spring cloth for the replays (measured by
`evaluation.diagnostics.cloth_bakeoff`, docs/cloth.md): its folded flap stands on a crease loop
of several centimetres, a rigid sole passes through it, and nothing keeps a pressed shape.
Here a fold lies two contact radii thick, and `FlexCloth.set_rest` makes the current shape of
chosen vertices their rest shape (the heat-set of an iron: a pressed ridge stays flat).

Frames and units: world frame, metres, seconds, kilograms; z up, gravity -9.81 m/s^2.

The scene around the cloth (static geoms, rigid bodies, actuators) comes as MJCF snippets from
the world that uses it; this module owns the cloth's state. Holding vertices is kinematic: a
held vertex is put at its target with the target's velocity before every step (an infinitely
stiff grasp, as PyBullet's soft-body anchors to a driven body).

Determinism: single-threaded MuJoCo on one wheel and CPU architecture gives the same bytes for
the same calls (checked by the bake-off and the tests); `set_rest` rebuilds the model from the
same text, so a trial's state depends only on its calls.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.world import PhysicsFailure


@dataclass(frozen=True)
class FlexConfig:
    """The flex cloth's physics (SI units)."""

    dt: float = 0.002  # s; the discrete integrator (MuJoCo refuses flex elasticity under the implicit ones)
    solver: str = "CG"
    iterations: int = 10  # solver iterations per step (at most; 5, tried by hand, left a folded flap uneven)
    tolerance: float = 1e-8
    young: float = 5e3  # Pa, bending only (stretch is the edge constraint)
    poisson: float = 0.2
    thickness: float = 1e-3  # m, the shell's (bending rigidity E t^3 / 12 (1 - nu^2))
    damping: float = 1e-4  # s, Rayleigh damping of the bending
    radius: float = 0.002  # m, the vertices' contact radius: a fold lies 2 radii thick
    friction: float = 0.8  # cloth against everything it touches (MuJoCo takes the larger of a pair)
    self_collision: bool = True
    solref: tuple[float, float] = (0.004, 1.0)  # contact time constant (>= 2 dt) and damping ratio
    # contact impedance (MuJoCo's solimp: dmin, dmax, width m); MuJoCo's default. The steady
    # penetration and the creep of a sticking contact scale with (1 - d) / d
    solimp: tuple[float, float, float] = (0.9, 0.95, 0.001)
    # MuJoCo's friction-to-normal impedance ratio (impratio; > 1 with elliptic friction cones):
    # friction constraints stiffer than the normal ones, so a contact below its friction limit
    # creeps less (MuJoCo's friction is soft; its noslip post-solver refuses flexes under the
    # discrete integrator)
    impratio: float = 1.0
    vertex_damping: float = 0.0  # N s/m on each vertex's slide joints (air drag)
    # of the cloth's contacts: 1 is frictionless between layers; a pair takes the larger, so a
    # geom of condim 3 keeps its friction with the cloth
    condim: int = 1
    # the edge equality constraints' solref (time constant, damping ratio); None: MuJoCo's
    # default (0.02 s, soft: a strip held at both ends by its friction stretches by several
    # per cent under it)
    edge_solref: tuple[float, float] | None = None


ENGINES = ("pybullet", "mujoco")
#: MuJoCo's last warning text (its warnings are also counted in ``MjData.warning``, which
#: `FlexCloth.step` checks)
LAST_WARNING: list[str] = []


def _keep_warning(msg: str) -> None:
    LAST_WARNING[:] = [msg]


@dataclass(frozen=True)
class EngineChoice:
    """The cloth model of a replay scene: ``engine`` "mujoco" (`FlexCloth`, with the ``flex_*``
    fields below; the scene's PyBullet cloth fields are then unused, its frictions are kept) or
    "pybullet" (PyBullet's mass-spring cloth, the scene's own physics fields). MuJoCo is the
    default: it won the cloth bake-off (`evaluation.diagnostics.cloth_bakeoff`: flat folds, a
    press that glides, bitwise determinism); PyBullet's cloth stays for comparison and is 3-10x
    cheaper per simulated second."""

    engine: str = "mujoco"
    flex_dt: float = 0.002  # s
    flex_radius: float = 0.002  # m: a layer is two radii thick
    flex_young: float = 5e3  # Pa, bending (shell thickness 1 mm)
    flex_iterations: int = 10
    flex_solimp: tuple[float, float, float] = (0.9, 0.95, 0.001)  # contact impedance (dmin, dmax, width m)
    flex_impratio: float = 1.0  # > 1: elliptic friction cones this much stiffer than the contact (less creep)

    def __post_init__(self):
        if self.engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {self.engine!r}")
        if not self.flex_impratio >= 1.0:
            raise ValueError(f"flex_impratio must be >= 1, got {self.flex_impratio!r}")
        dmin, dmax, width = self.flex_solimp
        if not (0 < dmin <= dmax < 1 and width > 0):
            raise ValueError(f"flex_solimp must be (dmin, dmax, width) with 0 < dmin <= dmax < 1 and width > 0 m, got {self.flex_solimp!r}")

    @property
    def thickness(self) -> float:
        """m: how high one layer's mid-surface rests above what it lies on (the contact's
        thickness): MuJoCo's vertex radius, or PyBullet's collision margin (a field of the scene
        config that derives from this class)."""
        return self.flex_radius if self.engine == "mujoco" else self.collision_margin

    def flex_config(self, friction: float, self_collision: bool = True) -> FlexConfig:
        """The cloth's `FlexConfig`: contacts as stiff as the step allows (time constant 2 dt)."""
        return FlexConfig(dt=self.flex_dt, iterations=self.flex_iterations, young=self.flex_young, radius=self.flex_radius,
                          friction=friction, self_collision=self_collision, solref=(2 * self.flex_dt, 1.0),
                          solimp=tuple(self.flex_solimp), impratio=self.flex_impratio)  # fmt: skip


class FlexCloth:
    """One cloth in a fresh MuJoCo model.

    ``rest`` (V, 3) m: the rest shape (edge lengths and bending reference), world frame;
    ``triangles`` (T, 3) vertex indices, counter-clockwise seen from +z for a flat cloth;
    ``mass`` kg in all, spread evenly over the vertices; ``scene`` MJCF placed in the worldbody
    beside the cloth, ``assets`` in ``<asset>``, ``extra`` after the worldbody (actuators,
    contact exclusions); ``start`` (V, 3) m: an initial shape other than the rest shape."""

    def __init__(self, rest: np.ndarray, triangles: np.ndarray, mass: float, cfg: FlexConfig = FlexConfig(),
                 scene: str = "", assets: str = "", extra: str = "", start: np.ndarray | None = None):  # fmt: skip
        rest = np.asarray(rest, float)
        triangles = np.asarray(triangles, np.int64)
        if rest.ndim != 2 or rest.shape[1] != 3 or len(rest) < 3:
            raise ValueError(f"rest must be (V >= 3, 3) metres, got shape {rest.shape}")
        if triangles.ndim != 2 or triangles.shape[1] != 3 or len(triangles) == 0:
            raise ValueError(f"triangles must be (T >= 1, 3) vertex indices, got shape {triangles.shape}")
        if triangles.min() < 0 or triangles.max() >= len(rest):
            raise ValueError(f"triangle indices must lie in [0, {len(rest)}), got {triangles.min()}..{triangles.max()}")
        if not np.isfinite(rest).all():
            raise ValueError("rest holds non-finite coordinates")
        if not (np.isfinite(mass) and mass > 0):
            raise ValueError(f"mass must be a positive number of kg, got {mass!r}")
        self.cfg, self.triangles, self.mass = cfg, triangles, float(mass)
        self._parts = (scene, assets, extra)
        self.rest = rest.copy()
        self.model, self.data = self._compile(self.rest)
        self._bad_qacc = 0
        self.time = 0.0
        self._held = np.zeros(0, np.int64)
        self._target = np.zeros((0, 3))
        self._velocity = np.zeros((0, 3))
        if start is not None:
            start = np.asarray(start, float)
            if start.shape != rest.shape or not np.isfinite(start).all():
                raise ValueError(f"start must be finite and shaped as rest {rest.shape}, got {start.shape}")
            self.data.qpos[self.qidx] = start - self.rest
        self.forward()

    # -- model -------------------------------------------------------------------------------
    def _flexcomp(self, rest: np.ndarray, contact: str = "") -> str:
        """The cloth's ``<flexcomp>`` at rest shape ``rest`` (its mesh, mass, edges and
        bending), with ``contact`` (a ``<contact>`` element) inside."""
        c = self.cfg
        pts = " ".join(f"{v:.9g}" for v in rest.ravel())
        el = " ".join(str(int(i)) for i in self.triangles.ravel())
        edge = "" if c.edge_solref is None else f' solref="{c.edge_solref[0]:g} {c.edge_solref[1]:g}"'
        return f"""<flexcomp name="cloth" type="direct" dim="2" point="{pts}" element="{el}" radius="{c.radius:g}" mass="{self.mass:.9g}">
      <edge equality="true"{edge}/>
      <elasticity young="{c.young:g}" poisson="{c.poisson:g}" thickness="{c.thickness:g}" elastic2d="bend" damping="{c.damping:g}"/>
      {contact}
    </flexcomp>"""

    def xml(self, rest: np.ndarray) -> str:
        """The MJCF of the world with the cloth at rest shape ``rest``."""
        import mujoco  # noqa: F401  (the import error names the missing package early)

        c = self.cfg
        scene, assets, extra = self._parts
        solref = f"{c.solref[0]:g} {c.solref[1]:g}"
        solimp = " ".join(f"{v:g}" for v in c.solimp)
        cone = f' cone="elliptic" impratio="{c.impratio:g}"' if c.impratio != 1.0 else ""
        contact = (f'<contact condim="{c.condim}" selfcollide="{"auto" if c.self_collision else "none"}"\n'
                   f'               friction="{c.friction:g} 0.005 0.0001" solref="{solref}" solimp="{solimp}"/>')  # fmt: skip
        return f"""<mujoco model="laundrylab-flex">
  <option timestep="{c.dt:g}" integrator="discrete" solver="{c.solver}" iterations="{c.iterations}" tolerance="{c.tolerance:g}"{cone}/>
  <size memory="64M"/>
  <default><geom solref="{solref}" solimp="{solimp}"/></default>
  <asset>{assets}</asset>
  <worldbody>
    {scene}
    {self._flexcomp(rest, contact)}
  </worldbody>
  {extra}
</mujoco>"""

    def _compile(self, rest: np.ndarray):
        import mujoco

        if mujoco.get_mju_user_warning() is None:  # MuJoCo would append its warnings to ./MUJOCO_LOG.TXT
            mujoco.set_mju_user_warning(_keep_warning)

        m = mujoco.MjModel.from_xml_string(self.xml(rest))
        if m.nflex != 1 or m.flex_vertnum[0] != len(rest):
            raise RuntimeError(f"MuJoCo made {m.nflex} flexes / {m.flex_vertnum[:1]} vertices from {len(rest)} points")
        d = mujoco.MjData(m)
        bodies = m.flex_vertbodyid[m.flex_vertadr[0] : m.flex_vertadr[0] + len(rest)]
        if (m.body_dofnum[bodies] != 3).any():
            raise RuntimeError("a cloth vertex has no three slide joints")
        q0 = m.jnt_qposadr[m.body_jntadr[bodies]]
        d0 = m.jnt_dofadr[m.body_jntadr[bodies]]
        self.qidx = q0[:, None] + np.arange(3)  # (V, 3) into qpos: displacement from the rest point
        self.didx = d0[:, None] + np.arange(3)  # (V, 3) into qvel
        if self.cfg.vertex_damping > 0:
            m.dof_damping[self.didx.ravel()] = self.cfg.vertex_damping
        return m, d

    def body_id(self, name: str) -> int:
        import mujoco

        return int(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name))

    def geom_id(self, name: str) -> int:
        import mujoco

        return int(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, name))

    # -- state -------------------------------------------------------------------------------
    def nodes(self) -> np.ndarray:
        """(V, 3) vertex positions, world frame, m."""
        return self.rest + self.data.qpos[self.qidx]

    def velocities(self) -> np.ndarray:
        """(V, 3) vertex velocities, m/s."""
        return self.data.qvel[self.didx].copy()

    def forward(self) -> None:
        import mujoco

        mujoco.mj_forward(self.model, self.data)

    def step(self, n: int = 1, before=None) -> None:
        """Advance ``n`` steps of ``cfg.dt``; held vertices follow their targets; ``before``, a
        callable, runs before each step (a controller writing forces)."""
        import mujoco

        m, d = self.model, self.data
        for _ in range(int(n)):
            if len(self._held):
                d.qpos[self.qidx[self._held]] = self._target - self.rest[self._held]
                d.qvel[self.didx[self._held]] = self._velocity
            if before is not None:
                before()
            mujoco.mj_step(m, d)
            if len(self._held):  # exactly where the grasp took them, whatever the solver did
                self._target = self._target + self._velocity * self.cfg.dt
                d.qpos[self.qidx[self._held]] = self._target - self.rest[self._held]
                d.qvel[self.didx[self._held]] = self._velocity
        self.time += int(n) * self.cfg.dt
        # MuJoCo resets the state by itself when an acceleration blows up; that is a failure here
        bad = int(d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)
        if bad > self._bad_qacc:
            self._bad_qacc = bad
            dof = int(d.warning[mujoco.mjtWarning.mjWARN_BADQACC].lastinfo)
            raise PhysicsFailure("unstable", f"MuJoCo found a non-finite or huge acceleration (dof {dof}) and reset its state "
                                             f"at t = {self.time:.3f} s")  # fmt: skip
        x = self.nodes()
        if not np.isfinite(x).all():
            raise PhysicsFailure("nan", "the flex cloth's state became non-finite")

    # -- grasping ----------------------------------------------------------------------------
    def hold(self, idx: np.ndarray) -> None:
        """Hold vertices ``idx`` where they are (zero velocity) until `release`."""
        idx = np.asarray(idx, np.int64).ravel()
        if len(idx) == 0:
            raise ValueError("hold needs at least one vertex")
        self._held = idx
        self._target = self.nodes()[idx]
        self._velocity = np.zeros((len(idx), 3))

    def drive(self, targets: np.ndarray, duration: float) -> None:
        """Move the held vertices to ``targets`` (k, 3) m at constant velocity over ``duration``
        s (rounded to whole steps, at least one), then stop them there."""
        n = max(1, int(round(duration / self.cfg.dt)))
        targets = np.asarray(targets, float)
        start = self.nodes()[self._held] if len(self._held) else None
        if start is None:
            raise RuntimeError("drive needs held vertices (hold first)")
        self._target = start
        self._velocity = (targets - start) / (n * self.cfg.dt)
        self.step(n)
        self._target, self._velocity = targets.copy(), np.zeros_like(targets)

    def release(self) -> None:
        self._held = np.zeros(0, np.int64)
        self._target = np.zeros((0, 3))
        self._velocity = np.zeros((0, 3))

    @property
    def held(self) -> np.ndarray:
        return self._held.copy()

    # -- plasticity --------------------------------------------------------------------------
    def set_rest(self, idx: np.ndarray | None = None) -> None:
        """Make the current positions of vertices ``idx`` (all when None) their rest positions:
        the edge lengths and bending reference around them become what they are now. With a
        subset, the edges between it and the rest take lengths from mixed shapes (the new rest
        of one end, the old of the other): a rest shape consistent over the boundary needs None. The model
        is rebuilt from its text with the new rest shape and the whole state carried over (each
        vertex's position and velocity, every other joint, controls, the solver's warm start)."""
        import mujoco

        x = self.nodes()
        rest = self.rest.copy()
        sel = np.arange(len(rest)) if idx is None else np.asarray(idx, np.int64).ravel()
        rest[sel] = x[sel]
        old = self.data
        m, d = self._compile(rest)
        d.qpos[:] = old.qpos
        d.qvel[:] = old.qvel
        d.act[:] = old.act
        d.ctrl[:] = old.ctrl
        d.qfrc_applied[:] = old.qfrc_applied
        d.qacc_warmstart[:] = old.qacc_warmstart
        d.mocap_pos[:] = old.mocap_pos
        d.mocap_quat[:] = old.mocap_quat
        d.time = old.time
        d.qpos[self.qidx] = x - rest
        self.model, self.data, self.rest = m, d, rest
        self._bad_qacc = 0
        mujoco.mj_forward(m, d)

    def set_bending_rest(self, idx: np.ndarray) -> int:
        """Make the current shape of vertices ``idx`` their bending reference (a heat-set that
        leaves every edge length as it was): each bending stencil (an edge and its two flap
        vertices) wholly within ``idx`` takes the bending coefficients of the current shape;
        the rest keep theirs. The model is edited in place (its bending array; the state is
        untouched), so no boundary mixes two shapes as `set_rest` of a subset does. Returns
        the number of stencils changed. A later `set_rest` rebuilds the bending from
        ``rest`` (dropping these changes)."""
        import mujoco

        idx = np.asarray(idx, np.int64).ravel()
        if idx.size and (idx.min() < 0 or idx.max() >= len(self.rest)):
            raise ValueError(f"vertex indices must lie in [0, {len(self.rest)}), got {idx.min()}..{idx.max()}")
        m = self.model
        sel = np.zeros(len(self.rest), bool)
        sel[idx] = True
        edges, flaps = m.flex_edge.reshape(-1, 2), m.flex_edgeflap.reshape(-1, 2)
        stencil = np.c_[edges, flaps]  # (E, 4); a boundary edge's missing flap is -1
        inside = (stencil >= 0).all(axis=1)
        inside[inside] = sel[stencil[inside]].all(axis=1)
        if not inside.any():
            return 0
        shape = mujoco.MjModel.from_xml_string(
            f'<mujoco><option integrator="discrete"/><worldbody>{self._flexcomp(self.nodes())}</worldbody></mujoco>'
        )
        if shape.nflexedge != m.nflexedge or not np.array_equal(shape.flex_edge, m.flex_edge):
            raise RuntimeError("the heat-set model's edges differ from the cloth's")
        width = m.flex_bending.size // m.nflexedge
        rows = np.flatnonzero(inside)
        bend, new = m.flex_bending.reshape(-1, width), shape.flex_bending.reshape(-1, width)
        bend[rows] = new[rows]
        return int(len(rows))

    # -- contacts ----------------------------------------------------------------------------
    # No contact-force reader: under the discrete integrator the forces MuJoCo reports for flex
    # contacts (efc_force, mj_contactForce) are not the ones that moved the bodies; a body's
    # force comes from its momentum balance (`synth.replay.iron.FlexIroningWorld.iron_force`).
    def touching(self, geom_a: int, geom_b: int) -> bool:
        """Whether geoms ``geom_a`` and ``geom_b`` are in contact (MuJoCo's contact list)."""
        g = self.data.contact.geom
        if self.data.ncon == 0:
            return False
        return bool((((g[:, 0] == geom_a) & (g[:, 1] == geom_b)) | ((g[:, 0] == geom_b) & (g[:, 1] == geom_a))).any())
