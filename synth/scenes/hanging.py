"""The hanging scene (thesis section 3.3) in PyBullet.

One example: a square cloth laid flat, held by one random vertex placed at p0 (world frame,
metres), simulated until it hangs still; a metric depth image from the fixed camera; release;
the cloth centre of mass (mean of the vertices, world frame, metres) sampled 51 times at
24 fps from the moment of release; ``fell`` = final CoM z < t_floor.

World frame: z up, floor at z = 0, the rack's top bar along y at x = 0.

PyBullet facts this module relies on (measured with 3.2.7, see the tests):
- the floor is a thin static box, not ``GEOM_PLANE``: the plane's deformable contact let the
  cloth rest 8-10 cm above it and cost twice as much;
- every example runs in a fresh connection, and (with self-collision on) in a fresh process,
  since self-collision leaks state between runs of one process;
- explosions show as huge coordinates, not NaN; they and vertices below the floor or inside
  the rack raise `PhysicsFailure`, and the writer redraws the example.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass

import numpy as np
from omegaconf import DictConfig

from datasets.schema import HANGING_SCHEMA_VERSION, Field, hanging_fields, validate_hanging
from pipelines.geometry import (
    Intrinsics,
    euler_xyz_matrix,
    linearize_depth,
    opengl_projection_matrix,
    opengl_view_matrix,
    pose_from_blender,
)
from synth import sensor
from synth.mesh import grid_obj, grid_vertices
from synth.randomization import draw
from synth.world import PhysicsFailure, World
from synth.writer import Item

#: params/ datasets of every hanging example, in this order (units in `PARAM_UNITS`).
PARAM_NAMES = (
    "cloth_side",
    "cloth_mass",
    "cloth_stiffness",
    "cloth_bending",
    "cloth_damping",
    "cloth_friction",
    "hanger_friction",
    "hanger_x",
    "hanger_y",
    "hanger_z",
    "hanger_yaw",
    "camera_dx",
    "camera_dy",
    "camera_dz",
    "camera_droll",
    "camera_dpitch",
    "camera_dyaw",
    "sensor_enabled",
    "sensor_noise_scale",
    "sensor_grazing_deg",
    "sensor_edge_dropout",
)
PARAM_UNITS = {
    "cloth_side": "m",
    "cloth_mass": "kg",
    "cloth_stiffness": "N/m (springElasticStiffness)",
    "cloth_bending": "springBendingStiffness",
    "cloth_damping": "springDampingStiffness",
    "cloth_friction": "frictionCoeff",
    "hanger_friction": "lateralFriction",
    "hanger_x": "m",
    "hanger_y": "m",
    "hanger_z": "m",
    "hanger_yaw": "rad",
    "camera_dx": "m",
    "camera_dy": "m",
    "camera_dz": "m",
    "camera_droll": "rad",
    "camera_dpitch": "rad",
    "camera_dyaw": "rad",
    "sensor_enabled": "0/1",
    "sensor_noise_scale": "x axial sigma model",
    "sensor_grazing_deg": "deg",
    "sensor_edge_dropout": "probability",
}
#: diagnostics/ datasets: what happened while making the example.
DIAGNOSTIC_NAMES = ("settle_time", "settle_speed", "attempts")


@dataclass
class Draw:
    """Everything random about one example: the grasp and the parameters."""

    grasp_vertex: int
    grasp_position: np.ndarray  # (3,) m, world
    params: dict[str, float]
    sensor_seed: int


def sample(cfg: DictConfig, randomize: bool, rng: np.random.Generator) -> Draw:
    """Draw one example's grasp (always random, as the thesis) and its parameters (nominal
    unless ``randomize``)."""
    n = cfg.cloth.vertices
    grasp_vertex = int(rng.integers(n * n))
    p0 = rng.normal(np.asarray(cfg.grasp.mean, float), np.asarray(cfg.grasp.std, float))
    c, h, cam, s = cfg.cloth, cfg.hanger, cfg.camera, cfg.sensor
    params = {
        "cloth_side": draw(c.side, rng, randomize),
        "cloth_mass": draw(c.mass, rng, randomize),
        "cloth_stiffness": draw(c.stiffness, rng, randomize),
        "cloth_bending": draw(c.bending, rng, randomize),
        "cloth_damping": draw(c.damping, rng, randomize),
        "cloth_friction": draw(c.friction, rng, randomize),
        "hanger_friction": draw(h.friction, rng, randomize),
        "hanger_x": draw(h.x, rng, randomize),
        "hanger_y": draw(h.y, rng, randomize),
        "hanger_z": draw(h.z, rng, randomize),
        "hanger_yaw": draw(h.yaw, rng, randomize),
        "camera_dx": draw(cam.dx, rng, randomize),
        "camera_dy": draw(cam.dy, rng, randomize),
        "camera_dz": draw(cam.dz, rng, randomize),
        "camera_droll": draw(cam.droll, rng, randomize),
        "camera_dpitch": draw(cam.dpitch, rng, randomize),
        "camera_dyaw": draw(cam.dyaw, rng, randomize),
        "sensor_enabled": float(randomize),
        "sensor_noise_scale": draw(s.noise_scale, rng, randomize),
        "sensor_grazing_deg": draw(s.grazing_deg, rng, randomize),
        "sensor_edge_dropout": draw(s.edge_dropout, rng, randomize),
    }
    sensor_seed = int(rng.integers(2**62))
    return Draw(grasp_vertex, p0.astype(np.float64), params, sensor_seed)


def intrinsics(cfg: DictConfig) -> Intrinsics:
    c = cfg.camera
    return Intrinsics(c.fx, c.fy, c.cx, c.cy, c.width, c.height)


def nominal_camera_pose(cfg: DictConfig) -> np.ndarray:
    """world_from_camera (OpenCV axes) of the fixed camera without jitter."""
    return pose_from_blender(cfg.camera.position, cfg.camera.euler_xyz)


def camera_pose(cfg: DictConfig, params: dict[str, float]) -> np.ndarray:
    """world_from_camera (OpenCV axes) of one example: the nominal Blender pose with its
    position offset by (camera_dx, dy, dz) m and its XYZ Euler angles by (droll, dpitch,
    dyaw) rad."""
    pos = np.asarray(cfg.camera.position, float) + [params["camera_dx"], params["camera_dy"], params["camera_dz"]]
    eul = np.asarray(cfg.camera.euler_xyz, float) + [params["camera_droll"], params["camera_dpitch"], params["camera_dyaw"]]
    return pose_from_blender(pos, eul)


def rack_boxes(cfg: DictConfig) -> list[tuple[np.ndarray, np.ndarray]]:
    """(centre, half extents) of the rack's boxes in the rack frame (m)."""
    h = cfg.hanger
    p = h.profile
    y0, y1 = h.span_y
    x0, x1 = h.span_x
    top = h.bar_top
    boxes = [(np.array([0.0, (y0 + y1) / 2, top - p / 2]), np.array([p / 2, (y1 - y0) / 2, p / 2]))]
    for y in (y0 + p / 2, y1 - p / 2):
        boxes.append((np.array([0.0, y, (top - p) / 2]), np.array([p / 2, p / 2, (top - p) / 2])))
        boxes.append((np.array([(x0 + x1) / 2, y, p / 2]), np.array([(x1 - x0) / 2, p / 2, p / 2])))
    return boxes


