"""The simulated unfolding scene (thesis 7.2, replayed): a garment of `synth.replay.garments` laid
flat on a table, folded by scripted pick and place, observed by RGB-D cameras, manipulated
by a point gripper along the paths of `pipelines.paths`.

World frame = table frame: the table top is z = 0, z up, metres, the garment centred at the
origin. Cameras follow OpenCV axes; ``world_from_camera`` poses.

Grasping. A gripper is a small dynamic body, without collisions, driven by velocity along a
path; the garment nodes it holds are anchored to it (`createSoftBodyAnchor`) and released by
removing the anchors (`removeConstraint`). The scripted folds grasp a band of nodes along
the flap's far side (a person folding with both hands); the unfolding action grasps the top
layer within ``grip_radius`` of the pick point (the thesis's gripper, approaching from above
and closing on the upper layers only).

Ground truth, from the simulation mesh's triangles rasterised in the top view:
``coverage`` (visible area / flat area) and a layer-count map (how many triangles cover
each cell), which defines the true silhouette and the true folded (multi-layer) region.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipelines import paths
from pipelines.geometry import backproject, look_at_pose
from synth.flex import EngineChoice
from synth.replay.garments import Garment
from synth.world import ClothWorld, PhysicsFailure


@dataclass(frozen=True)
class SceneConfig(EngineChoice):
    """Physics and sensing of the unfolding scene. Mass-spring cloth as in the strip scene
    (stiffness x dt^2 / node mass stays near 2: 1/480 s, see the strip scene's findings)."""

    dt: float = 1.0 / 480.0
    mass_per_m2: float = 0.45  # kg/m^2 (a light cotton garment is 0.15-0.3 kg)
    stiffness: float = 120.0  # springElasticStiffness
    bending: float = 0.4
    bending_springs: bool = True
    damping: float = 0.1
    friction: float = 0.8  # cloth
    table_friction: float = 0.8
    collision_margin: float = 0.004  # m
    max_edge: float = 0.05  # m, mesh edge length
    self_collision: bool = True
    face_contact: bool = True
    speed: float = 0.25  # m/s of the gripper along its path
    settle_s: float = 1.0
    grip_radius: float = 0.04  # m, the unfolding gripper's catch (one or two mesh nodes at 5 cm edges)
    fold_clearance: float = 1.0  # x the mesh edge at the line: nodes this close to the fold line are not held
    crease_edge: float = 0.0  # m; > 0: the garment meshed this fine within crease_band of its scripted folds' lines
    crease_band: float = 0.02  # m
    hinge_height: float = 2.0  # x collision_margin above the table
    path_height: float = 0.12  # m, rectangular / trapezoidal paths, and the fold's lift
    image_size: tuple[int, int] = (640, 480)
    fov_deg: float = 50.0  # vertical
    camera_height: float = 1.45  # m, the bird's-eye camera
    scan_views: int = 4  # per circle around the garment, for the 3D variant
    scan_inclination_deg: tuple[float, float] = (60.0, 30.0)  # from the table normal (thesis 7.2.2)
    scan_distance: float = 1.1  # m from the garment centre
    depth_noise: float = 0.001  # m, std of the simulated sensor's depth noise
    table_colour: tuple[int, int, int] = (235, 235, 230)
    table_half_extents: tuple[float, float] = (1.0, 0.8)
    max_coordinate: float = 3.0
    def __post_init__(self):
        super().__post_init__()
        if not 0.0 <= self.crease_edge <= self.max_edge:
            raise ValueError(f"crease_edge must be 0 (off) or in (0, max_edge = {self.max_edge}] m, got {self.crease_edge!r}")
        if self.crease_band < 0:
            raise ValueError(f"crease_band must be >= 0 m, got {self.crease_band!r}")

    @property
    def step_dt(self) -> float:
        return self.flex_dt if self.engine == "mujoco" else self.dt

    @property
    def crease_clearance(self) -> float:
        """m: how far beyond the fold line a scripted fold starts holding nodes (one mesh edge
        there: `fold_clearance` x the crease's edge where the mesh is refined, else the mesh's)."""
        return self.fold_clearance * (self.crease_edge or self.max_edge)


def flap_line(points: np.ndarray, normal_deg: float, flap: float) -> tuple[np.ndarray, float]:
    """The scripted fold's line over ``points`` (N, 2+) m: its unit normal (2,) at ``normal_deg``
    and offset s (normal . p = s) such that the share ``flap`` of the points' extent along the
    normal lies beyond it."""
    nrm = np.array([np.cos(np.radians(normal_deg)), np.sin(np.radians(normal_deg))])
    s = np.asarray(points)[:, :2] @ nrm
    return nrm, float(s.max() - flap * (s.max() - s.min()))


def _reflect(p: np.ndarray, lines: list[tuple[np.ndarray, float]]) -> np.ndarray:
    """Points (N, 2) through ideal folds, in order: whatever lies beyond a line is reflected about it."""
    p = np.array(p, float)
    for nrm, s in lines:
        d = p @ nrm - s
        p[d > 0] -= 2 * d[d > 0, None] * nrm
    return p


def ideal_folds(vertices: np.ndarray, folds: list[tuple[float, float]]) -> list[tuple[np.ndarray, float]]:
    """The lines (unit normal (2,), offset m) of the scripted ``folds`` ((normal_deg, flap) in
    order, as `UnfoldWorld.fold`) folded ideally on the flat garment of ``vertices`` (V, 2) m
    (garment frame = world frame on the table): each flap reflected about its line. The simulated
    fold's line comes from the settled cloth: a first fold's lies within a few mm of this one,
    later ones further (the crease loop takes some of the flap)."""
    lines: list[tuple[np.ndarray, float]] = []
    placed = np.asarray(vertices, float)[:, :2]
    for normal_deg, flap in folds:
        lines.append(flap_line(placed, normal_deg, flap))
        placed = _reflect(placed, lines[-1:])
    return lines


def crease_distance(vertices: np.ndarray, folds: list[tuple[float, float]]):
    """Where the scripted ``folds`` put their creases on the flat garment (`ideal_folds`): a
    function of (N, 2) garment points -> (N,) m, the distance along each fold's normal in the
    garment as folded before it, to the nearest crease; the refinement field of
    `synth.replay.garments.refine_near`."""
    lines = ideal_folds(vertices, folds)

    def distance(points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, float)[:, :2]
        out = np.full(len(p), np.inf)
        for k, (nrm, s) in enumerate(lines):
            out = np.minimum(out, np.abs(_reflect(p, lines[:k]) @ nrm - s))
        return out

    return distance


def _fold_record(normal_deg: float, flap: float, line_s: float, held: np.ndarray) -> dict:
    return {"normal_deg": float(normal_deg), "flap": float(flap), "line_offset_m": float(line_s), "held_nodes": int(len(held)),
            "flap_nodes": held}  # fmt: skip


def make_world(garment: Garment, cfg: SceneConfig = SceneConfig()) -> UnfoldWorld:
    """The unfolding world of ``cfg.engine``."""
    return FlexUnfoldWorld(garment, cfg) if cfg.engine == "mujoco" else UnfoldWorld(garment, cfg)


class UnfoldWorld(ClothWorld):
    """One garment on the table in a fresh PyBullet connection (files in a private temp dir);
    ``cfg`` must say engine "pybullet" (default: `SceneConfig` with it)."""

    def __init__(self, garment: Garment, cfg: SceneConfig | None = None):
        cfg = SceneConfig(engine="pybullet") if cfg is None else cfg
        if cfg.engine != "pybullet":
            raise ValueError(f"UnfoldWorld needs engine 'pybullet', got {cfg.engine!r} (make_world picks the world of the engine)")
        super().__init__(cfg, "laundrylab-unfold-")
        pb, c, self.garment = self.pb, self.cid, garment
        hx, hy = cfg.table_half_extents
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[hx, hy, 0.02], physicsClientId=c)
        rgba = [v / 255 for v in cfg.table_colour] + [1]
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[hx, hy, 0.02], rgbaColor=rgba, physicsClientId=c)
        self.table = pb.createMultiBody(0, col, vis, basePosition=[0, 0, -0.02], physicsClientId=c)
        pb.changeDynamics(self.table, -1, lateralFriction=cfg.table_friction, physicsClientId=c)

        v2, tris = garment.vertices, garment.triangles
        z = cfg.collision_margin * 1.05
        obj = self.tmp / "garment.obj"
        lines = [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y in v2]
        lines += [f"f {a + 1} {b + 1} {d + 1}" for a, b, d in tris]
        obj.write_text("\n".join(lines) + "\n")
        self.cloth = pb.loadSoftBody(
            str(obj),
            basePosition=[0, 0, 0],
            mass=cfg.mass_per_m2 * garment.area,
            useNeoHookean=0,
            useMassSpring=1,
            useBendingSprings=int(cfg.bending_springs),
            springElasticStiffness=cfg.stiffness,
            springDampingStiffness=cfg.damping,
            springDampingAllDirections=1,
            springBendingStiffness=cfg.bending,
            useSelfCollision=int(cfg.self_collision),
            frictionCoeff=cfg.friction,
            collisionMargin=cfg.collision_margin,
            useFaceContact=int(cfg.face_contact),
            physicsClientId=c,
        )
        rgb = [v / 255 for v in garment.colour] + [1]
        pb.changeVisualShape(self.cloth, -1, rgbaColor=rgb, flags=pb.VISUAL_SHAPE_DOUBLE_SIDED, physicsClientId=c)
        nodes = self.nodes()
        if nodes.shape[0] != len(v2) or np.abs(nodes[:, :2] - v2).max() > 1e-5:
            raise RuntimeError("PyBullet reordered the garment's nodes; the ground truth would be wrong")
        self.triangles = tris

    # -- state -----------------------------------------------------------------------------
    def nodes(self) -> np.ndarray:
        """(V, 3) node positions, world frame, m."""
        pb = self.pb
        return np.asarray(pb.getMeshData(self.cloth, -1, flags=pb.MESH_DATA_SIMULATION_MESH, physicsClientId=self.cid)[1], float)

    def step(self, n: int) -> None:
        for _ in range(n):
            self.pb.stepSimulation(physicsClientId=self.cid)
        self.time += n * self.cfg.dt
        self.check()

    def check(self) -> None:
        x = self.nodes()
        if not np.all(np.isfinite(x)) or np.abs(x).max() > self.cfg.max_coordinate:
            raise PhysicsFailure("explosion", f"max |coordinate| {np.nanmax(np.abs(x)):.3g} m")
        if x[:, 2].min() < -0.02:
            raise PhysicsFailure("through_table", f"cloth passed through the table (min z {x[:, 2].min():.3f} m)")

    def settle(self, seconds: float | None = None) -> None:
        self.step(int(round((self.cfg.settle_s if seconds is None else seconds) / self.cfg.step_dt)))

    # -- manipulation ----------------------------------------------------------------------
    def move(self, held: np.ndarray, path: np.ndarray) -> float:
        """Hold nodes ``held`` (indices) on a gripper that follows the (M, 3) world ``path``
        (m) at ``cfg.speed``, then release and settle. Returns the largest tracking error (m)."""
        pb, c, cfg = self.pb, self.cid, self.cfg
        start = self.nodes()[held].mean(axis=0)
        offset = start - path[0]
        shape = pb.createCollisionShape(pb.GEOM_SPHERE, radius=0.005, physicsClientId=c)
        grip = pb.createMultiBody(0.05, shape, -1, basePosition=start.tolist(), physicsClientId=c)
        pb.setCollisionFilterGroupMask(grip, -1, 0, 0, physicsClientId=c)
        anchors = [pb.createSoftBodyAnchor(self.cloth, int(k), grip, -1, physicsClientId=c) for k in held]
        n = max(int(np.ceil(paths.length(path) / (cfg.speed * cfg.dt))), 2)
        targets = paths.resample(path, n) + offset
        err = 0.0
        for k in range(1, n):
            pos = np.asarray(pb.getBasePositionAndOrientation(grip, physicsClientId=c)[0])
            err = max(err, float(np.linalg.norm(pos - targets[k - 1])))
            pb.resetBaseVelocity(grip, ((targets[k] - pos) / cfg.dt).tolist(), [0, 0, 0], physicsClientId=c)
            pb.stepSimulation(physicsClientId=c)
        self.time += n * cfg.dt
        pb.resetBaseVelocity(grip, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        self.step(int(0.1 / cfg.dt))
        for a in anchors:
            pb.removeConstraint(a, physicsClientId=c)
        pb.removeBody(grip, physicsClientId=c)
        self.check()
        self.settle()
        return err

    def grasp_top(self, point: np.ndarray) -> np.ndarray:
        """Indices of the nodes the unfolding gripper closes on at ``point`` (world, m): within
        ``grip_radius`` horizontally and in the upper layer (no more than one margin below the
        highest node there). Falls back to the nearest node horizontally."""
        x = self.nodes()
        d = np.linalg.norm(x[:, :2] - point[:2], axis=1)
        near = d <= self.cfg.grip_radius
        if not near.any():
            return np.array([int(np.argmin(d))])
        ztop = x[near, 2].max()
        return np.flatnonzero(near & (x[:, 2] >= ztop - 1.5 * self.cfg.thickness))

    def fold(self, normal_deg: float, flap: float, duration: float = 2.0) -> dict:
        """Scripted fold (a person's, before a trial): the line at ``normal_deg`` whose flap
        holds the share ``flap`` (0-0.5) of the garment's current extent along the normal. Every
        node of the flap (all layers) beyond one mesh edge from the line is held and the flap
        is turned over the line like a page, about a hinge two collision margins above the
        table, in ``duration`` s; then released and settled. Carrying the flap by its far side
        only (one or a few nodes, a corner) piled it up in a crumpled heap here, as did lowering
        it straight down. Returns the fold line (world x, y: ``normal`` . p = ``line_offset_m``)
        and what was held (``flap_nodes``: the node indices turned over)."""
        cfg = self.cfg
        x = self.nodes()
        nrm, line_s = flap_line(x, normal_deg, flap)
        held = np.flatnonzero(x[:, :2] @ nrm > line_s + cfg.crease_clearance)
        if len(held) == 0:
            raise ValueError(f"no node beyond the fold line (flap {flap})")
        axis = np.array([-nrm[1], nrm[0], 0.0])
        centre = x[held].mean(axis=0)
        # the turn maps height z to 2 h - z: with the hinge h above every node, the mirrored flap
        # lands above all the cloth (a hinge 2 margins above the table sent a flap that already
        # held raised cloth through the table in 53 of 85 two-fold trials)
        h = max(cfg.hinge_height * cfg.thickness, float(x[:, 2].max()) + cfg.hinge_height * cfg.thickness)
        hinge = np.r_[centre[:2] - (centre[:2] @ nrm - line_s) * nrm, h]
        return self._turn(held, hinge, axis, duration, normal_deg, flap, line_s)

    def _turn(self, held, hinge, axis, duration, normal_deg, flap, line_s) -> dict:
        pb, c, cfg = self.pb, self.cid, self.cfg
        # heavy, with a large inertia: the anchors' pull must not spin it between velocity resets
        shape = pb.createCollisionShape(pb.GEOM_SPHERE, radius=0.3, physicsClientId=c)
        body = pb.createMultiBody(20.0, shape, -1, basePosition=hinge.tolist(), physicsClientId=c)
        pb.setCollisionFilterGroupMask(body, -1, 0, 0, physicsClientId=c)
        pb.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=c)
        anchors = [pb.createSoftBodyAnchor(self.cloth, int(k), body, -1, physicsClientId=c) for k in held]
        n = max(int(round(duration / cfg.dt)), 2)
        omega = (-np.pi / duration) * axis  # turns +nrm over towards -nrm, through +z
        for _ in range(n):
            pos = np.asarray(pb.getBasePositionAndOrientation(body, physicsClientId=c)[0])
            pb.resetBaseVelocity(body, ((hinge - pos) / cfg.dt).tolist(), omega.tolist(), physicsClientId=c)
            pb.stepSimulation(physicsClientId=c)
        self.time += n * cfg.dt
        pb.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        for a in anchors:
            pb.removeConstraint(a, physicsClientId=c)
        pb.removeBody(body, physicsClientId=c)
        self.check()
        self.settle()
        return _fold_record(normal_deg, flap, line_s, held)

    def unfold_action(self, pick: np.ndarray, place: np.ndarray, path_type: str = "circular") -> dict:
        """The robot's action: grasp the top layer at ``pick``, move along the chosen path
        (rectangular, trapezoidal or circular) to ``place`` (world, m), release."""
        held = self.grasp_top(pick)
        p0 = self.nodes()[held].mean(axis=0)
        p1 = np.array([place[0], place[1], p0[2]])
        if np.linalg.norm(p1[:2] - p0[:2]) < 1e-3:
            return {"held_nodes": int(len(held)), "tracking_error_m": 0.0, "skipped": "pick and place coincide"}
        h = self.cfg.path_height
        if path_type == "rectangular":
            path = paths.rectangular(p0, p1, h)
        elif path_type == "trapezoidal":
            # legs at 60 degrees; over a drag shorter than their two runs the path is lowered
            # until they fit (90% of the drag), instead of refusing the move
            a = np.radians(60)
            h = min(h, 0.45 * float(np.linalg.norm(p1[:2] - p0[:2])) * np.tan(a))
            path = paths.trapezoidal(p0, p1, h, a, a)
        elif path_type == "circular":
            path = paths.circular(p0, p1)
        else:
            raise ValueError(f"path_type must be rectangular, trapezoidal or circular, got {path_type!r}")
        err = self.move(held, path)
        return {"held_nodes": int(len(held)), "tracking_error_m": err}

    # -- ground truth ----------------------------------------------------------------------
    def layer_map(self, world_from_map: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        """(H, W) int: how many of the garment's triangles contain each map cell's centre (top
        view), for a map whose (col, row, 1) pixel centres map to world (x, y, 1) by the 3x3
        ``world_from_map``. Point-in-triangle at the centres, so shared edges count once."""
        map_from_world = np.linalg.inv(world_from_map)
        x = self.nodes()
        uv = (np.c_[x[:, :2], np.ones(len(x))] @ map_from_world.T)[:, :2]
        out = np.zeros(shape, np.int32)
        H, W = shape
        for a, b, c in self.triangles:
            pa, pb_, pc = uv[a], uv[b], uv[c]
            lo = np.maximum(np.floor(np.minimum(np.minimum(pa, pb_), pc)).astype(int), 0)
            hi = np.minimum(np.ceil(np.maximum(np.maximum(pa, pb_), pc)).astype(int), [W - 1, H - 1])
            if (hi < lo).any():
                continue
            cc, rr = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
            p = np.stack([cc, rr], axis=-1).astype(float)
            d = (pb_[0] - pa[0]) * (pc[1] - pa[1]) - (pc[0] - pa[0]) * (pb_[1] - pa[1])
            if abs(d) < 1e-12:
                continue
            l1 = ((pb_[1] - pc[1]) * (p[..., 0] - pc[0]) + (pc[0] - pb_[0]) * (p[..., 1] - pc[1])) / d
            l2 = ((pc[1] - pa[1]) * (p[..., 0] - pc[0]) + (pa[0] - pc[0]) * (p[..., 1] - pc[1])) / d
            inside = (l1 >= 0) & (l2 >= 0) & (l1 + l2 < 1)  # half-open: a shared edge belongs to one side
            out[lo[1] : hi[1] + 1, lo[0] : hi[0] + 1] += inside
        return out

    def coverage(self, resolution: float = 0.0025) -> float:
        """Visible (top-view) area of the garment over its flat area."""
        x = self.nodes()
        lo = x[:, :2].min(axis=0) - 0.02
        hi = x[:, :2].max(axis=0) + 0.02
        shape = tuple((np.ceil((hi - lo) / resolution).astype(int) + 1)[::-1].tolist())
        T = np.array([[resolution, 0, lo[0] + resolution / 2], [0, resolution, lo[1] + resolution / 2], [0, 0, 1.0]])
        covered = self.layer_map(T, shape) > 0
        return float(covered.sum() * resolution**2 / self.garment.area)

    # -- sensing ---------------------------------------------------------------------------
    def render(self, world_from_camera: np.ndarray, rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
        """RGB (H, W, 3) uint8 and depth (H, W) float32 m (z along the optical axis; 0 where
        nothing is seen), with the configured depth noise when ``rng`` is given."""
        rgb, depth, _ = self.render_raw(world_from_camera)
        if rng is not None and self.cfg.depth_noise > 0:
            seen = depth > 0
            depth[seen] += rng.normal(0.0, self.cfg.depth_noise, int(seen.sum()))
        return rgb, depth.astype(np.float32)

    def top_pose(self) -> np.ndarray:
        """The bird's-eye camera above the table centre, image x along world x."""
        T = np.eye(4)
        T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking down: camera z = -world z
        T[:3, 3] = [0, 0, self.cfg.camera_height]
        return T

    def scan_poses(self) -> list[np.ndarray]:
        """The views of the 3D scan: the bird's-eye view and ``scan_views`` views on each of two
        circles (inclinations from the table normal, thesis 7.2.2), all looking at the centre."""
        poses = [self.top_pose()]
        centre = np.zeros(3)
        for inc in self.cfg.scan_inclination_deg:
            for k in range(self.cfg.scan_views):
                az = 2 * np.pi * (k + 0.5 * (inc == self.cfg.scan_inclination_deg[1])) / self.cfg.scan_views
                r = self.cfg.scan_distance
                si, co = np.sin(np.radians(inc)), np.cos(np.radians(inc))
                eye = centre + r * np.array([si * np.cos(az), si * np.sin(az), co])
                poses.append(look_at_pose(eye, centre))
        return poses

    def scan(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """The fused cloud (N, 3) of every scan view, world frame, m (the thesis fused a circular
        scan with Kinect Fusion; the simulator knows the poses, so views are fused by them)."""
        intr = self.intrinsics()
        clouds = []
        for pose in self.scan_poses():
            _, depth = self.render(pose, rng)
            pts = backproject(depth, intr)[depth > 0]
            clouds.append(pts @ pose[:3, :3].T + pose[:3, 3])
        return np.concatenate(clouds).astype(np.float64)


def _rotate(p: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Points (N, 3) rotated by ``angle`` rad about the unit ``axis`` through the origin (Rodrigues)."""
    k = axis / np.linalg.norm(axis)
    c, s = np.cos(angle), np.sin(angle)
    return p * c + np.cross(k, p) * s + np.outer(p @ k, k) * (1 - c)


class FlexUnfoldWorld(UnfoldWorld):
    """The unfolding scene with the garment as MuJoCo flex cloth (`synth.flex.FlexCloth`, on a
    table plane at z = 0 with the table's friction; the table is unbounded for the cloth, a
    departure from the 2 x 1.6 m box that no trial reaches the edge of). PyBullet keeps the
    table and renders: before each render the garment is drawn as a rigid mesh of the flex's
    current vertices (both faces). Grasps are kinematic: held vertices follow the gripper's
    path exactly (PyBullet's anchors to a velocity-driven body track it to within a few mm)."""

    def __init__(self, garment: Garment, cfg: SceneConfig = SceneConfig()):
        from synth.flex import FlexCloth

        if cfg.engine != "mujoco":
            raise ValueError(f"FlexUnfoldWorld needs engine 'mujoco', got {cfg.engine!r}")
        ClothWorld.__init__(self, cfg, "laundrylab-unfold-")
        pb, c, self.garment = self.pb, self.cid, garment
        hx, hy = cfg.table_half_extents
        rgba = [v / 255 for v in cfg.table_colour] + [1]
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[hx, hy, 0.02], rgbaColor=rgba, physicsClientId=c)
        self.table = pb.createMultiBody(0, -1, vis, basePosition=[0, 0, -0.02], physicsClientId=c)
        fc = cfg.flex_config(cfg.friction, cfg.self_collision)
        table = (f'<geom name="table" type="plane" size="{hx:g} {hy:g} 0.01" condim="3" priority="1" '
                 f'friction="{cfg.table_friction:g} 0.005 0.0001"/>')  # fmt: skip
        rest = np.c_[garment.vertices, np.full(len(garment.vertices), cfg.flex_radius)]
        self.flex = FlexCloth(rest, garment.triangles, cfg.mass_per_m2 * garment.area, fc, scene=table)
        self.triangles = garment.triangles
        self.cloth = -1  # the render proxy's PyBullet body (rebuilt per render)
        self._drawn_at = None

    def nodes(self) -> np.ndarray:
        return self.flex.nodes()

    def step(self, n: int) -> None:
        self.flex.step(n)
        self.time = self.flex.time
        self.check()

    def _follow(self, held: np.ndarray, targets_at, duration: float, segments: int) -> None:
        """Held vertices through ``targets_at(u)`` (k, 3) for u in (0, 1], in ``segments`` equal
        straight pieces over ``duration`` s."""
        self.flex.hold(held)
        for k in range(1, segments + 1):
            self.flex.drive(targets_at(k / segments), duration / segments)
            self.check()
        self.time = self.flex.time

    def move(self, held: np.ndarray, path: np.ndarray) -> float:
        cfg = self.cfg
        start = self.nodes()[held]
        n = max(int(np.ceil(paths.length(path) / (cfg.speed * cfg.flex_dt))), 2)
        segments = max(2, n // 10)  # a piece every 10 steps (20 ms at 2 ms)
        pts = paths.resample(path, segments + 1)
        self._follow(held, lambda u: start + (pts[int(round(u * segments))] - pts[0]), n * cfg.flex_dt, segments)
        self.step(int(round(0.1 / cfg.flex_dt)))
        self.flex.release()
        self.settle()
        return 0.0

    def _turn(self, held, hinge, axis, duration, normal_deg, flap, line_s) -> dict:
        p0 = self.nodes()[held] - hinge
        # turns +nrm over towards -nrm through +z, as the PyBullet scene's omega = -(pi / T) axis
        self._follow(held, lambda u: hinge + _rotate(p0, axis, -np.pi * u), duration, 40)
        self.flex.release()
        self.settle()
        return _fold_record(normal_deg, flap, line_s, held)

    def render_raw(self, world_from_camera: np.ndarray, segmentation: bool = False):
        self._draw()
        return super().render_raw(world_from_camera, segmentation)

    def _draw(self) -> None:
        """Redraw the garment's render proxy when the cloth moved since the last render."""
        if self._drawn_at != self.flex.time or self.cloth < 0:
            self.cloth = self.draw_proxy(self.nodes(), self.triangles, self.cfg.flex_radius, self.garment.colour, self.cloth)
            self._drawn_at = self.flex.time
