"""The strip-folding environment (thesis 6.3): the strip scene that made the FoldNet dataset
(`synth.scenes.strip`: the same strip model, ``cloth.engine``, table and randomisation of the
strip's properties), driven step by step by a controller instead of along a fixed path.

Strip frame (as the dataset's): origin at the fixed end's midline point, x along the flat
strip, z up, metres. One end is fixed to the table, held so that the force that keeps it in
place is read every control step (``fixed_end_force`` of the world from
`synth.scenes.strip.make_world`; never shown to a controller); the
other is grasped at x = L. Each control step the controller gives the gripper's motion angle
phi (eq. 6.1, radians in [-pi, pi] from the horizontal towards the fixed end, up positive:
0 towards the fixed end, pi/2 up, -pi/2 down, +-pi away; `pipelines.fold.motion_direction`)
and the gripper moves ``step_m`` along (-cos phi, 0, sin phi) over one 60 Hz frame of the
strip scene's physics.
The first phase ends when the controller says so (it gives None instead of an angle: a
fixed path when it is done, the neural controller when it perceives the strip's first
contact with itself in the state it sees) or after ``max_steps`` control steps (a timeout);
after a controller's end the gripper moves in a straight line, ``step_m`` per frame, to the
target end point above the fixed end, and the strip settles. The environment itself looks
for the first contact in the simulated 241-point midline (`pipelines.fold.self_contact`)
every frame: it measures d there and never ends a phase on it (ground truth measures, the
controller decides).

Reward (eqs. 6.4-6.6): R = alpha * sum_i r_i + r_f with r_i = -|f_x| / N over the N control
steps of the first phase (so alpha times the mean |f_x|, N) and r_f = -|d| (m), d the layer
misalignment at first contact (`pipelines.fold.layer_misalignment`), or ``no_contact_reward``
(a large penalty standing in for the thesis's minus infinity) when no contact came. d is the
outcome measured (the thesis's metric: after first contact friction keeps the layers where
they met, and the straight phase only lays the flap down); besides it the force and the slip
of the strip on the table.

Deterministic per (index, seed): the strip is drawn by `synth.scenes.strip.sample_trajectory`
from ``numpy.random.default_rng(seed)``; held still for ``settle_start_steps`` frames under
the strip scene's physics checks, and redrawn from ``default_rng([seed, attempt])`` when it
fails them at rest (some drawn strips are numerically unstable; the dataset writer redraws
them too). PyBullet's self-collision leaks state between
connections of one process (the dataset writer runs each trajectory in a fresh process), so
a caller that needs the same bytes as another process runs each episode in a fresh one
(`run_isolated`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from pipelines import paths
from pipelines.fold import layer_misalignment, motion_angle, motion_direction, self_contact
from synth.scenes.strip import TrajectoryDraw, background_pictures, check_length, make_world, render_frame, sample_trajectory
from synth.world import PhysicsFailure


@dataclass
class FoldEnvConfig:
    """The environment's settings (ours where the thesis gives none). Not frozen: Hydra
    overrides (``env.max_steps=...``) must be able to set its fields in a composed config."""

    step_m: float = 0.0025  # gripper motion per control step (one 60 Hz frame): 0.15 m/s, the dataset's paths' speed
    max_steps: int = 480  # N_max: control steps without contact before the episode times out (8 s)
    # midline points closer than this touch: the default strip's (`synth.scenes.strip.contact_gap`:
    # MuJoCo's two 1.5 mm radii + 2 mm; PyBullet's strip: 0.006, two 3 mm margins)
    contact_gap_m: float = 0.005
    # ... if more than this share of the strip's length apart along it: the flap meeting the lower
    # layer, not neighbours, the crease, or a buckle of the lower layer near the fixed end
    contact_min_arc_ratio: float = 0.3
    target_height_m: float = 0.006  # the straight phase ends this far above the fixed end
    settle_start_steps: int = 10  # frames held still before control; a strip unstable at rest is redrawn
    settle_steps: int = 30  # frames after the straight phase, gripper still, before the outcome is read
    alpha: float = 0.01  # m/N: weight of the mean |f_x| against the misalignment in R
    no_contact_reward: float = -1.0  # m: r_f without contact (the thesis's minus infinity)
    record_every: int = 4  # keep every k-th midline for figures

    def check(self) -> None:
        for name in ("step_m", "contact_gap_m", "contact_min_arc_ratio", "target_height_m", "alpha"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"FoldEnvConfig.{name} must be a positive number, got {v!r}")
        for name in ("max_steps", "settle_start_steps", "settle_steps", "record_every"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"FoldEnvConfig.{name} must be an integer >= 1, got {v!r}")


@dataclass
class Episode:
    """One episode's outcome. Lengths m, forces N, strip frame."""

    index: int
    seed: int
    contact: bool
    steps: int  # control steps of the first phase
    ended: str  # how the first phase ended: "controller" (it stopped: saw contact, or its path is done) or "timeout"
    contact_step: int  # control steps before the first contact (-1: none; == steps: after the first phase)
    misalignment_m: float  # d at first contact (nan without contact)
    fx_mean_abs_n: float  # mean |f_x| over the first phase
    fx_max_abs_n: float  # max |f_x| over the whole episode
    slip_m: float  # largest horizontal displacement of a node that never left the table
    reward: float
    strip_length_m: float
    attempts: int  # strips drawn: 1 + those unstable at rest (redrawn, as the dataset writer does)
    failure: str | None = None  # a PhysicsFailure's reason, when the physics left the plausible set
    midlines: np.ndarray = field(default_factory=lambda: np.zeros((0, 241, 3), np.float32), repr=False)
    grip: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32), repr=False)

    def row(self) -> dict:
        """The scalar fields, for a trials log."""
        return {k: v for k, v in asdict(self).items() if k not in ("midlines", "grip")}


