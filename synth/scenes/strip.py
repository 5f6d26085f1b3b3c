"""The strip-folding scene (thesis sections 6.2, 6.4.1, figures 6.4-6.5).

One trajectory: a cloth strip lies flat on a table with its fixed end anchored; the other
end follows one of the four paths of `pipelines.paths` (triangular, circular, trapezoidal,
polygonal) to a place point near the fixed end; 251 frames are rendered, each with its own
domain randomisation (textures, three point lights, background, table hidden or not, camera).

Strip frame (the world frame of the scene): origin at the fixed end's midline point, x along
the flat strip, z up; the table top is the plane z = 0. Metres throughout.

The strip's simulator is ``cloth.engine`` (`make_world`): ``"mujoco"``, the default, MuJoCo's
flex strip (`synth.scenes.strip_flex.FlexStripWorld`: an 81 x 3 grid of inextensible edges with
shell bending, kinematic grasps, drawn by PyBullet's TinyRenderer from its vertices; the label
has 80 real segments), or ``"pybullet"``, PyBullet's mass-spring strip (`StripWorld`, below).

How PyBullet's strip makes its labels (and their real resolution). A 241-node simulation mesh
along the strip was unstable, so the strip is simulated as a coarse mass-spring grid
(``cloth.sim_nodes`` = 25 x 3 by default) and carries a 241 x 3 visual mesh that PyBullet
skins to it (`loadSoftBody(fileName=visual, simFileName=sim)`; ``getMeshData`` without flags
returns the visual triangles' corners). The label is the visual mesh's middle row: 241 points
at even spacing along the strip, which follow the simulation mesh piecewise linearly, so the
shape has the simulation mesh's resolution (24 segments, ~17 mm for a 0.4 m strip) sampled at
241 points. The moving end's nodes are anchored to a small dynamic body whose velocity is set
each step to follow the path (tracking error is measured and bounded). Self-collision keeps
the folded layers apart.

The scene ignores ``preset``: domain randomisation is the thesis's method for this dataset,
so every parameter is drawn under both presets (and stored under ``params/``).

PyBullet facts relied on (3.2.7): every trajectory runs in a fresh connection and, because
self-collision leaks state between connections of one process, in a fresh process
(``isolate``); the visual mesh's corners come in the OBJ's face order (checked at load).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from datasets.schema import STRIP_SCHEMA_VERSION, Field, strip_fields, validate_strip
from pipelines import paths
from pipelines.geometry import Intrinsics, backproject, look_at_pose
from synth import appearance
from synth.randomization import draw
from synth.scenes.strip_flex import CONTACT_SLACK, FlexStripWorld
from synth.scenes.strip_mesh import apply_texture, camera_image, edge_on_points, strip_grid, write_obj
from synth.world import PhysicsFailure, World
from synth.writer import Item

#: Per-trajectory parameters (the same on every frame of a trajectory).
TRAJECTORY_PARAMS = (
    "strip_length",
    "strip_width",
    "strip_mass",
    "strip_stiffness",
    "strip_bending",
    "strip_damping",
    "strip_friction",
    "table_friction",
    "place_x",
    "place_y",
    "place_z",
    "path_height",
    "path_apex",
    "path_alpha",
    "path_beta",
    "path_height_ratio",
    "path_waypoints",
    "path_length",
    "strip_young",
)
#: Per-frame visual randomisation.
FRAME_PARAMS = (
    "camera_distance",
    "camera_elevation_deg",
    "camera_azimuth_deg",
    "camera_fov_deg",
    "camera_target_x",
    "camera_target_y",
    "camera_target_z",
    *(f"light{k}_{q}" for k in range(3) for q in ("distance", "elevation_deg", "azimuth_deg", "intensity")),
    "ambient",
    *(f"{o}_{q}" for o in ("strip", "table") for q in ("checker", "square", "r1", "g1", "b1", "r2", "g2", "b2")),
    "table_hidden",
    "background_kind",
    "background_index",
)
PARAM_NAMES = TRAJECTORY_PARAMS + FRAME_PARAMS
PARAM_UNITS = {
    "strip_length": "m",
    "strip_width": "m",
    "strip_mass": "kg",
    "strip_stiffness": "springElasticStiffness (engine pybullet; drawn, unused under mujoco)",
    "strip_bending": "springBendingStiffness (engine pybullet; drawn, unused under mujoco)",
    "strip_damping": "springDampingStiffness (engine pybullet; drawn, unused under mujoco)",
    "strip_young": "Pa, the flex shell's Young's modulus (engine mujoco; drawn, unused under pybullet)",
    "strip_friction": "frictionCoeff (pybullet: x the table's lateralFriction; mujoco: the larger of the two)",
    "table_friction": "lateralFriction",
    "place_x": "m, strip frame",
    "place_y": "m, strip frame",
    "place_z": "m, strip frame",
    "path_height": "m above the pick (triangular, trapezoidal)",
    "path_apex": "fraction of the distance (triangular)",
    "path_alpha": "rad (trapezoidal)",
    "path_beta": "rad (trapezoidal)",
    "path_height_ratio": "vertical semi-axis / R (circular, polygonal)",
    "path_waypoints": "count (polygonal)",
    "path_length": "m, arc length of the path",
    "camera_distance": "m from the target",
    "camera_elevation_deg": "deg above the table",
    "camera_azimuth_deg": "deg about z from +x",
    "camera_fov_deg": "deg, vertical",
    "camera_target_x": "m, strip frame",
    "camera_target_y": "m, strip frame",
    "camera_target_z": "m, strip frame",
    "ambient": "irradiance",
    "table_hidden": "0/1",
    "background_kind": "index into background_kinds attribute",
    "background_index": "index into backgrounds attribute, -1 procedural",
    **{
        f"light{k}_{q}": u
        for k in range(3)
        for q, u in (("distance", "m"), ("elevation_deg", "deg"), ("azimuth_deg", "deg"), ("intensity", "at reference_distance"))
    },
    **{f"{o}_checker": "0 uniform, 1 checkerboard" for o in ("strip", "table")},
    **{f"{o}_square": "m, checker square side" for o in ("strip", "table")},
    **{f"{o}_{c}{i}": "colour channel in [0, 1]" for o in ("strip", "table") for c in "rgb" for i in (1, 2)},
}
#: m: the table top lies this far below the strip frame's z = 0 (the flat strip's height):
#: the cloth rests about that high above it, and a coplanar table would hide the strip.
TABLE_DEPTH = 0.001
#: kg: the body that holds the fixed end in `StripWorld(hold_fixed_end=True)`
HOLDER_MASS = 1.0  # a 0.05 kg one let the anchored nodes move > 5 mm when the flap landed near them

DIAGNOSTIC_NAMES = ("stretch", "fixed_end_offset", "tracking_error", "layer_gap", "layer_crossings", "slip", "edge_on_points")
DIAGNOSTIC_UNITS = {
    "stretch": "relative change of the midline length",
    "fixed_end_offset": "m, fixed nodes from their rest positions (max)",
    "tracking_error": "m, moving end from its path point",
    "layer_gap": "m, smallest vertical distance between non-neighbouring parts of the midline that overlap in x (1.0 when none overlap)",
    "layer_crossings": "count of midline segment pairs that cross in the x-z plane (layers passing through each other)",
    "slip": "m, largest horizontal displacement from its rest position of a node that has not left the table so far",
    "edge_on_points": "count of in-image midline points where the strip is seen edge-on (drawn under 1 px thick), which its mask may miss",
}


@dataclass
class TrajectoryDraw:
    path_type: paths.PathType
    params: dict[str, float]
    path: np.ndarray  # (move_frames + 1, 3) m, strip frame: the moving end per frame


def sample_trajectory(cfg: DictConfig, index: int, rng: np.random.Generator) -> TrajectoryDraw:
    """The strip's physics and its path. The path type cycles with ``index`` through
    ``fold.path_types`` so that the four types are equally represented."""
    c, fo, t = cfg.cloth, cfg.fold, cfg.table
    kind = paths.PathType[fo.path_types[index % len(fo.path_types)]]
    p = {
        "strip_length": draw(c.length, rng, True),
        "strip_width": draw(c.width, rng, True),
        "strip_mass": draw(c.mass, rng, True),
        "strip_stiffness": draw(c.stiffness, rng, True),
        "strip_bending": draw(c.bending, rng, True),
        "strip_damping": draw(c.damping, rng, True),
        "strip_friction": draw(c.friction, rng, True),
        "table_friction": draw(t.friction, rng, True),
        "path_height": draw(fo.height, rng, True),
        "path_apex": draw(fo.apex, rng, True),
        "path_alpha": draw(fo.alpha, rng, True),
        "path_beta": draw(fo.beta, rng, True),
        "path_height_ratio": draw(fo.height_ratio, rng, True),
        "path_waypoints": float(round(draw(fo.waypoints, rng, True))),
    }
    length = p["strip_length"]
    p["place_x"] = draw(fo.place_x_ratio, rng, True) * length
    p["place_y"] = draw(fo.place_y, rng, True)
    p["place_z"] = float(fo.place_z)
    jitter = np.array([draw(fo.waypoint_jitter, rng, True) for _ in range(int(p["path_waypoints"]))])
    pick = np.array([length, 0.0, 0.0])
    place = np.array([p["place_x"], p["place_y"], p["place_z"]])
    if kind is paths.PathType.triangular:
        poly = paths.triangular(pick, place, p["path_height"], p["path_apex"])
    elif kind is paths.PathType.trapezoidal:
        dist = float(np.hypot(*(place - pick)[:2]))
        h = p["path_height"]
        # keep the oblique segments inside the distance: shrink h if the drawn angles need it
        dz = place[2] - pick[2]
        cot_a, cot_b = 1 / np.tan(p["path_alpha"]), 1 / np.tan(p["path_beta"])
        h = min(h, 0.95 * (dist + dz * cot_b) / (cot_a + cot_b))  # h cot a + (h - dz) cot b <= dist
        p["path_height"] = h
        poly = paths.trapezoidal(pick, place, h, p["path_alpha"], p["path_beta"])
    elif kind is paths.PathType.circular:
        poly = paths.circular(pick, place, 128, p["path_height_ratio"])
    else:
        poly = paths.polygonal(pick, place, int(p["path_waypoints"]), p["path_height_ratio"], jitter)
    p["path_length"] = paths.length(poly)
    p["strip_young"] = draw(c.young, rng, True)  # last: the PyBullet strip's draws stay as they were
    return TrajectoryDraw(kind, p, paths.resample(poly, cfg.sim.move_frames + 1))


@dataclass
class FrameDraw:
    params: dict[str, float]
    background: np.ndarray  # (H, W, 3) uint8
    strip_texture: np.ndarray  # uint8 RGB
    table_texture: np.ndarray


def _texture(
    tc: DictConfig, rng: np.random.Generator, extent: tuple[float, float], size: tuple[int, int], prefix: str, p: dict
) -> np.ndarray:
    checker = bool(rng.uniform() < tc.checker_probability)
    square = draw(tc.square, rng, True)
    c1 = [draw(tc.channel, rng, True) for _ in range(3)]
    c2 = [draw(tc.channel, rng, True) for _ in range(3)]
    p[f"{prefix}_checker"] = float(checker)
    p[f"{prefix}_square"] = square if checker else 0.0
    for i, c in ((1, c1), (2, c2 if checker else c1)):
        for ch, v in zip("rgb", c):
            p[f"{prefix}_{ch}{i}"] = v
    return appearance.checkerboard(size, extent, square, c1, c2) if checker else appearance.uniform(c1)


def sample_frame(cfg: DictConfig, td: TrajectoryDraw, seed: int, frame: int, backgrounds: list[Path]) -> FrameDraw:
    """One frame's visual randomisation, from its own seed (trajectory seed, frame). The
    background is one of the picture files ``backgrounds`` with probability
    ``cfg.photo_probability``, else procedural; with no pictures or a probability of 0 no draw
    is spent on the choice."""
    rng = np.random.default_rng([seed, 1 + frame])
    cam, li = cfg.camera, cfg.lights
    p: dict[str, float] = {
        "camera_distance": draw(cam.distance, rng, True),
        "camera_elevation_deg": draw(cam.elevation_deg, rng, True),
        "camera_azimuth_deg": draw(cam.azimuth_deg, rng, True),
        "camera_fov_deg": draw(cam.fov_deg, rng, True),
        "camera_target_x": draw(cam.target_jitter, rng, True),
        "camera_target_y": draw(cam.target_jitter, rng, True),
        "camera_target_z": draw(cam.target_jitter, rng, True),
    }
    for k in range(li.count):
        p[f"light{k}_distance"] = draw(li.distance, rng, True)
        p[f"light{k}_elevation_deg"] = draw(li.elevation_deg, rng, True)
        p[f"light{k}_azimuth_deg"] = draw(li.azimuth_deg, rng, True)
        p[f"light{k}_intensity"] = draw(li.intensity, rng, True)
    p["ambient"] = draw(li.ambient, rng, True)
    length, width = td.params["strip_length"], td.params["strip_width"]
    along = 256
    strip_tex = _texture(cfg.strip_texture, rng, (length, width), (max(8, round(along * width / length)), along), "strip", p)
    hx, hy = cfg.table.half_extents
    table_tex = _texture(cfg.table_texture, rng, (2 * hx, 2 * hy), (round(256 * hy / hx), 256), "table", p)
    p["table_hidden"] = float(rng.uniform() < cfg.table.hidden_probability)
    size = (cam.height, cam.width)
    q = cfg.photo_probability
    if backgrounds and q > 0 and (q >= 1 or rng.uniform() < q):
        k = int(rng.integers(len(backgrounds)))
        p["background_kind"], p["background_index"] = 0.0, float(k)
        bg = appearance.picture_background(backgrounds[k], size, rng)
    else:
        kind = int(rng.integers(1, len(appearance.BACKGROUND_KINDS)))
        p["background_kind"], p["background_index"] = float(kind), -1.0
        bg = appearance.procedural_background(appearance.BACKGROUND_KINDS[kind], size, rng)
    return FrameDraw(p, bg, strip_tex, table_tex)


def frame_intrinsics(cfg: DictConfig, fov_deg: float) -> Intrinsics:
    """Square pixels, principal point at the image centre, vertical field of view ``fov_deg``."""
    w, h = cfg.camera.width, cfg.camera.height
    f = (h / 2) / np.tan(np.radians(fov_deg) / 2)
    return Intrinsics(f, f, w / 2, h / 2, w, h)


def spherical(centre: np.ndarray, distance: float, elevation_deg: float, azimuth_deg: float) -> np.ndarray:
    el, az = np.radians(elevation_deg), np.radians(azimuth_deg)
    return centre + distance * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


# ---------------------------------------------------------------------------------------
# The simulation


class StripWorld(World):
    """A fresh PyBullet connection holding one strip scene; files in a private temp dir.

    ``hold_fixed_end`` (the folding environment's option; the dataset's scene has it off): the
    fixed end's nodes are anchored to a body (`HOLDER_MASS`) that a fixed constraint holds in place,
    instead of to the world, so that `fixed_end_force` can read the force that keeps the end
    fixed (the anchors to the world report none)."""

    def __init__(self, cfg: DictConfig, td: TrajectoryDraw, hold_fixed_end: bool = False):
        super().__init__(cfg.sim.dt, prefix="laundrylab-strip-")
        pb, c = self.pb, self.cid
        self.cfg, self.td = cfg, td
        p = td.params
        L, W = p["strip_length"], p["strip_width"]
        margin = cfg.cloth.collision_margin

        hx, hy = cfg.table.half_extents
        self.table_centre = np.array([L / 2, 0.0, -TABLE_DEPTH])
        qv, quv, qf = strip_grid((2, 2), 2 * hx, 2 * hy)
        write_obj(self.tmp / "table.obj", qv - [hx, 0, 0], quv, qf)
        table_col = pb.createCollisionShape(
            pb.GEOM_BOX, halfExtents=[hx, hy, 0.02], collisionFramePosition=[0, 0, -0.02], physicsClientId=c
        )
        table_vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(self.tmp / "table.obj"), physicsClientId=c)
        self.table = pb.createMultiBody(0, table_col, table_vis, basePosition=self.table_centre.tolist(), physicsClientId=c)
        pb.changeDynamics(self.table, -1, lateralFriction=p["table_friction"], physicsClientId=c)

        sv, _, sf = strip_grid(tuple(cfg.cloth.sim_nodes), L, W)
        vv, vuv, vf = strip_grid(tuple(cfg.cloth.visual_nodes), L, W)
        write_obj(self.tmp / "sim.obj", sv, None, sf)
        write_obj(self.tmp / "visual.obj", vv, vuv, vf)
        self.strip = pb.loadSoftBody(
            str(self.tmp / "visual.obj"),
            simFileName=str(self.tmp / "sim.obj"),
            basePosition=[0, 0, 0],
            mass=p["strip_mass"],
            useNeoHookean=0,
            useMassSpring=1,
            useBendingSprings=1,
            springElasticStiffness=p["strip_stiffness"],
            springDampingStiffness=p["strip_damping"],
            springDampingAllDirections=1,
            springBendingStiffness=p["strip_bending"],
            useSelfCollision=int(cfg.cloth.self_collision),
            frictionCoeff=p["strip_friction"],
            collisionMargin=margin,
            useFaceContact=1,
            physicsClientId=c,
        )
        rest = self.sim_nodes()
        if rest.shape != sv.shape or np.abs(rest - sv).max() > 1e-6:
            raise RuntimeError("PyBullet reordered the strip's simulation nodes; the labels would be wrong")
        self.rest = rest
        na, nc = cfg.cloth.sim_nodes
        self.sim_mid = (nc // 2) * na + np.arange(na)  # middle row, from the fixed end
        self.fixed = np.flatnonzero(np.isclose(sv[:, 0], 0.0))
        moving = np.flatnonzero(np.isclose(sv[:, 0], L))
        self.holder = self.hold = None
        if hold_fixed_end:
            shape = pb.createCollisionShape(pb.GEOM_SPHERE, radius=0.005, physicsClientId=c)
            self.holder = pb.createMultiBody(HOLDER_MASS, shape, -1, basePosition=sv[self.fixed].mean(0).tolist(), physicsClientId=c)
            pb.setCollisionFilterGroupMask(self.holder, -1, 0, 0, physicsClientId=c)
            self.hold = pb.createConstraint(self.holder, -1, -1, -1, pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
                                            sv[self.fixed].mean(0).tolist(), physicsClientId=c)  # fmt: skip
            pb.changeConstraint(self.hold, maxForce=1e4, physicsClientId=c)
        for k in self.fixed:
            pb.createSoftBodyAnchor(self.strip, int(k), -1 if self.holder is None else self.holder, -1, physicsClientId=c)
        grip = sv[moving].mean(axis=0)
        shape = pb.createCollisionShape(pb.GEOM_SPHERE, radius=0.005, physicsClientId=c)
        self.grip = pb.createMultiBody(0.05, shape, -1, basePosition=grip.tolist(), physicsClientId=c)
        pb.setCollisionFilterGroupMask(self.grip, -1, 0, 0, physicsClientId=c)
        pb.changeDynamics(self.grip, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=c)
        for k in moving:
            pb.createSoftBodyAnchor(self.strip, int(k), self.grip, -1, physicsClientId=c)
        self.grip_offset = grip - td.path[0]
        self.thickness = margin  # how high the flat strip rests above the table (m)
        self.table_depth = TABLE_DEPTH  # the table top's depth below the strip frame's z = 0 (m)

        # visual corners -> visual vertices (corner order = the OBJ's face order, checked)
        van, vcn = cfg.cloth.visual_nodes
        corners = vf.ravel()
        first = np.full(len(vv), -1)
        first[corners[::-1]] = np.arange(len(corners))[::-1]
        mid_vertices = (vcn // 2) * van + np.arange(van)
        self.mid_corners = first[mid_vertices]
        self.vertex_corners = first
        got = self.visual_corners()
        if len(got) != len(corners) or np.abs(got[self.mid_corners][:, :2] - vv[mid_vertices][:, :2]).max() > 1e-5:
            raise RuntimeError("PyBullet returned the visual mesh in another order; the labels would be wrong")
        self._textures: list[int] = []

    def fixed_end_force(self) -> np.ndarray:
        """(3,) N, strip frame: the force the fixed constraint applied to the holder in the last
        step, less the holder's weight: what keeps the fixed end in place (x: along the strip;
        negative when the strip pulls the end towards +x). Needs ``hold_fixed_end``."""
        if self.hold is None:
            raise RuntimeError("fixed_end_force needs StripWorld(..., hold_fixed_end=True)")
        f = np.asarray(self.pb.getConstraintState(self.hold, physicsClientId=self.cid)[:3], np.float64)
        return f - np.array([0.0, 0.0, HOLDER_MASS * 9.81])

    def sim_nodes(self) -> np.ndarray:
        pb = self.pb
        return np.asarray(pb.getMeshData(self.strip, -1, flags=pb.MESH_DATA_SIMULATION_MESH, physicsClientId=self.cid)[1], np.float64)

    def visual_corners(self) -> np.ndarray:
        return np.asarray(self.pb.getMeshData(self.strip, -1, physicsClientId=self.cid)[1], np.float64)

    def midline(self) -> np.ndarray:
        """(241, 3) label points, strip frame, m."""
        return self.visual_corners()[self.mid_corners]

    def visual_vertices(self) -> np.ndarray:
        """(241 * across, 3) m: the drawn mesh's vertices (`strip_grid` order of ``visual_nodes``)."""
        return self.visual_corners()[self.vertex_corners]

    def grip_position(self) -> np.ndarray:
        return np.asarray(self.pb.getBasePositionAndOrientation(self.grip, physicsClientId=self.cid)[0], np.float64)

    def advance(self, start: np.ndarray, end: np.ndarray) -> float:
        """Simulate one frame, moving the end from ``start`` to ``end`` (m) in equal sub-steps
        with velocity control; returns the tracking error (m) at the frame's end."""
        pb, sim = self.pb, self.cfg.sim
        n = sim.steps_per_frame
        for s in range(1, n + 1):
            target = start + (end - start) * s / n + self.grip_offset
            v = (target - self.grip_position()) / sim.dt
            pb.resetBaseVelocity(self.grip, v.tolist(), [0, 0, 0], physicsClientId=self.cid)
            pb.stepSimulation(physicsClientId=self.cid)
        return float(np.linalg.norm(self.grip_position() - (end + self.grip_offset)))

    def render(self, pose: np.ndarray, intr: Intrinsics, fd: FrameDraw) -> tuple[np.ndarray, np.ndarray]:
        """Albedo (H, W, 3) uint8 and z-depth (H, W) m of one frame (far where nothing is seen)."""
        for body, tex, name in ((self.strip, fd.strip_texture, "s"), (self.table, fd.table_texture, "t")):
            apply_texture(self, body, tex, f"{name}{len(self._textures)}")
            self._textures.append(name)
        cam = self.cfg.camera
        return camera_image(self, pose, intr, cam.near, cam.far)


