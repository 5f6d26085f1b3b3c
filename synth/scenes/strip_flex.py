"""The strip scene on MuJoCo's flex cloth (`StripClothConfig.engine = "mujoco"`, the default):
the same strip, table, paths and checks as PyBullet's mass-spring strip
(`synth.scenes.strip.StripWorld`), and the same frames, which PyBullet's TinyRenderer draws
from the flex's vertices, so that the dataset keeps its look.

Strip frame (as the scene's): origin at the fixed end's midline point, x along the flat strip,
z up, metres. The flat strip's mid-surface lies at z = 0 and the table top at z = -r, the
vertices' contact radius (``cloth.flex_radius``): a fold lies 2 r thick.

The model (`synth.flex.FlexCloth`): a ``cloth.flex_nodes`` grid (default 81 x 3: 80 segments
of 5 mm along a 0.4 m strip) with alternating diagonals; every edge an equality constraint
(time constant 2 dt, damping ratio ``cloth.flex_edge_damping_ratio``: a soft equality
lags behind a moving end by about 2 zeta tau v per edge, so a critically damped one let a lift
stretch the strip 6%), shell bending of Young's modulus ``strip_young`` (Pa,
drawn per strip) and thickness ``cloth.flex_thickness``; self-collision on; friction on every
contact, MuJoCo taking the larger of the pair's coefficients (strip vs table:
max(strip_friction, table_friction); PyBullet's strip multiplies them). The strip's mass is
spread evenly over the vertices.

Grasps are kinematic (`FlexCloth.hold`): the fixed end's vertices (x = 0) stay at rest, the
moving end's (x = L) are translated rigidly along the path at constant velocity within each
frame. The force that keeps the fixed end in place is the momentum balance of its vertices:
minus the sum of mass x acceleration MuJoCo gave them in a step (gravity, edges, bending,
contacts), averaged over the frame's steps.

The label: the grid's middle row interpolated linearly to the 241 points of
``cloth.visual_nodes`` (its real resolution: ``flex_nodes[0] - 1`` segments). The rendered
mesh: the grid resampled to ``visual_nodes``, both windings (the TinyRenderer culls back
faces), with the texture coordinates of PyBullet's strip.

Determinism: single-threaded MuJoCo gives the same bytes for the same calls on one wheel and
CPU architecture (tests/test_strip_flex.py).
"""

from __future__ import annotations

import numpy as np

from synth.flex import FlexCloth, FlexConfig
from synth.scenes.strip_mesh import alternating_triangles, apply_texture, camera_image, resample_grid, strip_grid, write_obj
from synth.world import World

#: m added to the layers' rest separation (2 r) for the midline points of two layers to count
#: as touching: a layer lies unevenly over 5 mm segments (the folding environment's default gap)
CONTACT_SLACK = 0.002