def draw_strip(strip_cfg, index: int, seed: int, attempt: int = 0) -> TrajectoryDraw:
    """Episode (index, seed)'s strip, draw ``attempt`` (0: the first; a strip unstable at rest
    is redrawn from ``default_rng([seed, attempt])``)."""
    return sample_trajectory(strip_cfg, index, np.random.default_rng(seed if attempt == 0 else [seed, attempt]))


def check_angle(phi) -> float:
    """phi as a float in [-pi, pi]; ValueError for anything else (NaN, out of range, not a number)."""
    try:
        v = float(phi)
    except (TypeError, ValueError):
        raise ValueError(f"the action must be an angle in radians in [-pi, pi], got {phi!r}") from None
    if not math.isfinite(v) or not -math.pi <= v <= math.pi:
        raise ValueError(f"the action must be an angle in radians in [-pi, pi], got {phi!r}")
    return v


class FoldingEnv:
    """One strip, one episode: ``observe()``, ``step(phi)`` until it returns True (contact or
    timeout), then ``finish()`` -> `Episode`. ``strip_cfg``: the strip scene's config (the
    dataset's ``dataset`` node, attribute access). With ``render``, `observe` adds the frame
    the dataset's randomised camera sees (its backgrounds, lights, textures; the view drawn
    afresh per control step from (seed, step), as the dataset draws it per frame)."""

    def __init__(self, strip_cfg, env: FoldEnvConfig, index: int, seed: int, render: bool = False):
        env.check()
        self.cfg, self.env, self.index, self.seed = strip_cfg, env, int(index), int(seed)
        self.backgrounds = background_pictures(strip_cfg)[1] if render else None
        self.frames = 0  # simulated frames at the strip scene's rate, those of redrawn strips included
        for attempt in range(int(strip_cfg.checks.max_attempts)):
            self._build(draw_strip(strip_cfg, index, seed, attempt))
            self.attempts = attempt + 1
            try:
                for _ in range(env.settle_start_steps):
                    self._frame(self.grip)
                self.controlled = True
                break
            except PhysicsFailure:  # unstable at rest (the writer redraws these too): the next strip
                self.world.close()
        else:
            raise PhysicsFailure("unstable", f"no stable strip in {self.attempts} draws for seed {seed}")
        self.fx_max, self.slip = 0.0, 0.0
        self._mid: list[np.ndarray] = [self.world.midline().astype(np.float32)]
        self._grip: list[np.ndarray] = [self.grip.astype(np.float32)]

    def _build(self, td: TrajectoryDraw) -> None:
        self.length = float(td.params["strip_length"])
        pick = np.array([self.length, 0.0, 0.0])
        self.td = TrajectoryDraw(td.path_type, td.params, pick[None])  # the path is the controller's
        self.world = make_world(self.cfg, self.td, hold_fixed_end=True)
        self.grip = pick.copy()
        self.steps = 0
        self.contact: tuple[int, int] | None = None
        self.d_contact = float("nan")
        self.contact_step = -1
        self.ended = ""
        self.controlled = False  # the strip settles before control: no contact is looked for
        self.fx: list[float] = []
        self.fx_max = 0.0
        self.lifted = np.zeros(len(self.world.rest), bool)
        self.slip = 0.0
        self.done = False

    def observe(self) -> dict:
        """What a controller may see: ``midline`` (241, 3) and ``grip`` (3,), m, strip frame,
        and with ``render`` the camera's ``rgb`` (H, W, 3) uint8 and its ``camera_pose`` (4, 4)
        strip_from_camera (OpenCV axes: the robot's known extrinsics)."""
        mid = self.world.midline()
        obs = {"midline": mid, "grip": self.grip.copy()}
        if self.backgrounds is not None:
            _, pose, _, obs["rgb"], _ = render_frame(self.cfg, self.world, self.td, self.seed, self.steps, self.backgrounds, mid)
            obs["camera_pose"] = pose
        return obs

    def _frame(self, target: np.ndarray) -> None:
        err = self.world.advance(self.grip, target)
        self.frames += 1
        self.grip = target
        nodes = self.world.sim_nodes()
        ch = self.cfg.checks
        if not np.all(np.isfinite(nodes)):
            raise PhysicsFailure("nan", f"non-finite node after {self.steps} steps")
        if float(np.abs(nodes).max()) > ch.max_coordinate:
            raise PhysicsFailure("explosion", f"|coordinate| > {ch.max_coordinate} m after {self.steps} steps")
        mid = nodes[self.world.sim_mid]
        check_length(paths.length(mid) / self.length - 1.0, ch, f"after {self.steps} steps")
        if err > ch.max_tracking_error:
            raise PhysicsFailure("tracking", f"gripper {err * 1e3:.1f} mm off its target after {self.steps} steps")
        fixed = float(np.linalg.norm(nodes[self.world.fixed] - self.world.rest[self.world.fixed], axis=1).max())
        if fixed > ch.fixed_end_tolerance:
            raise PhysicsFailure("fixed_end", f"fixed end moved {fixed * 1e3:.1f} mm after {self.steps} steps")
        if self.contact is None and self.controlled:  # the first contact, wherever it comes: it measures, never decides
            mid = self.world.midline()
            c = self_contact(mid, self.env.contact_gap_m, self.env.contact_min_arc_ratio * self.length)
            if c is not None:
                self.contact, self.d_contact, self.contact_step = c, layer_misalignment(mid, c), self.steps
        self.lifted |= nodes[:, 2] > 1.5 * self.world.thickness - self.world.table_depth
        resting = ~self.lifted
        if resting.any():
            self.slip = max(self.slip, float(np.linalg.norm((nodes - self.world.rest)[resting, :2], axis=1).max()))
        fx = float(self.world.fixed_end_force()[0])
        self.fx_max = max(self.fx_max, abs(fx))
        self._last_fx = fx

    def _record(self) -> None:
        if self.steps % self.env.record_every == 0:
            self._mid.append(self.world.midline().astype(np.float32))
            self._grip.append(self.grip.astype(np.float32))

    def step(self, phi) -> bool:
        """Move the gripper ``step_m`` along phi (not below the table top: the target's
        height is clamped at 0); ``phi=None``: the controller ends the first phase (it saw
        the contact, or its path is done). True when the first phase is over (ended, or
        ``max_steps`` control steps: a timeout)."""
        if self.done:
            raise RuntimeError("the first phase is over: call finish()")
        if phi is None:
            self.done, self.ended = True, "controller"
            return True
        phi = check_angle(phi)
        e = self.env
        dx, dz = motion_direction(phi)
        target = self.grip + e.step_m * np.array([dx, 0.0, dz])
        target[2] = max(target[2], 0.0)
        self._frame(target)
        self.steps += 1
        self.fx.append(abs(self._last_fx))
        self._record()
        self.done = self.steps >= e.max_steps
        if self.done:
            self.ended = "timeout"
        return self.done

    def finish(self) -> Episode:
        """The straight phase to the target end point (when the controller ended the first
        phase, not after a timeout), the settling (the strip's shape at its end is the last of
        ``midlines``), the outcome; closes the world."""
        e = self.env
        try:
            if self.ended == "controller":
                target = np.array([0.0, 0.0, e.target_height_m])
                n = max(1, int(math.ceil(np.linalg.norm(target - self.grip) / e.step_m)))
                start = self.grip.copy()
                for k in range(1, n + 1):
                    self._frame(start + (target - start) * k / n)
                    self._record()
            for _ in range(e.settle_steps):
                self._frame(self.grip)
            self._mid.append(self.world.midline().astype(np.float32))
            self._grip.append(self.grip.astype(np.float32))
        finally:
            self.world.close()
        return self._episode()

    def _episode(self, failure: str | None = None) -> Episode:
        e = self.env
        n = max(len(self.fx), 1)
        fx_mean = float(np.sum(self.fx) / n)
        contact = self.contact is not None  # d is read at first contact: a later failure does not undo it
        r_f = -abs(self.d_contact) if contact else e.no_contact_reward
        return Episode(
            self.index, self.seed, contact, self.steps, self.ended or "failed", self.contact_step,
            self.d_contact if contact else float("nan"),
            fx_mean, self.fx_max, self.slip, float(-e.alpha * fx_mean + r_f), self.length, self.attempts, failure,
            np.stack(self._mid), np.stack(self._grip),
        )  # fmt: skip

    def fail(self, err: PhysicsFailure) -> Episode:
        """The episode of a run that raised `PhysicsFailure`, the reason kept: before contact it
        has no contact (the penalty), after it keeps the misalignment read at contact."""
        self.world.close()
        return self._episode(err.reason)


