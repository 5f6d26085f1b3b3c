"""The simulated ironing scene (thesis 7.3, replayed): an ironing board, a garment laid on it with
one or two soft wrinkles, a rigid iron on a force-controlled Cartesian arm with a wrist
force/torque sensor, and a scan fused from several views around the board.

World frame: the floor is z = 0, z up, metres; the board's long axis is x with its nose
towards +x; the board top is ``board_height`` above the floor. Cameras follow OpenCV axes
(``world_from_camera`` poses).

Wrinkles. The garment (a rectangular panel) is meshed flat and then given one or two ridges
in its rest shape: z = A exp(-d^2 / 2 sigma^2) along a segment (d the distance to it), tapered
to zero over ``taper`` beyond the segment's ends. The mass-spring cloth keeps the extra length
the ridge holds, so when laid on the board it stays as a soft wrinkle (bending springs hold
it up; measured here: a 2 cm ridge settles to about 1.8-2.2 cm and stays) - reproducible from
the seed, unlike pushing the cloth together.

Ground truth wrinkle region (scored by table 7.5): the garment surface more than
``gt_height`` (3 mm) above the flat garment, i.e. above the board top plus the cloth's
resting height (its collision margin). It is read per scan point from the noise-free render:
a pixel belongs to the garment by PyBullet's segmentation mask, and is a wrinkle point when
its noise-free height exceeds the threshold. The sensor noise is then added along each ray.

The iron. A sole (box) on three prismatic joints x, y, z, driven by joint forces that emulate
an impedance-controlled arm: F = k (q_cmd - q) - c q' + the links' weight, stiffness
``arm_stiffness_z`` in z (N/m) so that the thesis's force gain (K_f = 0.005 m/N per control
period) gives a loop gain K_f k = 1. The wrist is a fixed joint with PyBullet's joint
force/torque sensor; what the iron exerts on the surface is the sensor's reading minus the
sole's weight (a robot's gravity compensation), negative when pressing down
(`pipelines.iron.controller` convention). Measured limit (`IroningWorld.iron_path`'s
``sole_on_board_share``; docs/iron.md): pressed at 8 N as at 20 N, PyBullet's
rigid-vs-cloth contact lets the sole pass through the mass-spring cloth onto the board (the
nodes slide out from under it); the sensor then reads the board's force.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipelines.geometry import backproject, look_at_pose
from synth.flex import EngineChoice
from synth.replay.garments import hsv_to_rgb, mesh_outline
from synth.world import ClothWorld, PhysicsFailure

SOLES = ("box", "ellipsoid", "rounded")


@dataclass(frozen=True)
class IroningSceneConfig(EngineChoice):
    """Physics, geometry and sensing of the ironing scene (SI units)."""

    dt: float = 1.0 / 480.0
    iron_dt: float = 1.0 / 960.0  # while the iron moves: at 1/480 s the cloth exploded under it at ~6 N (exploratory)
    mass_per_m2: float = 0.45  # kg/m^2
    stiffness: float = 120.0
    bending: float = 0.4
    damping: float = 0.1
    friction: float = 0.8
    collision_margin: float = 0.004
    max_edge: float = 0.02  # m; finer meshes cost ~ nodes (866 nodes: ~4 s per simulated s here)
    settle_s: float = 1.0
    # the board
    board_height: float = 0.9
    board_length: float = 1.2
    board_width: float = 0.38
    nose_length: float = 0.35
    board_thickness: float = 0.03  # the board as rendered
    # the board's collision hull reaches this far below its top: a node pushed into a 3 cm slab
    # was pushed out of its bottom face (trial 4 of table 7.6: cloth draped over the edge fell
    # through the board and exploded when the time step went back to dt after a pass)
    board_collision_depth: float = 0.12
    # m below the top: a garment node deeper than the rendered board has gone through a real
    # board (a failure); shallower ones are the contact's penetration under the pressed sole,
    # which the deep hull pushes back up (1.1 cm seen at 20 N)
    board_tunnel_tolerance: float = 0.03
    board_colour: tuple[int, int, int] = (170, 180, 200)
    floor_colour: tuple[int, int, int] = (90, 85, 80)
    board_friction: float = 0.8
    # the garment panel and its wrinkles (uniform ranges)
    garment_width: tuple[float, float] = (0.40, 0.48)  # along the board, m
    garment_length: tuple[float, float] = (0.26, 0.32)  # across the board, m
    garment_x: float = -0.15  # centre on the board's wide part
    wrinkle_height: tuple[float, float] = (0.015, 0.025)
    wrinkle_sigma: tuple[float, float] = (0.015, 0.02)
    wrinkle_length: tuple[float, float] = (0.10, 0.16)
    taper: float = 0.04
    gt_height: float = 0.003  # m above the flat garment: the ground-truth wrinkle region
    # the iron and its arm
    sole_half_extents: tuple[float, float, float] = (0.07, 0.045, 0.015)
    iron_mass: float = 1.2
    sole_friction: float = 0.2
    arm_stiffness_z: float = 200.0  # N/m
    arm_stiffness_xy: float = 2000.0  # N/m
    control_hz: float = 60.0
    iron_timeout_s: float = 40.0
    # the scan
    image_size: tuple[int, int] = (640, 480)
    fov_deg: float = 50.0
    scan_views: int = 6
    scan_inclination_deg: float = 45.0
    scan_distance: float = 0.9
    depth_noise: float = 0.001
    voxel: float = 0.0025  # m, fusion resolution (the stand-in for the thesis's Kinect Fusion)
    max_coordinate: float = 5.0
    flex_edge: float = 0.025  # m, the garment mesh's edge with engine "mujoco" (max_edge is PyBullet's)
    # with "mujoco": at 2 ms the first pass of ironing trial 0 drove a vertex 11 cm into the
    # board; at 1 ms (contact time constant 2 ms) none went 2 mm below its top (docs/cloth.md)
    flex_dt: float = 0.001
    # with "mujoco": the sole's solid, "box", "ellipsoid" (the same half extents; its bottom
    # curves up to the edges) or "rounded" (the box with its four bottom edges rounded to the
    # radius of its half height: a flat bottom of (hx - hz) x (hy - hz) and a curved rim that a
    # ridge ahead slides under; the default: a box's rim ploughs the cloth ahead of it)
    flex_sole: str = "rounded"
    # with "mujoco", m: 0, the sole collides with the board itself; > 0, with a stop this high
    # above the board's top instead (the cloth's pressed thickness, what a real fabric's
    # compression stiffness does: MuJoCo's contacts of gram-light vertices let a 1.4 kg sole
    # squeeze into the 2-radius layer, and a sole below the layer's top ploughs it along; 4.5 mm
    # with the rounded sole moved the cloth 0.2 mm in the drag probe, 3-4 mm 27-37 mm: docs/cloth.md)
    flex_sole_stop: float = 0.0045
    # with "mujoco", s: 0 off; > 0, every this long during a pass the vertices under the sole
    # (within its outline, within one radius of its bottom) take their current shape as their
    # bending reference (`synth.flex.FlexCloth.set_bending_rest`: the hot sole heat-sets them)
    flex_heat_set: float = 0.0

    def __post_init__(self):
        super().__post_init__()
        if self.flex_sole not in SOLES:
            raise ValueError(f"flex_sole must be one of {SOLES}, got {self.flex_sole!r}")
        if not (0.0 <= self.flex_sole_stop <= 3 * self.flex_radius):
            raise ValueError(f"flex_sole_stop must be in [0, {3 * self.flex_radius:g}] m (at most half a layer above the "
                             f"cloth's thickness, where the sole still presses a ridge), got {self.flex_sole_stop!r}")  # fmt: skip
        if not (self.flex_heat_set >= 0.0):
            raise ValueError(f"flex_heat_set must be >= 0 s, got {self.flex_heat_set!r}")

    @property
    def surface_height(self) -> float:
        """m: the rendered top of the flat garment above the board: PyBullet renders the nodes'
        mid-surface, the MuJoCo proxy a shell one radius above it."""
        return 2 * self.flex_radius if self.engine == "mujoco" else self.collision_margin


@dataclass(frozen=True)
class Wrinkle:
    """A ridge in the garment's rest shape: ``centre`` (2,) m and ``angle`` rad in the garment
    frame, ``length`` m of the crest, ``height`` A m, ``sigma`` m."""

    centre: tuple[float, float]
    angle: float
    length: float
    height: float
    sigma: float

    def profile(self, xy: np.ndarray, taper: float) -> np.ndarray:
        d = np.array([np.cos(self.angle), np.sin(self.angle)])
        rel = xy - np.asarray(self.centre)
        along = rel @ d
        across = rel @ np.array([-d[1], d[0]])
        beyond = np.maximum(np.abs(along) - self.length / 2, 0.0)
        return self.height * np.exp(-(across**2) / (2 * self.sigma**2)) * np.clip(1 - beyond / taper, 0, 1)


@dataclass(frozen=True)
class IroningTrial:
    """What a seed draws: the panel's size (m), colour (RGB) and wrinkles."""

    width: float
    length: float
    colour: tuple[int, int, int]
    wrinkles: tuple[Wrinkle, ...] = field(default_factory=tuple)