class FlexStripWorld(World):
    """One strip scene: MuJoCo's flex strip, and a private PyBullet connection (``self.pb``,
    ``self.cid``) holding the table and the strip's drawn mesh for rendering only (never
    stepped). ``cfg``: the strip scene config (attribute access); ``td``: a
    `synth.scenes.strip.TrajectoryDraw` (its params and ``path[0]``, the grasp point).
    ``hold_fixed_end`` is accepted for `StripWorld`'s signature: the fixed end's force is
    always readable here."""

    def __init__(self, cfg, td, hold_fixed_end: bool = False):
        super().__init__(cfg.sim.dt, prefix="laundrylab-strip-")
        self.cfg, self.td = cfg, td
        c, p = cfg.cloth, td.params
        L, W = float(p["strip_length"]), float(p["strip_width"])
        r = float(c.flex_radius)
        self.thickness = r  # how high the flat strip's mid-surface rests above the table
        self.table_depth = r  # the table top's depth below the strip frame's z = 0
        self.nodes_shape = (int(c.flex_nodes[0]), int(c.flex_nodes[1]))
        na, nc = self.nodes_shape
        sv, _, _ = strip_grid(self.nodes_shape, L, W)
        hx, hy = cfg.table.half_extents
        dt = float(cfg.sim.dt)
        scene = (f'<geom name="table" type="box" size="{hx:g} {hy:g} 0.02" pos="{L / 2:.9g} 0 {-r - 0.02:.9g}" '
                 f'friction="{p["table_friction"]:.9g} 0.005 0.0001" condim="3"/>')  # fmt: skip
        fcfg = FlexConfig(dt=dt, iterations=int(c.flex_iterations), young=float(p["strip_young"]), poisson=float(c.flex_poisson),
                          thickness=float(c.flex_thickness), damping=float(c.flex_damping), radius=r,
                          friction=float(p["strip_friction"]), self_collision=bool(c.self_collision), solref=(2 * dt, 1.0),
                          condim=3, solver="Newton", edge_solref=(2 * dt, float(c.flex_edge_damping_ratio)))  # fmt: skip
        self.cloth = FlexCloth(sv, alternating_triangles(self.nodes_shape), float(p["strip_mass"]), fcfg, scene=scene)
        self.rest = sv
        self.sim_mid = (nc // 2) * na + np.arange(na)  # middle row, from the fixed end
        self.fixed = np.flatnonzero(np.isclose(sv[:, 0], 0.0))
        self.moving = np.flatnonzero(np.isclose(sv[:, 0], L))
        self._held = np.r_[self.fixed, self.moving]
        self.cloth.hold(self._held)
        m = self.cloth.model
        bodies = m.flex_vertbodyid[m.flex_vertadr[0] : m.flex_vertadr[0] + len(sv)]
        self._fixed_mass = np.asarray(m.body_mass[bodies[self.fixed]], float)
        self._force = np.zeros(3)
        self.grasp = np.asarray(td.path[0], float)  # the moving end's point at rest
        self.grip_offset = sv[self.moving].mean(axis=0) - self.grasp

        # rendering: the table as in PyBullet's scene, the strip drawn per frame
        pb, cid = self.pb, self.cid
        qv, quv, qf = strip_grid((2, 2), 2 * hx, 2 * hy)
        write_obj(self.tmp / "table.obj", qv - [hx, 0, 0], quv, qf)
        table_vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(self.tmp / "table.obj"), physicsClientId=cid)
        self.table = pb.createMultiBody(0, -1, table_vis, basePosition=[L / 2, 0.0, -self.table_depth], physicsClientId=cid)
        self.visual_shape = (int(c.visual_nodes[0]), int(c.visual_nodes[1]))
        _, vuv, vf = strip_grid(self.visual_shape, L, W)
        self._vis_uv = vuv.tolist()
        self._vis_faces = np.r_[vf, vf[:, ::-1]].ravel().tolist()  # both windings
        self._strip_body = -1
        self._textures = 0

    # -- state -------------------------------------------------------------------------------
    def sim_nodes(self) -> np.ndarray:
        """(V, 3) m, strip frame: the flex's vertices in `strip_grid` order."""
        return self.cloth.nodes()

    def midline(self) -> np.ndarray:
        """(241, 3) label points, strip frame, m: the middle row at even spacing of the rest grid."""
        na = self.nodes_shape[0]
        mid = self.cloth.nodes()[self.sim_mid]
        u = np.linspace(0, na - 1, self.visual_shape[0])
        i = np.minimum(u.astype(int), na - 2)
        t = (u - i)[:, None]
        return mid[i] * (1 - t) + mid[i + 1] * t

    def visual_vertices(self) -> np.ndarray:
        """(241 * across, 3) m: the drawn mesh's vertices (`strip_grid` order of ``visual_nodes``)."""
        return resample_grid(self.cloth.nodes(), self.nodes_shape, self.visual_shape)

    def grip_position(self) -> np.ndarray:
        """(3,) m: the moving end's vertices' mean."""
        return self.cloth.nodes()[self.moving].mean(axis=0)

    def fixed_end_force(self) -> np.ndarray:
        """(3,) N, strip frame: the force that kept the fixed end in place over the last frame
        (mean over its steps; x negative when the strip pulls the end towards +x)."""
        return self._force.copy()

    # -- motion ------------------------------------------------------------------------------
    def advance(self, start: np.ndarray, end: np.ndarray) -> float:
        """Simulate one frame, moving the grasped end from ``start`` to ``end`` (m, path points)
        at constant velocity over ``sim.steps_per_frame`` steps; returns the tracking error (m)
        at the frame's end (the grasp is kinematic: rounding only)."""
        n = int(self.cfg.sim.steps_per_frame)
        cl, dt = self.cloth, float(self.cfg.sim.dt)
        d = cl.data
        fixed_dofs = cl.didx[self.fixed]
        start, end = np.asarray(start, float), np.asarray(end, float)
        rest_fixed, rest_moving = self.rest[self.fixed], self.rest[self.moving]
        force = np.zeros(3)
        for s in range(1, n + 1):
            target = np.r_[rest_fixed, rest_moving + (start + (end - start) * s / n - self.grasp)]
            cl.drive(target, dt)
            force -= (self._fixed_mass[:, None] * d.qacc[fixed_dofs]).sum(axis=0)
        self._force = force / n
        return float(np.linalg.norm(self.grip_position() - (end + self.grip_offset)))

    # -- rendering ---------------------------------------------------------------------------
    def render(self, pose: np.ndarray, intr, fd) -> tuple[np.ndarray, np.ndarray]:
        """Albedo (H, W, 3) uint8 and z-depth (H, W) m of one frame (far where nothing is
        seen): the strip's current mesh and the table with the frame's textures."""
        pb, cid = self.pb, self.cid
        if self._strip_body >= 0:
            pb.removeBody(self._strip_body, physicsClientId=cid)
        vis = pb.createVisualShape(pb.GEOM_MESH, vertices=self.visual_vertices().tolist(), indices=self._vis_faces,
                                   uvs=self._vis_uv, physicsClientId=cid)  # fmt: skip
        self._strip_body = pb.createMultiBody(0, -1, vis, physicsClientId=cid)
        k = self._textures
        self._textures += 1
        apply_texture(self, self._strip_body, fd.strip_texture, f"s{k}")
        apply_texture(self, self.table, fd.table_texture, f"t{k}")
        cam = self.cfg.camera
        return camera_image(self, pose, intr, cam.near, cam.far)
