"""Structured-config schemas of `python -m synth` (Hydra), and the checks run before any work.

These dataclasses are the single source of every default, unit and type of the synth config;
the YAML files do not restate them. The wiring is Hydra's "structured config as schema"
pattern (Hydra >= 1.1): `register` stores each dataclass in the ConfigStore under a name of
its own (``synth_schema``, ``dataset/hanging_schema``, ``dataset/strip_schema``), and the
YAML file of the same place names it first in its defaults list, e.g.
``configs/dataset/hanging.yaml``::

    defaults:
      - hanging_schema
      - _self_

Hydra composes the schema (typed nodes, every default, key order of the dataclass), then
merges the YAML file on top of it. So a YAML file holds only what is not a default of its
dataclass (today: the top-level ``backgrounds_dir`` forwarded into the strip scene, and the
``hydra:`` settings of ``configs/synth.yaml``), plus the schema selection. The YAML files stay,
rather than registering the dataclasses as the options ``dataset/hanging`` and
``dataset/strip`` themselves: the ``dataset`` group's options are then files a reader finds
under ``configs/dataset/``, and the wiring of one option to the rest of the config (the
``backgrounds_dir`` interpolation) stays in that option's file instead of becoming a default
of `StripConfig`, which would tie the scene's schema to a top-level key. Change a default
here, never by adding a value to a YAML file that the dataclass also holds (a test refuses
YAML values equal to the schema's default).

Typing: an unknown key or a value of the wrong type, e.g. a scalar where a bounded normal
`Dist` is expected (``dataset.cloth.side=3``), fails at composition with Hydra's message
naming the key; value ranges (negative counts, negative sigmas, bounds in the wrong order)
are checked by `check`.

Units: metres, kilograms, seconds, radians unless a field says otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf


class Preset(str, Enum):
    """``thesis``: every physical and visual parameter at its nominal value, no sensor noise;
    only the grasp vertex and p0 are random, as in the thesis. ``randomized``: domain
    randomisation, every parameter drawn from its bounded normal."""

    thesis = "thesis"
    randomized = "randomized"


@dataclass
class Dist:
    """A bounded normal: N(mean, std) truncated to [low, high] (by redrawing). Under the
    ``thesis`` preset only ``mean`` is used."""

    mean: float = MISSING
    std: float = 0.0
    low: float | None = None
    high: float | None = None


def _d(mean: float, std: float = 0.0, low: float | None = None, high: float | None = None) -> Dist:
    """A `Dist` field with this default (a fresh instance per config)."""
    return field(default_factory=lambda: Dist(mean, std, low, high))


@dataclass
class ClothConfig:
    """Square cloth: ``vertices`` x ``vertices`` grid of side ``side`` (m), mass-spring model."""

    vertices: int = 12  # 12 x 12 grid, as the original
    side: Dist = _d(0.479, 0.04, 0.35, 0.6)  # m
    mass: Dist = _d(0.5, 0.1, 0.2, 1.0)  # kg, whole cloth
    stiffness: Dist = _d(60.0, 10.0, 30.0, 90.0)  # N/m, springElasticStiffness
    bending: Dist = _d(0.5, 0.2, 0.05, 1.5)  # springBendingStiffness
    damping: Dist = _d(0.05, 0.015, 0.02, 0.15)  # springDampingStiffness
    friction: Dist = _d(0.5, 0.1, 0.2, 1.0)  # frictionCoeff (cloth side of the product: x the body's lateralFriction)
    collision_margin: float = 0.006  # m (PyBullet's default 0.02 floats the cloth)
    self_collision: bool = False  # true: one fresh process per example


@dataclass
class HangerConfig:
    """The aluminium-extrusion rack: top bar along world y at x = 0, top face at
    ``bar_top`` (m); uprights at the bar ends; feet along x. Jitter is a rigid offset of the
    whole rack."""

    bar_top: float = 1.0
    profile: float = 0.04  # m, square section of the extrusion
    span_y: list[float] = field(default_factory=lambda: [-0.54, 0.50])
    span_x: list[float] = field(default_factory=lambda: [-0.27, 0.25])
    friction: Dist = _d(0.25, 0.08, 0.05, 0.6)  # lateralFriction (rigid side of the product); calibrated, see docs/hang.md
    x: Dist = _d(0.0, 0.01, -0.03, 0.03)
    y: Dist = _d(0.0, 0.01, -0.03, 0.03)
    z: Dist = _d(0.0, 0.01, -0.03, 0.03)
    yaw: Dist = _d(0.0, 0.02, -0.06, 0.06)


@dataclass
class CameraConfig:
    """Fixed pinhole camera (thesis 3.3): Blender pose plus jitter of its position (m) and
    of each Euler angle (rad)."""

    width: int = 320
    height: int = 240
    fx: float = 288.6
    fy: float = 288.6
    cx: float = 160.0
    cy: float = 120.0
    near: float = 0.1
    far: float = 100.0
    position: list[float] = field(default_factory=lambda: [0.864, 1.036, 0.873])  # m, world
    euler_xyz: list[float] = field(default_factory=lambda: [1.793, 0.005, 2.331])  # rad, Blender XYZ Euler
    dx: Dist = _d(0.0, 0.02, -0.05, 0.05)
    dy: Dist = _d(0.0, 0.02, -0.05, 0.05)
    dz: Dist = _d(0.0, 0.02, -0.05, 0.05)
    droll: Dist = _d(0.0, 0.01, -0.03, 0.03)
    dpitch: Dist = _d(0.0, 0.01, -0.03, 0.03)
    dyaw: Dist = _d(0.0, 0.01, -0.03, 0.03)


@dataclass
class SensorConfig:
    """Structured-light depth noise (see `synth.sensor`). Off under the ``thesis`` preset."""

    noise_scale: Dist = _d(1.0, 0.3, 0.3, 2.0)  # x the axial sigma model
    grazing_deg: Dist = _d(78.0, 3.0, 70.0, 85.0)  # drop pixels seen beyond this angle
    edge_dropout: Dist = _d(0.5, 0.15, 0.1, 0.9)  # P(drop) of a pixel on a depth edge
    edge_jump: float = 0.05  # m, neighbour depth difference that makes an edge


@dataclass
class SimConfig:
    """Integration and the phases of one example (times in simulated seconds)."""

    dt: float = 1.0 / 144.0  # 6 steps per 24 fps frame
    substeps: int = 1
    settle_speed: float = 0.05  # m/s: held cloth counts as still below this max vertex speed
    settle_check_every: float = 0.05  # s
    settle_min_time: float = 0.5
    settle_max_time: float = 4.0
    fps: float = 24.0
    num_samples: int = 51


@dataclass
class GraspConfig:
    """p0 ~ N(mean, std) (m, world frame): where the grasped vertex is held."""

    mean: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.5])
    std: list[float] = field(default_factory=lambda: [0.01, 0.4, 0.2])


@dataclass
class PhysicsChecks:
    """Thresholds of the physics-failure detector; a failing draw is redrawn."""

    max_coordinate: float = 5.0  # m: explosions show as huge coordinates, not NaN
    floor_tolerance: float = 0.03  # m below z = 0 (transient impact penetration is less)
    bar_tolerance: float = 0.01  # m: how deep inside the bar a vertex may be
    max_attempts: int = 20


@dataclass
class HangingConfig:
    """The hanging scene (thesis 3.3). The ``thesis`` preset uses the means of the bounded
    normals only; ``preset=randomized`` draws them."""

    name: str = "hanging"
    schema_version: int = 1
    t_floor: float = 0.81
    cloth: ClothConfig = field(default_factory=ClothConfig)
    hanger: HangerConfig = field(default_factory=HangerConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    grasp: GraspConfig = field(default_factory=GraspConfig)
    checks: PhysicsChecks = field(default_factory=PhysicsChecks)


#: the strip's simulators (`StripClothConfig.engine`)
STRIP_ENGINES = ("mujoco", "pybullet")


@dataclass
class StripClothConfig:
    """The cloth strip: ``length`` (along x) by ``width`` (m), simulated by ``engine``:

    - ``"mujoco"`` (the default, chosen by the strip bake-off, docs/fold.md): MuJoCo's flex
      strip (`synth.scenes.strip_flex`) on a ``flex_nodes`` grid (along, across) of
      inextensible edges, shell bending of Young's modulus ``young`` (Pa, drawn per strip) and
      ``flex_thickness``, vertex contacts of ``flex_radius``; rendered by PyBullet's
      TinyRenderer as the mesh of its vertices;
    - ``"pybullet"``: PyBullet's mass-spring model on a coarse ``sim_nodes`` grid skinned to
      the ``visual_nodes`` grid (`synth.scenes.strip.StripWorld`), with ``stiffness``,
      ``bending``, ``damping`` and ``collision_margin``.

    Either way the label is the middle row of the ``visual_nodes`` grid (241 points)."""

    engine: str = "mujoco"

    length: Dist = _d(0.40, 0.05, 0.30, 0.50)  # m, along x
    width: Dist = _d(0.07, 0.015, 0.04, 0.10)  # m
    mass: Dist = _d(0.02, 0.005, 0.012, 0.035)  # kg, whole strip
    stiffness: Dist = _d(170.0, 25.0, 120.0, 220.0)  # springElasticStiffness; < 100 stretched > 3%, 300 exploded
    bending: Dist = _d(0.5, 0.2, 0.1, 1.2)  # springBendingStiffness
    damping: Dist = _d(0.1, 0.03, 0.03, 0.2)  # springDampingStiffness
    friction: Dist = _d(0.5, 0.15, 0.2, 1.0)  # frictionCoeff
    sim_nodes: list[int] = field(default_factory=lambda: [25, 3])  # coarse simulation mesh: 241 nodes along were unstable
    visual_nodes: list[int] = field(default_factory=lambda: [241, 3])  # skinned visual mesh; its middle row is the label
    collision_margin: float = 0.003  # m
    self_collision: bool = True  # without it the folded layers pass through each other
    # -- engine="mujoco" (drawn last, after the path's parameters: the PyBullet strip's draws stay as they were)
    # Pa: bending length (B / w)^(1/3) of 1.4-4.6 cm for the nominal strip (B = E t^3 / 12 (1 - nu^2),
    # w its weight per area, 7 N/m^2), the span of woven fabrics
    young: Dist = _d(2.0e6, 1.5e6, 2.0e5, 8.0e6)
    flex_nodes: list[int] = field(default_factory=lambda: [81, 3])  # 80 segments of 5 mm along a 0.4 m strip
    flex_radius: float = 0.0015  # m: vertex contact radius; the flat strip's mid-surface rests this high, a fold is 2 radii thick
    flex_thickness: float = 0.001  # m, the shell's (bending rigidity only)
    flex_poisson: float = 0.2
    flex_damping: float = 1.0e-4  # s, Rayleigh damping of the bending
    flex_iterations: int = 10  # constraint solver iterations per step (Newton's; it converges in 3 here)
    # the edge constraints' solref damping ratio (time constant 2 dt): a soft equality lags about
    # 2 zeta tau v per edge behind an end moved at v, which adds up along the strip (lifting the end
    # at 0.15 m/s: 1.0 stretched the midline 6%, 0.2 1.5%, 0.1 1.1%)
    flex_edge_damping_ratio: float = 0.1


@dataclass
class TableConfig:
    """The table top (z = 0 in the strip frame) around the strip; hidden in a share of renders."""

    half_extents: list[float] = field(default_factory=lambda: [0.6, 0.45])  # m, x and y, around the strip centre
    friction: Dist = _d(0.6, 0.15, 0.2, 1.0)  # lateralFriction
    hidden_probability: float = 0.2  # share of renders with the table replaced by the background


@dataclass
class FoldConfig:
    """The moving end's path from its rest point (length, 0, 0) to the place point
    (place_x_ratio x length, place_y, place_z); parameters of `pipelines.paths`."""

    # names of `pipelines.paths.PathType`, cycled by trajectory index (an unknown name: `check`).
    # list[str], not list[PathType]: the strip scene looks them up with PathType[name] on plain
    # to_container copies of this node, which would then hold enum members instead of names
    path_types: list[str] = field(default_factory=lambda: ["triangular", "circular", "trapezoidal", "polygonal"])
    place_x_ratio: Dist = _d(0.12, 0.05, 0.05, 0.3)  # place x / strip length; < 0.05 crushed the fixed end
    place_y: Dist = _d(0.0, 0.01, -0.02, 0.02)  # m
    place_z: float = 0.006  # m: two collision margins, on top of the lower layer
    height: Dist = _d(0.12, 0.03, 0.06, 0.2)  # m above the pick: triangular, trapezoidal
    apex: Dist = _d(0.5, 0.1, 0.3, 0.7)  # triangular apex, fraction of the distance
    alpha: Dist = _d(1.1, 0.15, 0.8, 1.45)  # rad, trapezoidal lift angle
    beta: Dist = _d(1.1, 0.15, 0.8, 1.45)  # rad, trapezoidal lowering angle
    height_ratio: Dist = _d(1.0, 0.15, 0.7, 1.3)  # circular and polygonal vertical semi-axis / R
    waypoints: Dist = _d(4.0, 1.0, 2.0, 7.0)  # polygonal interior waypoints (rounded)
    waypoint_jitter: Dist = _d(0.0, 0.08, -0.2, 0.2)  # x R, radial, per waypoint


@dataclass
class StripCameraConfig:
    """A camera pointed at the strip's centre (+ jitter) from a random distance, elevation and
    azimuth (degrees; azimuth about z from +x: 0 puts the camera on the +x side, beyond the
    moving end)."""

    width: int = 224
    height: int = 224
    fov_deg: Dist = _d(50.0, 4.0, 40.0, 60.0)  # vertical field of view
    distance: Dist = _d(0.65, 0.1, 0.5, 0.95)  # m from the target
    elevation_deg: Dist = _d(55.0, 15.0, 20.0, 88.0)
    azimuth_deg: Dist = _d(0.0, 90.0, -180.0, 180.0)
    target_jitter: Dist = _d(0.0, 0.02, -0.05, 0.05)  # m, per axis, around the strip centre
    near: float = 0.05
    far: float = 10.0


@dataclass
class LightsConfig:
    """``count`` point lights around the strip centre; intensity at ``reference_distance``
    (m), inverse-square beyond; Lambertian shading plus an ambient term."""

    count: int = 3
    distance: Dist = _d(1.2, 0.3, 0.5, 2.0)  # m from the strip centre
    elevation_deg: Dist = _d(55.0, 15.0, 15.0, 88.0)
    azimuth_deg: Dist = _d(0.0, 100.0, -180.0, 180.0)
    intensity: Dist = _d(0.6, 0.2, 0.1, 1.2)  # at reference_distance
    ambient: Dist = _d(0.25, 0.08, 0.05, 0.5)
    reference_distance: float = 1.0


@dataclass
class TextureConfig:
    """Uniform colour, or (with ``checker_probability``) a two-colour checkerboard whose
    square side is drawn (m). Colour channels in [0, 1]."""

    checker_probability: float = 0.5
    square: Dist = _d(0.03, 0.015, 0.005, 0.08)  # m
    channel: Dist = _d(0.5, 0.25, 0.0, 1.0)


@dataclass
class StripSimConfig:
    dt: float = 1.0 / 480.0  # s: 1/240 exploded with springs stiff enough not to stretch
    steps_per_frame: int = 8  # frames at 60 Hz of simulated time
    frames: int = 251
    move_frames: int = 231  # frames 1..move_frames move along the path; then the end holds


@dataclass
class StripChecks:
    """Physics checks per frame; a failing trajectory is redrawn."""

    max_stretch: float = 0.03  # relative lengthening of the midline (a pull)
    max_compression: float = 0.03  # relative shortening of the midline (a push that the strip does not buckle under)
    fixed_end_tolerance: float = 0.005  # m
    max_tracking_error: float = 0.002  # m, moving end vs its path
    max_coordinate: float = 2.0  # m
    max_attempts: int = 10


@dataclass
class StripConfig:
    """The strip-folding scene (thesis 6.4.1). Every bounded normal is drawn
    under both presets (domain randomisation is the thesis's method for this dataset) and
    stored per frame under ``params/``."""

    name: str = "strip"
    schema_version: int = 1
    cloth: StripClothConfig = field(default_factory=StripClothConfig)
    table: TableConfig = field(default_factory=TableConfig)
    fold: FoldConfig = field(default_factory=FoldConfig)
    camera: StripCameraConfig = field(default_factory=StripCameraConfig)
    lights: LightsConfig = field(default_factory=LightsConfig)
    strip_texture: TextureConfig = field(default_factory=TextureConfig)
    # square side in m: the table texture has 256 px over 1.2 m
    table_texture: TextureConfig = field(default_factory=lambda: TextureConfig(square=Dist(0.05, 0.03, 0.015, 0.15)))
    sim: StripSimConfig = field(default_factory=StripSimConfig)
    checks: StripChecks = field(default_factory=StripChecks)
    # a folder of background pictures; None: the photographs bundled with scikit-image.
    # configs/dataset/strip.yaml sets it to the top-level ${backgrounds_dir}, so that
    # `python -m synth dataset=strip backgrounds_dir=DIR` works
    backgrounds_dir: str | None = None
    # share of frames whose background is a picture (the rest procedural); the thesis put a
    # picture behind every frame (1.0); ours mixes, as ten bundled photographs are little variety
    photo_probability: float = 0.5


@dataclass
class SynthConfig:
    """Top level of ``configs/synth.yaml``.

    Execution keys (``workers``, ``overwrite``, ``job``, ``num_jobs``, ``progress``, ``merge``)
    never change the bytes of the result and are left out of the stored config.
    """

    # Any: the node holds whichever scene the ``dataset`` group selects, typed by that option's
    # own schema (hanging_schema or strip_schema); OmegaConf cannot type a union of dataclasses
    dataset: Any = MISSING
    preset: Preset = Preset.thesis
    num_examples: int = 100  # hanging: examples
    num_trajectories: int = 4  # strip: trajectories of sim.frames (251) frames each
    seed: int = 0
    out: str = "data/${dataset.name}.h5"  # data/hanging.h5, data/strip.h5
    shard_size: int | None = None  # items per shard; None: the scene's default (hanging 50, strip 2)
    backgrounds_dir: str | None = None  # strip: folder of background pictures (else scikit-image's bundled photographs)
    workers: int = 1
    overwrite: bool = False
    job: int = -1  # multirun: this job renders shards s with s % num_jobs == job; -1 renders every shard
    num_jobs: int = 1
    merge: bool = True
    progress: bool = True


EXECUTION_KEYS = ("workers", "overwrite", "job", "num_jobs", "merge", "progress", "out")


def register() -> None:
    cs = ConfigStore.instance()
    cs.store(name="synth_schema", node=SynthConfig)
    cs.store(group="dataset", name="hanging_schema", node=HangingConfig)
    cs.store(group="dataset", name="strip_schema", node=StripConfig)


class ConfigError(ValueError):
    """A configuration value out of its range; the message names the key."""


def _walk(node: object, prefix: str):
    if isinstance(node, DictConfig):
        for k in node.keys():
            yield from _walk(node[k], f"{prefix}.{k}" if prefix else str(k))
    else:
        yield prefix, node


def check(cfg: DictConfig) -> None:
    """Range checks that the type system cannot express. Raises `ConfigError` naming the key."""
    ints = {"num_examples": 1, "num_trajectories": 1, "shard_size": 1, "workers": 1, "num_jobs": 1, "seed": 0}
    for key, lo in ints.items():
        if cfg[key] is not None and cfg[key] < lo:
            raise ConfigError(f"{key} must be >= {lo}, got {cfg[key]}")
    if not (cfg.job == -1 or 0 <= cfg.job < cfg.num_jobs):
        raise ConfigError(f"job must be -1 (all shards) or in [0, num_jobs={cfg.num_jobs}), got {cfg.job}")
    if cfg.overwrite and cfg.job != -1:
        raise ConfigError(
            "overwrite=true cannot be combined with job= (multirun jobs would delete each other's shards); "
            "remove OUT, OUT.parts and OUT.logs first"
        )
    if not cfg.out.endswith(".h5"):
        raise ConfigError(f"out must name an .h5 file, got {cfg.out!r}")
    ds = cfg.dataset
    for key, node in _walk(ds, "dataset"):
        if isinstance(node, float) and not math.isfinite(node):
            raise ConfigError(f"{key} must be finite, got {node}")
    for key in _dist_keys(ds, "dataset"):
        d = OmegaConf.select(cfg, key)
        if d.std < 0:
            raise ConfigError(f"{key}.std must be >= 0, got {d.std}")
        if d.low is not None and d.high is not None and d.low > d.high:
            raise ConfigError(f"{key}: low ({d.low}) must be <= high ({d.high})")
        if (d.low is not None and d.mean < d.low) or (d.high is not None and d.mean > d.high):
            raise ConfigError(f"{key}.mean {d.mean} lies outside [low, high] = [{d.low}, {d.high}]")
    if ds.name == "hanging":
        _check_hanging(ds)
    elif ds.name == "strip":
        _check_strip(ds)


def _dist_keys(node: DictConfig, prefix: str) -> list[str]:
    out = []
    for k in node.keys():
        v = node[k]
        if isinstance(v, DictConfig):
            if set(v.keys()) == {"mean", "std", "low", "high"}:
                out.append(f"{prefix}.{k}")
            else:
                out.extend(_dist_keys(v, f"{prefix}.{k}"))
    return out


def _check_hanging(ds: DictConfig) -> None:
    positive = {
        "dataset.cloth.vertices": ds.cloth.vertices - 1,
        "dataset.cloth.collision_margin": ds.cloth.collision_margin,
        "dataset.hanger.profile": ds.hanger.profile,
        "dataset.camera.width": ds.camera.width,
        "dataset.camera.height": ds.camera.height,
        "dataset.camera.fx": ds.camera.fx,
        "dataset.camera.fy": ds.camera.fy,
        "dataset.camera.near": ds.camera.near,
        "dataset.sim.dt": ds.sim.dt,
        "dataset.sim.substeps": ds.sim.substeps,
        "dataset.sim.settle_speed": ds.sim.settle_speed,
        "dataset.sim.settle_check_every": ds.sim.settle_check_every,
        "dataset.sim.settle_max_time": ds.sim.settle_max_time,
        "dataset.sim.fps": ds.sim.fps,
        "dataset.sim.num_samples": ds.sim.num_samples - 1,
        "dataset.checks.max_attempts": ds.checks.max_attempts,
        "dataset.checks.max_coordinate": ds.checks.max_coordinate,
    }
    for key, value in positive.items():
        if value <= 0:
            raise ConfigError(f"{key} must be > {'1' if key.endswith(('vertices', 'num_samples')) else '0'}")
    if ds.camera.far <= ds.camera.near:
        raise ConfigError(f"dataset.camera.far ({ds.camera.far}) must exceed near ({ds.camera.near})")
    for key in ("dataset.grasp.mean", "dataset.grasp.std", "dataset.camera.position", "dataset.camera.euler_xyz"):
        value = OmegaConf.select(ds, key.removeprefix("dataset."))
        if len(value) != 3:
            raise ConfigError(f"{key} must have 3 values, got {len(value)}")
    if min(ds.grasp.std) < 0:
        raise ConfigError(f"dataset.grasp.std must be >= 0, got {list(ds.grasp.std)}")
    if ds.sim.settle_min_time > ds.sim.settle_max_time:
        raise ConfigError("dataset.sim.settle_min_time must be <= settle_max_time")
    steps = 1.0 / (ds.sim.fps * ds.sim.dt)
    if abs(steps - round(steps)) > 1e-6:
        raise ConfigError(f"1 / (dataset.sim.fps * dataset.sim.dt) must be an integer, got {steps:.4f}")


def _check_strip(ds: DictConfig) -> None:
    c, sim = ds.cloth, ds.sim
    if len(c.sim_nodes) != 2 or min(c.sim_nodes) < 2:
        raise ConfigError(f"dataset.cloth.sim_nodes must be [along >= 2, across >= 2], got {list(c.sim_nodes)}")
    va, vc = c.visual_nodes
    sa, sc = c.sim_nodes
    if len(c.visual_nodes) != 2 or vc % 2 == 0 or (va - 1) % (sa - 1) or (vc - 1) % (sc - 1):
        raise ConfigError(
            "dataset.cloth.visual_nodes must be [along, across] with an odd count across (a middle row for the midline) "
            f"that refine sim_nodes {list(c.sim_nodes)} by whole factors, got {list(c.visual_nodes)}"
        )
    if va != 241:
        raise ConfigError(f"dataset.cloth.visual_nodes[0] must be 241 (the published label has 241 points), got {va}")
    if c.engine not in STRIP_ENGINES:
        raise ConfigError(f"dataset.cloth.engine must be one of {STRIP_ENGINES}, got {c.engine!r}")
    fa, fc = c.flex_nodes if len(c.flex_nodes) == 2 else (0, 0)
    if fa < 2 or fc < 3 or fc % 2 == 0:
        raise ConfigError(f"dataset.cloth.flex_nodes must be [along >= 2, across >= 3 and odd (a middle row)], got {list(c.flex_nodes)}")
    for key in ("flex_radius", "flex_thickness", "flex_damping", "flex_iterations", "flex_edge_damping_ratio"):
        if not c[key] > 0:
            raise ConfigError(f"dataset.cloth.{key} must be > 0, got {c[key]}")
    if not 0 <= c.flex_poisson < 0.5:
        raise ConfigError(f"dataset.cloth.flex_poisson must lie in [0, 0.5), got {c.flex_poisson}")
    if c.young.low is None or c.young.low <= 0 or c.young.mean <= 0:
        got = OmegaConf.to_container(c.young)
        raise ConfigError(f"dataset.cloth.young must be a Dist of positive Pa with a positive low bound, got {got}")
    for key, value in {
        "dataset.cloth.collision_margin": c.collision_margin,
        "dataset.camera.width": ds.camera.width,
        "dataset.camera.height": ds.camera.height,
        "dataset.camera.near": ds.camera.near,
        "dataset.lights.count": ds.lights.count,
        "dataset.lights.reference_distance": ds.lights.reference_distance,
        "dataset.sim.dt": sim.dt,
        "dataset.sim.steps_per_frame": sim.steps_per_frame,
        "dataset.sim.frames": sim.frames - 1,
        "dataset.checks.max_attempts": ds.checks.max_attempts,
    }.items():
        if value <= 0:
            raise ConfigError(f"{key} must be > {'1' if key.endswith('frames') else '0'}, got {OmegaConf.select(ds, key[8:])}")
    if not 1 <= sim.move_frames < sim.frames:
        raise ConfigError(f"dataset.sim.move_frames must lie in [1, frames={sim.frames}), got {sim.move_frames}")
    if ds.camera.far <= ds.camera.near:
        raise ConfigError(f"dataset.camera.far ({ds.camera.far}) must exceed near ({ds.camera.near})")
    from pipelines.paths import PathType

    known = [t.name for t in PathType]
    bad = [t for t in ds.fold.path_types if t not in known]
    if bad or not ds.fold.path_types:
        raise ConfigError(f"dataset.fold.path_types must be a non-empty subset of {known}, got {list(ds.fold.path_types)}")
    for key in ("table.hidden_probability", "strip_texture.checker_probability", "table_texture.checker_probability", "photo_probability"):
        v = OmegaConf.select(ds, key)
        if not 0 <= v <= 1:
            raise ConfigError(f"dataset.{key} must lie in [0, 1], got {v}")
    if ds.backgrounds_dir is not None:
        from pathlib import Path

        if not Path(ds.backgrounds_dir).is_dir():
            raise ConfigError(f"backgrounds_dir must be a folder of pictures, got {ds.backgrounds_dir!r} (not a directory)")