def draw_trial(rng: np.random.Generator, wrinkles: int, cfg: IroningSceneConfig = IroningSceneConfig()) -> IroningTrial:
    """A random panel with ``wrinkles`` (0, 1 or 2) ridges that fit inside it, not crossing."""
    if wrinkles not in (0, 1, 2):
        raise ValueError(f"wrinkles must be 0, 1 or 2, got {wrinkles}")
    w = float(rng.uniform(*cfg.garment_width))
    length = float(rng.uniform(*cfg.garment_length))
    hsv = np.array([rng.integers(0, 180), rng.integers(120, 220), rng.integers(110, 220)])
    colour = tuple(int(v) for v in hsv_to_rgb(hsv))
    out: list[Wrinkle] = []
    for k in range(wrinkles):
        # the free orientation (along or across the panel) is drawn for two wrinkles too, which
        # then lie across it: dropping the draw would change every recorded trial's stream
        ang = float(rng.uniform(-0.5, 0.5) + (np.pi / 2 if rng.random() < 0.5 else 0.0))
        if wrinkles == 2:  # one on each half of the panel along its width, both across it
            cx = (-0.25 if k == 0 else 0.25) * w + float(rng.uniform(-0.03, 0.03))
            ang = float(np.pi / 2 + rng.uniform(-0.4, 0.4))
        else:
            cx = float(rng.uniform(-0.1, 0.1) * w)
        cy = float(rng.uniform(-0.1, 0.1) * length)
        out.append(Wrinkle((cx, cy), ang, float(rng.uniform(*cfg.wrinkle_length)), float(rng.uniform(*cfg.wrinkle_height)),
                           float(rng.uniform(*cfg.wrinkle_sigma))))  # fmt: skip
    return IroningTrial(w, length, colour, tuple(out))