def contact_gap(cloth) -> float:
    """m: how close the midline points of two layers of strip model ``cloth`` (the scene's
    ``cloth`` node) come when they touch, plus a margin: MuJoCo's flex, two vertex radii plus
    `CONTACT_SLACK` (a layer lies unevenly over its segments); PyBullet's, two collision
    margins. The folding environment's ``contact_gap_m`` for that model."""
    if cloth.engine == "mujoco":
        return 2 * float(cloth.flex_radius) + CONTACT_SLACK
    return 2 * float(cloth.collision_margin)


def make_world(cfg, td: TrajectoryDraw, hold_fixed_end: bool = False) -> StripWorld | FlexStripWorld:
    """The strip scene's world for ``cfg.cloth.engine``: `FlexStripWorld` (``"mujoco"``) or
    `StripWorld` (``"pybullet"``). Both offer ``advance``, ``sim_nodes``, ``midline``,
    ``fixed_end_force``, ``render``, ``close`` and ``rest``, ``fixed``, ``sim_mid``,
    ``thickness``, ``table_depth``."""
    engine = cfg.cloth.engine
    if engine == "mujoco":
        return FlexStripWorld(cfg, td, hold_fixed_end)
    if engine == "pybullet":
        return StripWorld(cfg, td, hold_fixed_end)
    raise ValueError(f"cloth.engine must be 'mujoco' or 'pybullet', got {engine!r}")