def rack_from_world(params: dict[str, float]) -> np.ndarray:
    """4x4 transform from world to the jittered rack frame."""
    pose = np.eye(4)
    pose[:3, :3] = euler_xyz_matrix([0.0, 0.0, params["hanger_yaw"]])
    pose[:3, 3] = [params["hanger_x"], params["hanger_y"], params["hanger_z"]]
    return np.linalg.inv(pose)


def inside_rack(points: np.ndarray, cfg: DictConfig, params: dict[str, float], tolerance: float) -> np.ndarray:
    """(N,) bool: world points (N, 3) deeper than ``tolerance`` (m) inside any rack box."""
    t = rack_from_world(params)
    local = points @ t[:3, :3].T + t[:3, 3]
    hit = np.zeros(len(points), bool)
    for centre, half in rack_boxes(cfg):
        hit |= np.all(np.abs(local - centre) < half - tolerance, axis=1)
    return hit


@dataclass
class HangingResult:
    depth: np.ndarray  # (H, W) float32 m
    com_trajectory: np.ndarray  # (num_samples, 3) float32 m, world
    fell: int
    settle_time: float  # s simulated while held
    settle_speed: float  # m/s max vertex speed at capture
    cpu_seconds: dict[str, float]


class _World(World):
    """A fresh PyBullet connection holding one hanging scene."""

    def __init__(self, cfg: DictConfig, d: Draw):
        super().__init__(cfg.sim.dt, substeps=cfg.sim.substeps)
        pb, c = self.pb, self.cid
        self.cfg, self.d = cfg, d
        floor_half = [5.0, 5.0, 0.1]
        floor_shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=floor_half, physicsClientId=c)
        floor_visual = pb.createVisualShape(pb.GEOM_BOX, halfExtents=floor_half, physicsClientId=c)
        floor = pb.createMultiBody(0, floor_shape, floor_visual, basePosition=[0, 0, -0.1], physicsClientId=c)
        pb.changeDynamics(floor, -1, lateralFriction=1.0, physicsClientId=c)

        world_from_rack = np.linalg.inv(rack_from_world(d.params))
        for centre, half in rack_boxes(cfg):
            shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half.tolist(), physicsClientId=c)
            visual = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half.tolist(), physicsClientId=c)
            pos = world_from_rack[:3, :3] @ centre + world_from_rack[:3, 3]
            orn = pb.getQuaternionFromEuler([0, 0, d.params["hanger_yaw"]])
            body = pb.createMultiBody(0, shape, visual, basePosition=pos.tolist(), baseOrientation=orn, physicsClientId=c)
            pb.changeDynamics(body, -1, lateralFriction=d.params["hanger_friction"], physicsClientId=c)

        n = cfg.cloth.vertices
        side = d.params["cloth_side"]
        offset = grid_vertices(n)[d.grasp_vertex] * side
        base = d.grasp_position - offset
        self.cloth = pb.loadSoftBody(
            str(grid_obj(n)),
            basePosition=base.tolist(),
            scale=side,
            mass=d.params["cloth_mass"],
            useNeoHookean=0,
            useMassSpring=1,
            useBendingSprings=1,
            springElasticStiffness=d.params["cloth_stiffness"],
            springDampingStiffness=d.params["cloth_damping"],
            springDampingAllDirections=1,
            springBendingStiffness=d.params["cloth_bending"],
            useSelfCollision=int(cfg.cloth.self_collision),
            frictionCoeff=d.params["cloth_friction"],
            collisionMargin=cfg.cloth.collision_margin,
            physicsClientId=c,
        )
        self.anchor = pb.createSoftBodyAnchor(self.cloth, d.grasp_vertex, -1, -1, physicsClientId=c)

    def vertices(self) -> np.ndarray:
        pb = self.pb
        _, verts = pb.getMeshData(self.cloth, -1, flags=pb.MESH_DATA_SIMULATION_MESH, physicsClientId=self.cid)
        return np.asarray(verts, np.float64)

    def step(self, n: int) -> None:
        for _ in range(n):
            self.pb.stepSimulation(physicsClientId=self.cid)

    def check(self, verts: np.ndarray, phase: str) -> None:
        ch = self.cfg.checks
        if not np.all(np.isfinite(verts)):
            raise PhysicsFailure("nan", f"non-finite vertex during {phase}")
        big = np.abs(verts).max()
        if big > ch.max_coordinate:
            raise PhysicsFailure("explosion", f"|coordinate| {big:.3g} m > {ch.max_coordinate} m during {phase}")
        low = verts[:, 2].min()
        if low < -ch.floor_tolerance:
            raise PhysicsFailure("below_floor", f"vertex at z = {low:.4f} m during {phase}")
        inside = inside_rack(verts, self.cfg, self.d.params, ch.bar_tolerance)
        if inside.any():
            raise PhysicsFailure("inside_rack", f"{int(inside.sum())} vertices inside the rack during {phase}")

    def render_depth(self) -> np.ndarray:
        pb, cfg = self.pb, self.cfg
        intr = intrinsics(cfg)
        pose = camera_pose(cfg, self.d.params)
        view = opengl_view_matrix(pose)
        proj = opengl_projection_matrix(intr, cfg.camera.near, cfg.camera.far)
        _, _, _, buf, _ = pb.getCameraImage(
            intr.width,
            intr.height,
            viewMatrix=view.T.ravel().tolist(),
            projectionMatrix=proj.T.ravel().tolist(),
            renderer=pb.ER_TINY_RENDERER,
            flags=pb.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self.cid,
        )
        buf = np.asarray(buf, np.float64).reshape(intr.height, intr.width)
        depth = linearize_depth(buf, cfg.camera.near, cfg.camera.far)
        # float32 depth buffers cannot resolve the last metre before far: snap background.
        depth[buf > 1.0 - 1e-6] = cfg.camera.far
        return depth