@dataclass
class Scan:
    """A fused scan: ``points`` (N, 3) m world frame (with sensor noise), ``colors`` (N, 3)
    uint8, ``garment`` (N,) bool (the pixel saw the garment), ``wrinkle`` (N,) bool (the
    ground-truth wrinkle region, see the module docstring), ``height`` (N,) m of the
    noise-free point above the board top."""

    points: np.ndarray
    colors: np.ndarray
    garment: np.ndarray
    wrinkle: np.ndarray
    height: np.ndarray


class IroningWorld(ClothWorld):
    """One ironing scene in a fresh PyBullet connection (files in a private temp dir); ``cfg``
    must say engine "pybullet" (default: `IroningSceneConfig` with it)."""

    def __init__(self, trial: IroningTrial, cfg: IroningSceneConfig | None = None):
        cfg = IroningSceneConfig(engine="pybullet") if cfg is None else cfg
        if cfg.engine != "pybullet":
            raise ValueError(f"IroningWorld needs engine 'pybullet', got {cfg.engine!r} (make_world picks the world of the engine)")
        super().__init__(cfg, "laundrylab-iron-")
        pb, c, self.trial = self.pb, self.cid, trial
        floor_col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[3, 3, 0.05], physicsClientId=c)
        floor_vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[3, 3, 0.05], rgbaColor=_rgba(cfg.floor_colour), physicsClientId=c)
        self.floor = pb.createMultiBody(0, floor_col, floor_vis, basePosition=[0, 0, -0.05], physicsClientId=c)
        self._build_board()
        self._build_garment()
        self._build_iron()

    # -- construction ------------------------------------------------------------------------
    def board_outline(self) -> np.ndarray:
        """(K, 2) convex outline of the board top (m, world x, y), counter-clockwise: a
        rectangle whose +x end narrows over ``nose_length`` to the nose, a superellipse
        |x / L|^p + |y / W|^p = 1 with p = 1.5 (convex, pointed but rounded)."""
        c = self.cfg
        x0, x1 = -c.board_length / 2, c.board_length / 2 - c.nose_length
        hw, p = c.board_width / 2, 1.5
        s = np.linspace(0.0, 1.0, 17)
        half = hw * (1 - s**p) ** (1 / p)
        lower = [(x1 + si * c.nose_length, -h) for si, h in zip(s[:-1], half[:-1])]
        upper = [(x1 + si * c.nose_length, h) for si, h in zip(s[::-1][1:], half[::-1][1:])]
        return np.asarray([(x0, -hw), *lower, (x1 + c.nose_length, 0.0), *upper, (x0, hw)])

    def _build_board(self) -> None:
        pb, c, cfg = self.pb, self.cid, self.cfg
        hull, slab = self._board_obj(cfg.board_collision_depth), self._board_obj(cfg.board_thickness)
        col = pb.createCollisionShape(pb.GEOM_MESH, fileName=str(hull), physicsClientId=c)  # convex hull
        vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(slab), rgbaColor=_rgba(cfg.board_colour), physicsClientId=c)
        self.board = pb.createMultiBody(0, col, vis, physicsClientId=c)
        pb.changeDynamics(self.board, -1, lateralFriction=cfg.board_friction, physicsClientId=c)
        # crossed legs (the vertical-ish planes the segmentation drops), 2 cm thick
        self.legs = []
        h = cfg.board_height - cfg.board_thickness  # legs up to the rendered board
        for sign in (-1, 1):
            half = [0.015, cfg.board_width * 0.4, np.hypot(h, 0.5 * h) / 2]
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
            vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=[0.5, 0.5, 0.55, 1], physicsClientId=c)
            orn = pb.getQuaternionFromEuler([0, sign * np.arctan2(0.5 * h, h), 0])
            self.legs.append(pb.createMultiBody(0, col, vis, basePosition=[-0.1, 0, h / 2], baseOrientation=orn, physicsClientId=c))

    def _board_obj(self, depth: float):
        """An OBJ file of the board top's outline extruded ``depth`` m downwards."""
        poly, top = self.board_outline(), self.cfg.board_height
        n = len(poly)
        verts = [(x, y, top) for x, y in poly] + [(x, y, top - depth) for x, y in poly]
        faces = [(0, k, k + 1) for k in range(1, n - 1)] + [(n, n + k + 1, n + k) for k in range(1, n - 1)]
        faces += [f for k in range(n) for f in ((k, n + k, n + (k + 1) % n), (k, n + (k + 1) % n, (k + 1) % n))]
        obj = self.tmp / f"board_{depth * 1000:.0f}mm.obj"
        text = "".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in verts)
        obj.write_text(text + "".join(f"f {a + 1} {b + 1} {d + 1}\n" for a, b, d in faces))
        return obj

    def _panel(self, edge: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The trial's panel meshed at ``edge`` m: (V, 2) vertices and (T, 3) triangles in the
        garment frame, and (V,) m the wrinkles' heights of its rest shape."""
        w, length = self.trial.width, self.trial.length
        poly = np.array([[-w / 2, -length / 2], [w / 2, -length / 2], [w / 2, length / 2], [-w / 2, length / 2]])
        v2, tris = mesh_outline(poly, edge)
        z = np.zeros(len(v2))
        for wr in self.trial.wrinkles:
            z = np.maximum(z, wr.profile(v2, self.cfg.taper))
        return v2, tris, z

    def _build_garment(self) -> None:
        pb, c, cfg, t = self.pb, self.cid, self.cfg, self.trial
        w, length = t.width, t.length
        v2, tris, z = self._panel(cfg.max_edge)
        self.rest = np.c_[v2, z]
        base = cfg.board_height + 1.05 * cfg.collision_margin
        obj = self.tmp / "garment.obj"
        obj.write_text(
            "".join(f"v {x + cfg.garment_x:.7f} {y:.7f} {base + zz:.7f}\n" for (x, y), zz in zip(v2, z))
            + "".join(f"f {a + 1} {b + 1} {d + 1}\n" for a, b, d in tris)
        )
        self.cloth = pb.loadSoftBody(
            str(obj), basePosition=[0, 0, 0], mass=cfg.mass_per_m2 * w * length, useNeoHookean=0, useMassSpring=1,
            useBendingSprings=1, springElasticStiffness=cfg.stiffness, springDampingStiffness=cfg.damping,
            springDampingAllDirections=1, springBendingStiffness=cfg.bending, useSelfCollision=0,
            frictionCoeff=cfg.friction, collisionMargin=cfg.collision_margin, useFaceContact=1, physicsClientId=c,
        )  # fmt: skip
        pb.changeVisualShape(self.cloth, -1, rgbaColor=_rgba(t.colour), flags=pb.VISUAL_SHAPE_DOUBLE_SIDED, physicsClientId=c)
        self.triangles = tris
        if len(self.nodes()) != len(v2):
            raise RuntimeError("PyBullet changed the garment's node count")

    def _build_iron(self) -> None:
        pb, c, cfg = self.pb, self.cid, self.cfg
        sole = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=list(cfg.sole_half_extents), physicsClientId=c)
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=list(cfg.sole_half_extents), rgbaColor=[0.9, 0.9, 0.9, 1], physicsClientId=c)
        self.park = np.array([cfg.garment_x, 0.0, cfg.board_height + 0.12])  # the sole's centre at q = 0
        self.carriage = 0.2  # kg per prismatic link
        self.iron = pb.createMultiBody(
            0, -1, -1, basePosition=self.park.tolist(),
            linkMasses=[self.carriage] * 3 + [cfg.iron_mass], linkCollisionShapeIndices=[-1, -1, -1, sole],
            linkVisualShapeIndices=[-1, -1, -1, vis], linkPositions=[[0, 0, 0]] * 4, linkOrientations=[[0, 0, 0, 1]] * 4,
            linkInertialFramePositions=[[0, 0, 0]] * 4, linkInertialFrameOrientations=[[0, 0, 0, 1]] * 4,
            linkParentIndices=[0, 1, 2, 3], linkJointTypes=[pb.JOINT_PRISMATIC] * 3 + [pb.JOINT_FIXED],
            linkJointAxis=[[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1]], physicsClientId=c,
        )  # fmt: skip
        pb.changeDynamics(self.iron, 3, lateralFriction=cfg.sole_friction, physicsClientId=c)
        for j in range(3):
            pb.setJointMotorControl2(self.iron, j, pb.VELOCITY_CONTROL, force=0, physicsClientId=c)
        pb.enableJointForceTorqueSensor(self.iron, 3, True, physicsClientId=c)
        self.teleport(self.PARK)

    #: joint coordinates (m) of the parked iron: beside the board, out of the scan's views
    PARK = np.array([0.0, 1.5, 0.5])

    def teleport(self, q: np.ndarray) -> None:
        """Put the iron's joints at ``q`` (m) at rest, commanded to stay: the free-space moves
        between the park pose and the start of a path, which the thesis's robot planned and
        which touch nothing, are not simulated."""
        for j in range(3):
            self.pb.resetJointState(self.iron, j, float(q[j]), 0.0, physicsClientId=self.cid)
        self.command = np.asarray(q, float).copy()

    # -- state ---------------------------------------------------------------------------------
    def nodes(self) -> np.ndarray:
        """(V, 3) garment node positions, world frame, m."""
        pb = self.pb
        return np.asarray(pb.getMeshData(self.cloth, -1, flags=pb.MESH_DATA_SIMULATION_MESH, physicsClientId=self.cid)[1], float)

    def iron_position(self) -> np.ndarray:
        """(3,) m: the centre of the sole's bottom face, world frame."""
        q = np.array([s[0] for s in self.pb.getJointStates(self.iron, [0, 1, 2], physicsClientId=self.cid)])
        return self.park + q - [0, 0, self.cfg.sole_half_extents[2]]

    def iron_force(self) -> np.ndarray:
        """(3,) N the iron exerts on what it touches (wrist sensor minus the sole's weight);
        negative z when pressing down."""
        f = np.asarray(self.pb.getJointState(self.iron, 3, physicsClientId=self.cid)[2][:3], float)
        return np.array([f[0], f[1], f[2] - self.cfg.iron_mass * 9.81])

    def _arm_force(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """(3,) N on the x, y, z joints at joint positions ``q`` (m) and velocities ``qd`` (m/s):
        the emulated impedance arm, critically damped, plus the weight it carries in z."""
        cfg = self.cfg
        k = np.array([cfg.arm_stiffness_xy, cfg.arm_stiffness_xy, cfg.arm_stiffness_z])
        m = np.array([3, 2, 1]) * self.carriage + cfg.iron_mass  # mass each joint moves
        f = k * (self.command - q) - 2 * np.sqrt(k * m) * qd
        f[2] += (self.carriage + cfg.iron_mass) * 9.81
        return f

    def _arm_step(self) -> None:
        pb, c = self.pb, self.cid
        st = pb.getJointStates(self.iron, [0, 1, 2], physicsClientId=c)
        f = self._arm_force(np.array([s[0] for s in st]), np.array([s[1] for s in st]))
        pb.setJointMotorControlArray(self.iron, [0, 1, 2], pb.TORQUE_CONTROL, forces=f.tolist(), physicsClientId=c)

    def step(self, n: int, dt: float | None = None) -> None:
        for _ in range(n):
            self._arm_step()
            self.pb.stepSimulation(physicsClientId=self.cid)
        self.time += n * (self.cfg.dt if dt is None else dt)
        self.check()

    def check(self) -> None:
        """Raise `PhysicsFailure` on an explosion or a node through the board; records in
        ``depth_into_board`` (m) how far the deepest node within the board's outline lies below
        its top (negative: resting above it; -inf: none within the outline)."""
        x = self.nodes()
        if not np.all(np.isfinite(x)) or np.abs(x).max() > self.cfg.max_coordinate:
            raise PhysicsFailure("explosion", f"max |coordinate| {np.nanmax(np.abs(x)):.3g} m")
        depth, on = self.cfg.board_height - x[:, 2], self.on_board(x)
        self.depth_into_board = float(depth[on].max(initial=-np.inf))
        inside = self.through_board(x, on)
        if inside.any():
            raise PhysicsFailure("through_board", f"{int(inside.sum())} garment nodes inside the board, the deepest "
                                                  f"{depth[inside].max() * 100:.1f} cm below its top")  # fmt: skip

    def through_board(self, x: np.ndarray, on_board: np.ndarray | None = None) -> np.ndarray:
        """(V,) bool: the nodes ``x`` (V, 3) m that lie within the board's outline (``on_board``,
        computed when not given) deeper than ``board_tunnel_tolerance`` below its top and above
        its collision hull's bottom."""
        cfg = self.cfg
        depth = cfg.board_height - x[:, 2]
        on = self.on_board(x) if on_board is None else on_board
        return (depth > cfg.board_tunnel_tolerance) & (depth < cfg.board_collision_depth) & on

    def on_board(self, x: np.ndarray) -> np.ndarray:
        from matplotlib.path import Path as MplPath

        return MplPath(self.board_outline()).contains_points(x[:, :2])

    def off_board_share(self) -> float:
        """Share of the garment's nodes outside the board top's outline (x, y): the panel starts
        wholly on the board, so this grows when the iron drags it over an edge."""
        return float(1.0 - self.on_board(self.nodes()).mean())

    def settle(self, seconds: float | None = None) -> None:
        self.step(int(round((self.cfg.settle_s if seconds is None else seconds) / self.cfg.dt)))

    def wrinkle_height(self) -> float:
        """m: the highest garment node above the flat garment (board top + collision margin)."""
        return float(self.nodes()[:, 2].max() - self.cfg.board_height - self.cfg.thickness)

    # -- ironing -------------------------------------------------------------------------------
    def iron_path(self, controller) -> dict:
        """Run ``controller`` (a `pipelines.iron.IroningController` in this world frame) at
        ``control_hz`` until it is done or ``iron_timeout_s``: each period the controller reads
        the sole's position and the sensed force and returns a displacement of the commanded
        pose. Returns the force log and how often the sole went through the cloth to the board."""
        cfg = self.cfg
        dt = self._begin_pass()
        n_sub = max(1, int(round(1.0 / (cfg.control_hz * dt))))
        period = n_sub * dt
        start = np.asarray(controller.waypoints[0], float) + [0, 0, controller.config.approach_height]
        self.teleport(start + [0, 0, cfg.sole_half_extents[2]] - self.park)
        forces, board_touch, periods, deepest = [], 0, 0, -np.inf
        t_end = self.time + cfg.iron_timeout_s
        while controller.phase != "done" and self.time < t_end:
            f = self.iron_force()
            d = controller.step(self.iron_position(), f, period)
            self.command = self.command + d
            self.step(n_sub, dt)
            periods += 1
            if controller.phase == "follow":
                forces.append(float(f[2]))
                board_touch += self.sole_on_board()
                deepest = max(deepest, self.depth_into_board)  # recorded by the step's check
        self.teleport(self.PARK)
        self._end_pass()
        fz = np.asarray(forces)
        return {
            "periods": periods,
            "completed": controller.phase == "done",
            "follow_periods": int(len(fz)),
            "force_mean_N": float(fz.mean()) if len(fz) else None,
            "force_std_N": float(fz.std()) if len(fz) else None,
            "sole_on_board_share": float(board_touch / len(fz)) if len(fz) else None,
            "deepest_node_below_top_m": deepest if np.isfinite(deepest) else None,  # > 0: pressed into the board
            "sim_s": float(periods * period),
        }

    def _begin_pass(self) -> float:
        """Switch to the iron's time step for a pass; returns it (s)."""
        self.pb.setTimeStep(self.cfg.iron_dt, physicsClientId=self.cid)
        return self.cfg.iron_dt

    def _end_pass(self) -> None:
        self.pb.setTimeStep(self.cfg.dt, physicsClientId=self.cid)

    def sole_on_board(self) -> bool:
        """Whether the sole touches the board (through or beside the cloth)."""
        return bool(self.pb.getContactPoints(self.iron, self.board, physicsClientId=self.cid))

    # -- sensing -------------------------------------------------------------------------------
    def scan_poses(self) -> list[np.ndarray]:
        """A view from above the garment and ``scan_views`` views on a circle around it at
        ``scan_inclination_deg`` from the vertical, all looking at the garment's centre."""
        cfg = self.cfg
        centre = np.array([cfg.garment_x, 0.0, cfg.board_height])
        poses = [look_at_pose(centre + [0.0, -0.05, cfg.scan_distance], centre)]
        si, co = np.sin(np.radians(cfg.scan_inclination_deg)), np.cos(np.radians(cfg.scan_inclination_deg))
        for k in range(cfg.scan_views):
            az = 2 * np.pi * k / cfg.scan_views
            poses.append(look_at_pose(centre + cfg.scan_distance * np.array([si * np.cos(az), si * np.sin(az), co]), centre))
        return poses

    def scan(self, rng: np.random.Generator | None = None) -> Scan:
        """Fuse every scan view into one cloud, voxelised at ``voxel`` (the first point of each
        voxel in view order represents it), with depth noise along each ray when ``rng`` is
        given. Points beyond 2.5 m of the garment are dropped (the room)."""
        cfg, intr = self.cfg, self.intrinsics()
        pts, cols, garment, clean = [], [], [], []
        for pose in self.scan_poses():
            rgb, depth, body = self.render_raw(pose, segmentation=True)
            depth = depth.astype(np.float32)  # as the sensor's float32 depth image
            seen = depth > 0
            d = depth[seen].astype(np.float64)
            cam = backproject(depth, intr)[seen]
            noisy = cam if rng is None else cam * ((d + rng.normal(0.0, cfg.depth_noise, len(d))) / d)[:, None]
            R, t = pose[:3, :3], pose[:3, 3]
            pts.append(noisy @ R.T + t)
            clean.append(cam @ R.T + t)
            cols.append(rgb[seen])
            garment.append(body[seen] == self.cloth)
        p, q = np.concatenate(pts), np.concatenate(clean)
        keep = np.linalg.norm(q[:, :2] - [cfg.garment_x, 0.0], axis=1) < 2.5
        from pipelines.planes import voxel_indices

        first, _ = voxel_indices(p[keep], cfg.voxel)
        idx = np.flatnonzero(keep)[np.sort(first)]
        g = np.concatenate(garment)[idx]
        height = q[idx, 2] - cfg.board_height
        wrinkle = g & (height > cfg.surface_height + cfg.gt_height)
        return Scan(p[idx], np.concatenate(cols)[idx], g, wrinkle, height)


def make_world(trial: IroningTrial, cfg: IroningSceneConfig = IroningSceneConfig()) -> IroningWorld:
    """The ironing world of ``cfg.engine``."""
    return FlexIroningWorld(trial, cfg) if cfg.engine == "mujoco" else IroningWorld(trial, cfg)


class FlexIroningWorld(IroningWorld):
    """The ironing scene with the garment as MuJoCo flex cloth (`synth.flex.FlexCloth`, meshed
    at ``flex_edge``, the wrinkles in its rest shape as in the PyBullet scene) on the board's
    collision solid (``board_collision_depth`` deep: a box under the rectangular part, a convex
    mesh under the nose) above a floor plane, and the iron as a box on
    three slide joints under the same emulated impedance arm (the carriages' masses as the x
    and y joints' armature); the sole is ``flex_sole``'s solid, held up at ``flex_sole_stop``
    when set, and heat-sets what it presses every ``flex_heat_set`` s of a pass when set. The
    iron's force comes from the sole's momentum balance (`iron_force`), what a gravity- and
    inertia-compensated wrist sensor reads. PyBullet keeps the floor, the board and its legs
    for rendering, the garment drawn as a shell of the cloth's thickness before each render;
    the parked iron is out of every view and not drawn."""

    def __init__(self, trial: IroningTrial, cfg: IroningSceneConfig = IroningSceneConfig()):
        from synth.flex import FlexCloth

        if cfg.engine != "mujoco":
            raise ValueError(f"FlexIroningWorld needs engine 'mujoco', got {cfg.engine!r}")
        ClothWorld.__init__(self, cfg, "laundrylab-iron-")
        pb, c, self.trial = self.pb, self.cid, trial
        floor_vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[3, 3, 0.05], rgbaColor=_rgba(cfg.floor_colour), physicsClientId=c)
        self.floor = pb.createMultiBody(0, -1, floor_vis, basePosition=[0, 0, -0.05], physicsClientId=c)
        self._build_board()  # PyBullet's board and legs: drawn, never stepped
        w, length = trial.width, trial.length
        v2, tris, z = self._panel(cfg.flex_edge)
        self.rest, self.triangles = np.c_[v2, z], tris
        rest = np.c_[v2[:, 0] + cfg.garment_x, v2[:, 1], cfg.board_height + cfg.flex_radius + z]
        self.park = np.array([cfg.garment_x, 0.0, cfg.board_height + 0.12])
        self.carriage = 0.2
        hx, hy, hz = cfg.sole_half_extents
        # the board: a box under its rectangular part (box-triangle contacts hold the pressed cloth;
        # pressed vertices sank into a convex mesh of the whole outline) and a convex mesh under
        # the nose
        x0, x1 = -cfg.board_length / 2, cfg.board_length / 2 - cfg.nose_length
        top, depth = cfg.board_height, cfg.board_collision_depth
        poly = self.board_outline()
        nose = poly[poly[:, 0] >= x1 - 1e-9]
        hull = " ".join(f"{x:.6f} {y:.6f} {zz:.6f}" for zz in (top, top - depth) for x, y in nose)
        assets = f'<mesh name="nose" vertex="{hull}"/>'
        fr = f'condim="3" priority="1" friction="{cfg.board_friction:g} 0.005 0.0001"'
        # collision bits: the cloth is 1/1; the floor and board meet the cloth only; with a stop,
        # the sole meets the cloth and the stop (a copy of the board's solid raised by the stop)
        stop = cfg.flex_sole_stop > 0
        cloth_only = ' contype="2" conaffinity="1"' if stop else ""
        sole_bits = ' contype="4" conaffinity="9"' if stop else ""
        sole_fr = f'priority="1" condim="3" friction="{cfg.sole_friction:g} 0.005 0.0001"'
        sf = sole_fr + sole_bits
        scene = (
            f'<geom name="floor" type="plane" size="3 3 0.1" condim="3"{cloth_only}/>'
            f'<geom name="board" type="box" size="{(x1 - x0) / 2:g} {cfg.board_width / 2:g} {depth / 2:g}" '
            f'pos="{(x0 + x1) / 2:g} 0 {top - depth / 2:g}" {fr}{cloth_only}/>'
            f'<geom name="board_nose" type="mesh" mesh="nose" {fr}{cloth_only}/>'
        )  # fmt: skip
        if stop:
            h = cfg.flex_sole_stop
            scene += (
                f'<geom name="stop" type="box" size="{(x1 - x0) / 2:g} {cfg.board_width / 2:g} {depth / 2:g}" '
                f'pos="{(x0 + x1) / 2:g} 0 {top + h - depth / 2:g}" {sole_fr} contype="8" conaffinity="4"/>'
                f'<geom name="stop_nose" type="mesh" mesh="nose" pos="0 0 {h:g}" {sole_fr} contype="8" conaffinity="4"/>'
            )  # fmt: skip
        mass = cfg.iron_mass + self.carriage
        if cfg.flex_sole == "rounded":
            r = hz
            if not (hx > r and hy > r):
                raise ValueError(f"a rounded sole needs half extents x, y > its half height, got {cfg.sole_half_extents}")
            sole = (
                f'<inertial pos="0 0 0" mass="{mass:g}" diaginertia="0.01 0.01 0.01"/>'
                f'<geom name="sole" type="box" size="{hx - r:g} {hy - r:g} {hz:g}" {sf}/>'
                + "".join(f'<geom name="sole_rim{i}" type="capsule" size="{r:g} {half:g}" pos="{px:g} {py:g} 0" '
                          f'euler="{ex:g} {ey:g} 0" {sf}/>'
                          for i, (px, py, half, ex, ey) in enumerate(
                              [(hx - r, 0, hy - r, 90, 0), (-(hx - r), 0, hy - r, 90, 0),
                               (0, hy - r, hx - r, 0, 90), (0, -(hy - r), hx - r, 0, 90)]))
            )  # fmt: skip
        else:
            sole = f'<geom name="sole" type="{cfg.flex_sole}" size="{hx:g} {hy:g} {hz:g}" mass="{mass:g}" {sf}/>'
        scene += (
            f'<body name="iron" pos="{self.park[0]:g} {self.park[1]:g} {self.park[2]:g}">'
            f'<joint name="ix" type="slide" axis="1 0 0" armature="{2 * self.carriage:g}"/>'
            f'<joint name="iy" type="slide" axis="0 1 0" armature="{self.carriage:g}"/>'
            f'<joint name="iz" type="slide" axis="0 0 1"/>{sole}</body>'
        )  # fmt: skip
        self.flex = FlexCloth(rest, tris, cfg.mass_per_m2 * w * length, cfg.flex_config(cfg.friction, self_collision=False),
                              scene=scene, assets=assets)  # fmt: skip
        if self.flex.model.jnt_qposadr[0] != 0 or self.flex.model.njnt < 3:
            raise RuntimeError("the iron's joints are not the model's first three")
        m = self.flex.model
        self.sole_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == m.jnt_bodyid[0]]
        self.sole_geom, self.board_geom = self.flex.geom_id("sole"), self.flex.geom_id("board")
        self.nose_geom = self.flex.geom_id("board_nose")
        self._heat_at, self._in_pass = 0.0, False
        self.heat_set_stencils = 0  # bending stencils heat-set so far
        self.cloth = -1
        self._drawn_at = None
        self._force_sum, self._force_n, self._force_last, self._prev = np.zeros(3), 0, np.zeros(3), None
        self._sole_mass = m.body_mass[m.jnt_bodyid[0]] + m.dof_armature[:3]  # (3,) kg per slide joint
        self.teleport(self.PARK)

    # -- state -----------------------------------------------------------------------------------
    def nodes(self) -> np.ndarray:
        return self.flex.nodes()

    def teleport(self, q: np.ndarray) -> None:
        d = self.flex.data
        self._force_sum, self._force_n, self._force_last, self._prev = np.zeros(3), 0, np.zeros(3), None
        d.qpos[:3] = q
        d.qvel[:3] = 0.0
        self.flex.forward()
        self.command = np.asarray(q, float).copy()

    def iron_position(self) -> np.ndarray:
        return self.park + self.flex.data.qpos[:3] - [0, 0, self.cfg.sole_half_extents[2]]

    def iron_force(self) -> np.ndarray:
        """(3,) N: what the iron exerts on what it touches, averaged over the steps since the last
        reading (a force/torque sensor sampled every step, read low-passed once per control
        period); zeros before any step. From the sole's momentum balance, M dv/dt = applied +
        contact - bias: under the discrete integrator MuJoCo's reported contact forces
        (``efc_force``, ``mj_contactForce``) are not the ones that moved the sole (pressed on
        the flex cloth they read 140 N more than its momentum change over 0.2 s)."""
        if self._force_n == 0:
            return self._force_last.copy()
        f = self._force_sum / self._force_n
        self._force_sum, self._force_n = np.zeros(3), 0
        return f

    def _arm_step(self) -> None:
        d = self.flex.data
        if self._prev is not None:  # the step just taken: the contact force that changed the sole's velocity
            v, applied, bias = self._prev
            contact = self._sole_mass * (d.qvel[:3] - v) / self.cfg.flex_dt - applied + bias
            self._force_last = -contact
            self._force_sum = self._force_sum + self._force_last
            self._force_n += 1
        f = self._arm_force(d.qpos[:3].copy(), d.qvel[:3].copy())
        d.qfrc_applied[:3] = f
        self._prev = (d.qvel[:3].copy(), f.copy(), np.array([0.0, 0.0, (self.carriage + self.cfg.iron_mass) * 9.81]))

    def step(self, n: int, dt: float | None = None) -> None:
        self.flex.step(n, before=self._arm_step)
        self.time = self.flex.time
        self.check()
        if self._in_pass and self.cfg.flex_heat_set > 0 and self.time - self._heat_at >= self.cfg.flex_heat_set - 1e-9:
            self._heat_at = self.time
            self.heat_set_stencils += self.flex.set_bending_rest(self.under_sole())

    def under_sole(self) -> np.ndarray:
        """Indices of the garment vertices the sole presses: within its outline (x, y) and
        within one radius of touching its bottom (z: the vertex's sphere top at most one radius
        below it)."""
        x = self.nodes()
        p = self.iron_position()
        hx, hy, _ = self.cfg.sole_half_extents
        inside = (np.abs(x[:, 0] - p[0]) <= hx) & (np.abs(x[:, 1] - p[1]) <= hy)
        r = self.cfg.flex_radius
        return np.flatnonzero(inside & (x[:, 2] >= p[2] - 2 * r) & (x[:, 2] <= p[2] + r))

    def settle(self, seconds: float | None = None) -> None:
        self.step(int(round((self.cfg.settle_s if seconds is None else seconds) / self.cfg.flex_dt)))

    def _begin_pass(self) -> float:
        self._in_pass, self._heat_at = True, self.time
        return self.cfg.flex_dt

    def _end_pass(self) -> None:
        self._in_pass = False

    def sole_on_board(self) -> bool:
        return any(self.flex.touching(g, b) for g in self.sole_geoms for b in (self.board_geom, self.nose_geom))

    # -- sensing ---------------------------------------------------------------------------------
    def render_raw(self, world_from_camera: np.ndarray, segmentation: bool = False):
        if self._drawn_at != self.flex.time or self.cloth < 0:
            self.cloth = self.draw_proxy(self.nodes(), self.triangles, self.cfg.flex_radius, self.trial.colour, self.cloth)
            self._drawn_at = self.flex.time
        return super().render_raw(world_from_camera, segmentation)


def _rgba(rgb) -> list[float]:
    return [v / 255 for v in rgb] + [1.0]