Controller = Callable[[dict], "float | None"]


def run_episode(strip_cfg, env: FoldEnvConfig, index: int, seed: int, controller: Controller, render: bool = False) -> Episode:
    """One episode of ``controller`` (observation dict -> phi) in this process."""
    try:
        sim = FoldingEnv(strip_cfg, env, index, seed, render)
    except PhysicsFailure as err:  # no stable strip: an episode that never started
        nan = float("nan")
        return Episode(int(index), int(seed), False, 0, "failed", -1, nan, nan, nan, nan, env.no_contact_reward, nan,
                       int(strip_cfg.checks.max_attempts), err.reason)  # fmt: skip
    try:
        while not sim.step(controller(sim.observe())):
            pass
        return sim.finish()
    except PhysicsFailure as err:
        return sim.fail(err)


def _isolated(args) -> Episode:
    strip_yaml, env, index, seed, make_controller, render = args
    from omegaconf import OmegaConf

    from synth.scenes.strip import plain

    cfg = plain(OmegaConf.create(strip_yaml))
    return run_episode(cfg, env, index, seed, make_controller(cfg, env, index, seed), render)


def run_isolated(strip_cfg, env: FoldEnvConfig, jobs: list[tuple[int, int]], make_controller, workers: int = 1,
                 render: bool = False) -> list[Episode]:  # fmt: skip
    """Episodes (index, seed) each in a fresh process (PyBullet's self-collision leaks state
    within a process), ``workers`` at a time, in the order of ``jobs``: the same episodes for
    any worker count. ``make_controller(cfg, env, index, seed)`` builds each episode's controller in
    its process (a picklable module-level function or `functools.partial`); ``strip_cfg``: a
    DictConfig of the strip scene."""
    import multiprocessing as mp

    from omegaconf import OmegaConf

    yaml = OmegaConf.to_yaml(OmegaConf.create(OmegaConf.to_container(strip_cfg, resolve=True)))
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["synth.replay.fold"])
    with ctx.Pool(max(1, int(workers)), maxtasksperchild=1) as pool:
        return pool.map(_isolated, [(yaml, env, i, s, make_controller, render) for i, s in jobs], chunksize=1)