def _masked_normals(points: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Normals (H, W, 3) of the masked pixels of a point grid (H, W, 3), from differences to
    masked neighbours only (one-sided at the mask's edge), so that the strip's shading
    ignores the table behind its outline. Unmasked pixels get arbitrary values."""

    def diff(axis: int) -> np.ndarray:
        fwd = np.diff(points, axis=axis)
        ok = mask[1:] & mask[:-1] if axis == 0 else mask[:, 1:] & mask[:, :-1]
        fwd *= ok[..., None]
        out = np.zeros_like(points)
        if axis == 0:
            out[1:] += fwd
            out[:-1] += fwd
        else:
            out[:, 1:] += fwd
            out[:, :-1] += fwd
        return out

    n = np.cross(diff(1), diff(0))
    return n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)


#: m above the table top from which a rendered surface point counts as strip (the only
#: object above the table): the mask comes from the depth image, not a segmentation pass.
STRIP_HEIGHT_THRESHOLD = 0.0004


def compose(
    cfg, world: StripWorld | FlexStripWorld, pose: np.ndarray, intr: Intrinsics, fd: FrameDraw, centre: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The frame's RGB (H, W, 3) uint8 and strip mask (H, W) uint8."""
    albedo, depth = world.render(pose, intr, fd)
    pts = (backproject(depth, intr).astype(np.float32) @ pose[:3, :3].T.astype(np.float32)) + pose[:3, 3].astype(np.float32)
    seen = depth < 0.999 * cfg.camera.far
    strip = seen & (pts[..., 2] > STRIP_HEIGHT_THRESHOLD - world.table_depth)
    table = seen & ~strip
    p, li = fd.params, cfg.lights
    lit = strip | table if not p["table_hidden"] else strip
    normals = np.zeros_like(pts)
    normals[..., 2] = 1.0  # the table top
    normals[strip] = _masked_normals(pts, strip)[strip]
    lights = np.array(
        [spherical(centre, p[f"light{k}_distance"], p[f"light{k}_elevation_deg"], p[f"light{k}_azimuth_deg"]) for k in range(li.count)]
    ).reshape(-1, 3)
    power = np.array([p[f"light{k}_intensity"] for k in range(li.count)])
    rgb = fd.background.copy()
    rgb[lit] = appearance.shade(albedo[lit], pts[lit], normals[lit], pose[:3, 3], lights, power, p["ambient"], li.reference_distance)
    return rgb, strip.astype(np.uint8)


def render_frame(cfg, world: StripWorld | FlexStripWorld, td: TrajectoryDraw, seed: int, frame: int, backgrounds: list, mid: np.ndarray):
    """Frame ``frame``'s randomised view of the strip whose midline is ``mid`` (241, 3) m:
    (`FrameDraw`, strip_from_camera pose (4, 4), `Intrinsics`, RGB (H, W, 3) uint8, mask (H, W)
    uint8). The camera aims at the midline's bounding-box centre plus the drawn offset."""
    fd = sample_frame(cfg, td, seed, frame, backgrounds)
    p = fd.params
    centre = 0.5 * (mid.min(axis=0) + mid.max(axis=0))
    target = centre + [p["camera_target_x"], p["camera_target_y"], p["camera_target_z"]]
    eye = spherical(target, p["camera_distance"], p["camera_elevation_deg"], p["camera_azimuth_deg"])
    pose = look_at_pose(eye, target)
    intr = frame_intrinsics(cfg, p["camera_fov_deg"])
    rgb, mask = compose(cfg, world, pose, intr, fd, centre)
    return fd, pose, intr, rgb, mask


def _layer_checks(mid: np.ndarray, half_width: float, skip: int = 4) -> tuple[float, int]:
    """Layer diagnostics of a midline polyline (N, 3), strip frame (m): the smallest vertical
    gap between non-neighbouring parts that overlap in x, and the number of segment pairs
    that cross in the x-z plane where they are less than ``half_width`` apart in y (one
    layer passing through the other; a lateral offset larger than that is no contact).
    Parts closer than ``skip`` segments along the strip are not compared: a fold tighter
    than the simulation mesh (17 mm segments) zigzags within a few segments, which is the
    mesh's resolution, not one layer passing through another."""
    x, z = mid[:, 0], mid[:, 2]
    n = len(mid)
    i = np.arange(n)[:, None]
    j = np.arange(n - 1)[None, :]
    far = (j < i - skip) | (j > i + skip - 1)
    x0, x1 = x[:-1][None, :], x[1:][None, :]
    lo, hi = np.minimum(x0, x1), np.maximum(x0, x1)
    inside = far & (x[:, None] >= lo) & (x[:, None] <= hi) & (hi - lo > 1e-9)
    t = np.where(inside, (x[:, None] - x0) / np.where(hi - lo > 1e-9, x1 - x0, 1.0), 0.0)
    zj = z[:-1][None, :] + t * (z[1:] - z[:-1])[None, :]
    gaps = np.abs(z[:, None] - zj)
    gap = float(gaps[inside].min()) if inside.any() else 1.0
    # segment crossings in x-z: p + t r = q + s e
    si, sj = np.triu_indices(n - 1, k=skip + 1)
    p, r = mid[:-1][si], (mid[1:] - mid[:-1])[si]
    q, e = mid[:-1][sj], (mid[1:] - mid[:-1])[sj]

    def cross2(a, b):
        return a[:, 0] * b[:, 2] - a[:, 2] * b[:, 0]

    den = cross2(r, e)
    ok = np.abs(den) > 1e-15
    den = np.where(ok, den, 1.0)
    ta, sb = cross2(q - p, e) / den, cross2(q - p, r) / den
    hit = ok & (ta > 0) & (ta < 1) & (sb > 0) & (sb < 1)
    dy = np.abs((p[:, 1] + ta * r[:, 1]) - (q[:, 1] + sb * e[:, 1]))
    return gap, int(np.sum(hit & (dy < half_width)))


def check_length(stretch: float, checks, where: str) -> None:
    """`PhysicsFailure` "stretch" when the midline is longer than its rest length by more
    than ``checks.max_stretch`` (a pull), "compression" when shorter by more than
    ``checks.max_compression`` (a push the strip did not buckle under); ``stretch`` is the
    relative change of its length."""
    if stretch > checks.max_stretch:
        raise PhysicsFailure("stretch", f"midline length changed by {stretch:+.1%} {where}")
    if -stretch > checks.max_compression:
        raise PhysicsFailure("compression", f"midline length changed by {stretch:+.1%} {where}")


@dataclass
class StripResult:
    rgb: np.ndarray  # (F, H, W, 3) uint8
    mask: np.ndarray  # (F, H, W) uint8
    midline: np.ndarray  # (F, 241, 3) float32 m, strip frame
    camera_pose: np.ndarray  # (F, 4, 4) float32 strip_from_camera
    camera_intrinsics: np.ndarray  # (F, 4) float32
    params: dict[str, np.ndarray]  # name -> (F,)
    diagnostics: dict[str, np.ndarray]
    cpu_seconds: dict[str, float]


def simulate(cfg: DictConfig, td: TrajectoryDraw, seed: int, backgrounds: list[Path]) -> StripResult:
    """Run one trajectory and render its frames. Raises `PhysicsFailure` on failed checks."""
    sim, ch = cfg.sim, cfg.checks
    F, H, W = sim.frames, cfg.camera.height, cfg.camera.width
    out_rgb = np.empty((F, H, W, 3), np.uint8)
    out_mask = np.empty((F, H, W), np.uint8)
    out_mid = np.empty((F, cfg.cloth.visual_nodes[0], 3), np.float32)
    poses = np.empty((F, 4, 4), np.float32)
    intrs = np.empty((F, 4), np.float32)
    params = {k: np.empty(F, np.float32) for k in PARAM_NAMES}
    diag = {k: np.empty(F, np.float32) for k in DIAGNOSTIC_NAMES}
    cpu = {"setup": 0.0, "sim": 0.0, "render": 0.0}
    t0 = time.process_time()
    world = make_world(cfg, td)
    rest_len = td.params["strip_length"]
    lifted = np.zeros(len(world.rest), bool)  # nodes that have left the table so far
    try:
        cpu["setup"] = time.process_time() - t0
        for f in range(F):
            t0 = time.process_time()
            err = 0.0
            if f > 0:
                a = td.path[min(f - 1, sim.move_frames)]
                b = td.path[min(f, sim.move_frames)]
                err = world.advance(a, b)
            nodes = world.sim_nodes()
            if not np.all(np.isfinite(nodes)):
                raise PhysicsFailure("nan", f"non-finite node at frame {f}")
            big = float(np.abs(nodes).max())
            if big > ch.max_coordinate:
                raise PhysicsFailure("explosion", f"|coordinate| {big:.3g} m at frame {f}")
            mid_sim = nodes[world.sim_mid]
            stretch = paths.length(mid_sim) / rest_len - 1.0
            check_length(stretch, ch, f"at frame {f}")
            fixed = float(np.linalg.norm(nodes[world.fixed] - world.rest[world.fixed], axis=1).max())
            if fixed > ch.fixed_end_tolerance:
                raise PhysicsFailure("fixed_end", f"fixed end moved {fixed * 1e3:.1f} mm at frame {f}")
            if err > ch.max_tracking_error:
                raise PhysicsFailure("tracking", f"moving end {err * 1e3:.1f} mm off its path at frame {f}")
            gap, crossings = _layer_checks(mid_sim, td.params["strip_width"] / 2)
            if crossings:
                raise PhysicsFailure("interpenetration", f"{crossings} midline segment pairs cross at frame {f}")
            lifted |= nodes[:, 2] > 1.5 * world.thickness - world.table_depth
            resting = ~lifted
            slip = float(np.linalg.norm((nodes - world.rest)[resting, :2], axis=1).max()) if resting.any() else 0.0
            mid = world.midline()
            cpu["sim"] += time.process_time() - t0

            t0 = time.process_time()
            fd, pose, intr, out_rgb[f], out_mask[f] = render_frame(cfg, world, td, seed, f, backgrounds, mid)
            p = fd.params
            out_mid[f] = mid
            poses[f] = pose
            intrs[f] = intr.as_array()[:4]
            for k in TRAJECTORY_PARAMS:
                params[k][f] = td.params[k]
            for k in FRAME_PARAMS:
                params[k][f] = p[k]
            diag["stretch"][f] = stretch
            diag["fixed_end_offset"][f] = fixed
            diag["tracking_error"][f] = err
            diag["layer_gap"][f] = gap
            diag["layer_crossings"][f] = crossings
            diag["slip"][f] = slip
            diag["edge_on_points"][f] = edge_on_points(world.visual_vertices(), tuple(cfg.cloth.visual_nodes), mid, pose, intr)
            cpu["render"] += time.process_time() - t0
    finally:
        world.close()
    return StripResult(out_rgb, out_mask, out_mid, poses, intrs, params, diag, cpu)


def plain(cfg: DictConfig) -> Any:
    """A read-only copy of ``cfg`` as nested namespaces (attribute access as on the config)."""
    from types import SimpleNamespace

    def conv(x):
        if isinstance(x, dict):
            return SimpleNamespace(**{k: conv(v) for k, v in x.items()})
        if isinstance(x, list):
            return [conv(v) for v in x]
        return x

    return conv(OmegaConf.to_container(cfg, resolve=True))


def background_pictures(cfg) -> tuple[list[str], list[Path], str]:
    """The pictures a strip scene config draws backgrounds from: (names as stored in the file's
    ``backgrounds`` attribute, files, a log line saying which and how often)."""
    q = float(cfg.photo_probability)
    procedural = "procedural backgrounds (noise, gradients, shapes, stripes)"
    if q <= 0:
        return [], [], f"strip: photo_probability=0; {procedural} only"
    if cfg.backgrounds_dir:
        files = appearance.list_backgrounds(cfg.backgrounds_dir)
        names = [str(p.relative_to(cfg.backgrounds_dir)) for p in files]
        return names, files, (f"strip: {q:.0%} of frames on {len(files)} background pictures from {cfg.backgrounds_dir}, "
                              f"the rest on {procedural}")  # fmt: skip
    photos = appearance.sample_photos()
    return ([n for n, _ in photos], [f for _, f in photos],
            f"strip: no backgrounds_dir given; {q:.0%} of frames on scikit-image's {len(photos)} bundled "
            f"photographs (CC0 / public domain), the rest on {procedural}")  # fmt: skip


class StripScene:
    """The strip scene as the writer sees it (`synth.writer.Scene`): one item = one trajectory."""

    name = "strip"
    count_key = "num_trajectories"
    default_shard_size = 2
    isolate = True

    def __init__(self, cfg: DictConfig, randomize: bool):
        self.cfg = plain(cfg)  # DictConfig attribute access cost ~10% of a frame
        self.rows_per_item = int(cfg.sim.frames)
        self.background_names, self.backgrounds, note = background_pictures(cfg)
        self.notes = [note]

    def fields(self) -> list[Field]:
        c = self.cfg
        return strip_fields(c.camera.height, c.camera.width, c.cloth.visual_nodes[0], PARAM_NAMES, DIAGNOSTIC_NAMES)

    def make(self, index: int, seed: int, attempt: int) -> Item:
        td = sample_trajectory(self.cfg, index, np.random.default_rng(seed))
        r = simulate(self.cfg, td, seed, self.backgrounds)
        F = self.rows_per_item
        arrays = {
            "rgb": r.rgb,
            "mask": r.mask,
            "midline": r.midline,
            "path_type": np.full(F, int(td.path_type), np.uint8),
            "trajectory": np.full(F, index, np.int32),
            "frame": np.arange(F, dtype=np.int16),
            "camera_pose": r.camera_pose,
            "camera_intrinsics": r.camera_intrinsics,
            "seed": np.full(F, seed, np.int64),
            "diagnostics/attempts": np.full(F, attempt + 1, np.float32),
        }
        for k, v in r.params.items():
            arrays[f"params/{k}"] = v
        for k, v in r.diagnostics.items():
            arrays[f"diagnostics/{k}"] = v
        d = r.diagnostics
        note = (
            f"{td.path_type.name} L={td.params['strip_length']:.3f} stretch<={np.abs(d['stretch']).max():.2%} "
            f"fixed<={d['fixed_end_offset'].max() * 1e3:.2f}mm gap>={d['layer_gap'].min() * 1e3:.2f}mm slip<={d['slip'].max() * 1e3:.1f}mm"
        )
        return Item(arrays, note, r.cpu_seconds)

    def file_attrs(self) -> dict:
        return {
            "schema_version": STRIP_SCHEMA_VERSION,
            "dataset": "strip",
            "frames_per_trajectory": int(self.cfg.sim.frames),
            "fps": 1.0 / (self.cfg.sim.dt * self.cfg.sim.steps_per_frame),
            "path_types": json.dumps({t.name: int(t) for t in paths.PathType}),
            "background_kinds": json.dumps(list(appearance.BACKGROUND_KINDS)),
            "backgrounds": json.dumps(self.background_names),
            "param_units": json.dumps(PARAM_UNITS, sort_keys=True),
            "diagnostic_units": json.dumps(DIAGNOSTIC_UNITS, sort_keys=True),
        }

    def validate(self, f, path: str) -> list[str]:
        return validate_strip(f, path)

    def summary(self, f) -> dict:
        return strip_summary(f)

    def finalize(self, path) -> None:
        from datasets.splits import make_split

        make_split(path)


def strip_summary(f) -> dict:
    """Counts per path type, redraws, and the physics diagnostics of a strip file."""
    pt = f["path_type"][:]
    traj = f["trajectory"][:]
    redraws = json.loads(f.attrs.get("redraws", "[]"))
    reasons: dict[str, int] = {}
    for _, rs in redraws:
        for r in rs:
            reasons[r] = reasons.get(r, 0) + 1
    d = {k: f[f"diagnostics/{k}"][:].astype(np.float64) for k in DIAGNOSTIC_NAMES}
    overlap = d["layer_gap"] < 1.0
    mask_px = np.array([f["mask"][i].sum() for i in range(0, len(pt), max(1, len(pt) // 200))])
    return {
        "num_frames": int(len(pt)),
        "num_trajectories": int(len(np.unique(traj))),
        "frames_per_path_type": {t.name: int((pt == int(t)).sum()) for t in paths.PathType},
        "redrawn_trajectories": len(redraws),
        "redraws_by_reason": reasons,
        "stretch_max_abs": round(float(np.abs(d["stretch"]).max()), 6),
        "stretch_p99_abs": round(float(np.quantile(np.abs(d["stretch"]), 0.99)), 6),
        "fixed_end_offset_max_m": round(float(d["fixed_end_offset"].max()), 6),
        "tracking_error_max_m": round(float(d["tracking_error"].max()), 6),
        "layer_gap_min_m": round(float(d["layer_gap"][overlap].min()), 6) if overlap.any() else None,
        "layer_gap_p01_m": round(float(np.quantile(d["layer_gap"][overlap], 0.01)), 6) if overlap.any() else None,
        "frames_with_overlapping_layers": int(overlap.sum()),
        "layer_crossings": int(d["layer_crossings"].sum()),
        "slip_max_m": round(float(d["slip"].max()), 6),
        "frames_with_edge_on_points": int((d["edge_on_points"] > 0).sum()),
        "edge_on_points_mean": round(float(d["edge_on_points"].mean()), 3),
        "slip_mean_final_m": round(float(d["slip"][f["frame"][:] == f["frame"][:].max()].mean()), 6),
        "table_hidden_fraction": round(float(f["params/table_hidden"][:].mean()), 6),
        "checker_fraction_strip": round(float(f["params/strip_checker"][:].mean()), 6),
        "mask_pixels_mean_sampled": round(float(mask_px.mean()), 2),
    }