def simulate(cfg: DictConfig, d: Draw) -> HangingResult:
    """Run one example. Raises `PhysicsFailure` when the physics checks fail."""
    sim = cfg.sim
    cpu: dict[str, float] = {}
    t0 = time.process_time()
    world = _World(cfg, d)
    try:
        prev = world.vertices()
        world.check(prev, "setup")
        cpu["setup"] = time.process_time() - t0

        t0 = time.process_time()
        every = max(1, round(sim.settle_check_every / sim.dt))
        held, speed = 0, np.inf
        max_steps = round(sim.settle_max_time / sim.dt)
        min_steps = round(sim.settle_min_time / sim.dt)
        while held < max_steps:
            world.step(every)
            held += every
            verts = world.vertices()
            world.check(verts, "hold")
            speed = float(np.linalg.norm(verts - prev, axis=1).max() / (every * sim.dt))
            prev = verts
            if held >= min_steps and speed < sim.settle_speed:
                break
        cpu["hold"] = time.process_time() - t0

        t0 = time.process_time()
        depth = world.render_depth()
        if cfg_sensor_on(d):
            intr = intrinsics(cfg)
            p = d.params
            depth = sensor.apply(
                depth,
                intr,
                cfg.camera.far,
                np.random.default_rng(d.sensor_seed),
                p["sensor_noise_scale"],
                p["sensor_grazing_deg"],
                p["sensor_edge_dropout"],
                cfg.sensor.edge_jump,
            )
        cpu["render"] = time.process_time() - t0

        t0 = time.process_time()
        world.pb.removeConstraint(world.anchor, physicsClientId=world.cid)
        per_frame = round(1.0 / (sim.fps * sim.dt))
        com = np.empty((sim.num_samples, 3))
        com[0] = prev.mean(axis=0)
        for k in range(1, sim.num_samples):
            world.step(per_frame)
            verts = world.vertices()
            world.check(verts, f"fall (sample {k})")
            com[k] = verts.mean(axis=0)
        cpu["fall"] = time.process_time() - t0
    finally:
        world.close()
    fell = int(com[-1, 2] < cfg.t_floor)
    return HangingResult(
        depth=depth.astype(np.float32),
        com_trajectory=com.astype(np.float32),
        fell=fell,
        settle_time=held * sim.dt,
        settle_speed=speed,
        cpu_seconds=cpu,
    )