def path_controller(kind: str, step_m: float, end_height: float = 0.006) -> Controller:
    """A fixed folding path as a controller (the baselines), planned at its first call from
    where the gripper holds the flat strip (the grasp point (L, 0, 0): what the robot knows):
    the gripper heads for the next point of the path, resampled every ``step_m``, to above the
    fixed end (0, 0, ``end_height``). ``triangular``: up to an apex above the fold line
    (x = L / 2) at height L / 2 and down (thesis figure 6.3's under-extension); ``circular``:
    the half circle of radius L / 2 about the fold line (over-extension)."""
    if kind not in ("triangular", "circular"):
        raise ValueError(f"kind must be triangular or circular, got {kind!r}")
    state: dict = {"k": 1, "pts": None}

    def act(obs: dict) -> float:
        if state["pts"] is None:
            pick, place = np.asarray(obs["grip"], float), np.array([0.0, 0.0, end_height])
            length = float(pick[0])
            poly = paths.triangular(pick, place, length / 2, 0.5) if kind == "triangular" else paths.circular(pick, place, 128, 1.0)
            state["pts"] = paths.resample(poly, max(2, int(round(paths.length(poly) / step_m)) + 1))
        pts = state["pts"]
        k = state["k"]
        if k >= len(pts):
            return None  # the path is done: the gripper is above the fixed end
        state["k"] += 1
        v = pts[k] - obs["grip"]
        return motion_angle(v[0], v[2])

    return act


def baseline(kind: str, cfg, env: FoldEnvConfig, index: int, seed: int) -> Controller:
    """`path_controller` for an episode (for `run_isolated` through ``functools.partial(baseline, kind)``)."""
    return path_controller(kind, env.step_m, env.target_height_m)