def cfg_sensor_on(d: Draw) -> bool:
    return d.params["sensor_enabled"] > 0.5


class HangingScene:
    """The hanging scene as the writer sees it (`synth.writer.Scene`)."""

    name = "hanging"
    count_key = "num_examples"
    default_shard_size = 50
    rows_per_item = 1

    def __init__(self, cfg: DictConfig, randomize: bool):
        self.cfg, self.randomize = cfg, randomize
        self.isolate = bool(cfg.cloth.self_collision)

    def fields(self) -> list[Field]:
        c = self.cfg
        return hanging_fields(c.camera.height, c.camera.width, c.sim.num_samples, PARAM_NAMES, DIAGNOSTIC_NAMES)

    def make(self, index: int, seed: int, attempt: int) -> Item:
        d = sample(self.cfg, self.randomize, np.random.default_rng(seed))
        r = simulate(self.cfg, d)
        arrays = {
            "depth": r.depth[None],
            "com_trajectory": r.com_trajectory[None],
            "fell": np.array([r.fell], np.uint8),
            "grasp_vertex": np.array([d.grasp_vertex], np.int32),
            "grasp_position": d.grasp_position[None].astype(np.float32),
            "seed": np.array([seed], np.int64),
            "diagnostics/settle_time": np.array([r.settle_time], np.float32),
            "diagnostics/settle_speed": np.array([r.settle_speed], np.float32),
            "diagnostics/attempts": np.array([attempt + 1], np.float32),
        }
        for name in PARAM_NAMES:
            arrays[f"params/{name}"] = np.array([d.params[name]], np.float32)
        note = f"fell={r.fell} z_end={r.com_trajectory[-1, 2]:.3f} settle={r.settle_time:.2f}s"
        return Item(arrays, note, r.cpu_seconds)

    def file_attrs(self) -> dict:
        c = self.cfg
        return {
            "schema_version": HANGING_SCHEMA_VERSION,
            "dataset": "hanging",
            "camera_intrinsics": intrinsics(c).as_array(),
            "camera_pose": nominal_camera_pose(c),
            "t_floor": float(c.t_floor),
            "fps": float(c.sim.fps),
            "param_units": json.dumps(PARAM_UNITS, sort_keys=True),
        }

    def validate(self, f, path: str) -> list[str]:
        return validate_hanging(f, path)

    def summary(self, f) -> dict:
        return hanging_summary(f)

    def finalize(self, path) -> None:
        from datasets.splits import make_split

        make_split(path)


def hanging_summary(f) -> dict:
    """Hanged fraction, redraws by reason and per-parameter statistics of a hanging file."""
    fell = f["fell"][:]
    redraws = json.loads(f.attrs.get("redraws", "[]"))
    reasons: dict[str, int] = {}
    for _, rs in redraws:
        for r in rs:
            reasons[r] = reasons.get(r, 0) + 1
    params = {}
    for name, ds in sorted(f["params"].items()):
        v = ds[:].astype(np.float64)
        params[name] = {
            "mean": round(float(v.mean()), 6),
            "std": round(float(v.std()), 6),
            "min": round(float(v.min()), 6),
            "max": round(float(v.max()), 6),
        }
    settle = f["diagnostics/settle_time"][:]
    return {
        "num_examples": int(len(fell)),
        "hanged": int((fell == 0).sum()),
        "fell": int(fell.sum()),
        "hanged_fraction": round(float((fell == 0).mean()), 6),
        "redrawn_examples": len(redraws),
        "redraws_by_reason": reasons,
        "settle_time_mean": round(float(settle.mean()), 6),
        "settle_time_max": round(float(settle.max()), 6),
        "params": params,
    }
