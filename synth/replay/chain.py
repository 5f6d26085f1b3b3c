"""The folding controller's training world (thesis 6.3): the strip as a planar chain of equal
balls joined by rotational joints with stiffness and damping, simulated for a whole batch of
strips at once with numpy.

Frame: the strip frame's x-z plane (x along the flat strip from the fixed end, z up), metres.
Ball 0 is pinned at the origin (the fixed end); the last ball follows the gripper exactly; the
segments are inextensible (the thesis: elasticity negligible). The table (z >= 0) pushes balls
up and does not hold them: friction is modelled indirectly, as the thesis does, by the force
that keeps the fixed end in place (`Chain.fx`, the x component of the first segment's
tension), which the reward penalises.

Integration: extended position-based dynamics (XPBD; Macklin, Mueller and Chentanez 2016) with
``substeps`` per control step and one Gauss-Seidel sweep of the constraints per substep: the
distance constraints with zero compliance, each joint's bending angle with compliance
1 / stiffness and damping, the table as a unilateral constraint. Batched over B strips (all
arrays lead with B), deterministic (no random numbers; the caller draws the strips).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

GRAVITY = 9.81


@dataclass(frozen=True)
class ChainProperties:
    """Per-strip properties, each (B,): ``length`` m, ``mass`` kg (the whole strip),
    ``stiffness`` N m / rad per joint, ``damping`` N m s / rad per joint."""

    length: np.ndarray
    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray

    def __post_init__(self):
        arrs = [np.asarray(getattr(self, k), float) for k in ("length", "mass", "stiffness", "damping")]
        if any(a.ndim != 1 or a.shape != arrs[0].shape for a in arrs) or not all(np.isfinite(a).all() and (a > 0).all() for a in arrs):
            raise ValueError("ChainProperties: length, mass, stiffness and damping must be positive finite 1-D arrays of one length")


class Chain:
    """B chains of ``balls`` balls, flat on the table along +x at the start."""

    def __init__(self, props: ChainProperties, balls: int = 25, dt: float = 1 / 60, substeps: int = 20):
        if balls < 3 or substeps < 1 or not dt > 0:
            raise ValueError(f"need balls >= 3, substeps >= 1 and dt > 0, got {balls}, {substeps}, {dt}")
        self.props, self.n, self.dt, self.substeps = props, balls, dt, substeps
        self.B = len(props.length)
        self.seg = np.asarray(props.length, float) / (balls - 1)  # (B,)
        self.w = np.full((self.B, balls), 1.0) / (np.asarray(props.mass, float)[:, None] / balls)  # inverse masses
        self.w[:, 0] = 0.0  # pinned
        self.w[:, -1] = 0.0  # held by the gripper
        s = np.linspace(0.0, 1.0, balls)[None, :] * np.asarray(props.length, float)[:, None]
        self.x = np.stack([s, np.zeros_like(s)], axis=-1)  # (B, n, 2): (x, z)
        self.v = np.zeros_like(self.x)
        self.fx = np.zeros(self.B)  # N: x force on the fixed end, mean over the last control step

    @property
    def grip(self) -> np.ndarray:
        return self.x[:, -1].copy()

    def step(self, grip_target: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        """Advance one control step with the last ball moved linearly to ``grip_target``
        (B, 2); returns ``fx`` (B,) N (negative: the strip pulls the fixed end towards +x).
        ``active`` (B,) bool: only those chains move (the others keep their state; fx 0)."""
        target = np.asarray(grip_target, float)
        if target.shape != (self.B, 2) or not np.isfinite(target).all():
            raise ValueError(f"grip_target must be a finite ({self.B}, 2) array, got {target.shape}")
        h = self.dt / self.substeps
        k = np.asarray(self.props.stiffness, float)
        alpha_bend = 1.0 / k / h**2  # (B,) compliance / h^2
        gamma = (1.0 / k) * np.asarray(self.props.damping, float) / h  # XPBD damping
        act = np.ones(self.B, bool) if active is None else np.asarray(active, bool).reshape(self.B)
        self.fx = _step(self.x, self.v, self.w, self.seg, alpha_bend, gamma, target, self.substeps, h, act)
        return self.fx

    def midline(self, points: int = 241) -> np.ndarray:
        """(B, points, 3) m, strip frame (y = 0): the chain resampled evenly along its length."""
        s = np.linspace(0.0, 1.0, points) * (self.n - 1)
        i = np.minimum(np.floor(s).astype(int), self.n - 2)
        t = (s - i)[None, :, None]
        xz = self.x[:, i] * (1 - t) + self.x[:, i + 1] * t
        return np.stack([xz[..., 0], np.zeros(xz.shape[:2]), xz[..., 1]], axis=-1)


@numba.njit(cache=True)
def _step(x, v, w, seg, alpha_bend, gamma, target, substeps, h, active):  # pragma: no cover - compiled
    """`Chain.step` for every chain in place (x, v: (B, n, 2)); returns fx (B,). One XPBD
    Gauss-Seidel sweep per substep: the bending joints from the fixed end, the segments from
    each end in turn, then the table."""
    B, n = x.shape[0], x.shape[1]
    fx = np.zeros(B)
    prev = np.empty((n, 2))
    for b in range(B):
        if not active[b]:
            continue
        sx, sz = x[b, n - 1, 0], x[b, n - 1, 1]
        tx, tz = target[b, 0], target[b, 1]
        total = 0.0
        for k in range(1, substeps + 1):
            for i in range(n):
                prev[i, 0], prev[i, 1] = x[b, i, 0], x[b, i, 1]
                if w[b, i] > 0:
                    v[b, i, 1] -= GRAVITY * h
                x[b, i, 0] += h * v[b, i, 0]
                x[b, i, 1] += h * v[b, i, 1]
            x[b, 0, 0], x[b, 0, 1] = 0.0, 0.0
            x[b, n - 1, 0] = sx + (tx - sx) * k / substeps
            x[b, n - 1, 1] = sz + (tz - sz) * k / substeps
            for i in range(1, n - 1):  # joints: bending angle between consecutive segments, rest angle 0
                e1x, e1z = x[b, i, 0] - x[b, i - 1, 0], x[b, i, 1] - x[b, i - 1, 1]
                e2x, e2z = x[b, i + 1, 0] - x[b, i, 0], x[b, i + 1, 1] - x[b, i, 1]
                l1, l2 = e1x * e1x + e1z * e1z, e2x * e2x + e2z * e2z
                theta = np.arctan2(e1x * e2z - e1z * e2x, e1x * e2x + e1z * e2z)
                g0x, g0z = -e1z / l1, e1x / l1  # d theta / d x_{i-1}
                g2x, g2z = -e2z / l2, e2x / l2  # d theta / d x_{i+1}
                g1x, g1z = -g0x - g2x, -g0z - g2z
                w0, w1, w2 = w[b, i - 1], w[b, i], w[b, i + 1]
                denom = w0 * (g0x * g0x + g0z * g0z) + w1 * (g1x * g1x + g1z * g1z) + w2 * (g2x * g2x + g2z * g2z)
                rate = (g0x * (x[b, i - 1, 0] - prev[i - 1, 0]) + g0z * (x[b, i - 1, 1] - prev[i - 1, 1])
                        + g1x * (x[b, i, 0] - prev[i, 0]) + g1z * (x[b, i, 1] - prev[i, 1])
                        + g2x * (x[b, i + 1, 0] - prev[i + 1, 0]) + g2z * (x[b, i + 1, 1] - prev[i + 1, 1]))  # fmt: skip
                dl = (-theta - gamma[b] * rate) / ((1 + gamma[b]) * denom + alpha_bend[b])
                x[b, i - 1, 0] += w0 * dl * g0x
                x[b, i - 1, 1] += w0 * dl * g0z
                x[b, i, 0] += w1 * dl * g1x
                x[b, i, 1] += w1 * dl * g1z
                x[b, i + 1, 0] += w2 * dl * g2x
                x[b, i + 1, 1] += w2 * dl * g2z
            pulled = 0.0  # ball 1's x displacement by the first segment: its force on the strip
            for sweep in range(2):  # inextensible segments, from each end in turn
                for m in range(n - 1):
                    i = m if sweep == 0 else n - 2 - m
                    dx, dz = x[b, i + 1, 0] - x[b, i, 0], x[b, i + 1, 1] - x[b, i, 1]
                    dist = np.sqrt(dx * dx + dz * dz)
                    wsum = w[b, i] + w[b, i + 1]
                    if wsum <= 0:
                        continue
                    c = (dist - seg[b]) / wsum / max(dist, 1e-12)
                    x[b, i, 0] += w[b, i] * c * dx
                    x[b, i, 1] += w[b, i] * c * dz
                    x[b, i + 1, 0] -= w[b, i + 1] * c * dx
                    x[b, i + 1, 1] -= w[b, i + 1] * c * dz
                    if i == 0:
                        pulled -= w[b, 1] * c * dx
            for i in range(1, n - 1):
                if x[b, i, 1] < 0.0:
                    x[b, i, 1] = 0.0
            total += (pulled / w[b, 1]) / h**2  # the pin holds the fixed end with this force
            for i in range(n):
                v[b, i, 0] = (x[b, i, 0] - prev[i, 0]) / h
                v[b, i, 1] = (x[b, i, 1] - prev[i, 1]) / h
        fx[b] = total / substeps
    return fx


def first_contacts(x: np.ndarray, seg: np.ndarray, gap: float, min_arc_ratio: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per chain of ``x`` (B, n, 2) m: whether a ball is closer than ``gap`` m to a segment more
    than ``min_arc_ratio`` of the length away along the chain (the flap meeting the lower layer;
    the rule of `pipelines.fold.self_contact`, on the chain's segments: a ball lying between two
    balls of the other layer touches it although both are farther than the gap), and for the
    closest such pair the arc positions (m from the fixed end) of its lower and upper points,
    (B,) each."""
    B, n = x.shape[:2]
    a = x[:, None, :-1]  # (B, 1, n-1, 2) segment starts
    ab = x[:, None, 1:] - a
    p = x[:, :, None]  # (B, n, 1, 2) balls
    t = np.clip(((p - a) * ab).sum(-1) / np.maximum((ab**2).sum(-1), 1e-18), 0.0, 1.0)  # (B, n, n-1)
    dist = np.linalg.norm(a + t[..., None] * ab - p, axis=-1)
    ball = np.arange(n)[None, :, None]
    proj = np.arange(n - 1)[None, None, :] + t  # the nearest point's position along the chain, in segments
    dist = np.where(np.abs(ball - proj) > min_arc_ratio * (n - 1), dist, np.inf).reshape(B, -1)
    best = dist.argmin(1)
    hit = dist[np.arange(B), best] < gap
    s_ball = (best // (n - 1)) * seg
    s_proj = proj.reshape(B, -1)[np.arange(B), best] * seg
    return hit, np.minimum(s_ball, s_proj), np.maximum(s_ball, s_proj)


def fold_batch(props: ChainProperties, policy, step_m: float = 0.0025, max_steps: int = 480, gap: float = 0.006,
               min_arc_ratio: float = 0.3, alpha: float = 0.01, no_contact_reward: float = -1.0, max_stretch: float = 0.03,
               target_height: float = 0.006, settle_steps: int = 30, **chain_kw) -> dict:  # fmt: skip
    """Eq. 6.4's episode for a batch of chains, as `synth.replay.fold.FoldingEnv` runs it on
    the strip: each control step ``policy(chain)`` gives phi (B,) radians, or (phi, done) with
    done (B,) bool for the chains whose controller ends the first phase (a path that is done),
    and every gripper still in its first phase moves ``step_m`` along phi (not below the table
    top: its height is clamped at 0). A chain ends at its first contact (`first_contacts`) (which decides for
    the policy: in the chain world the policy's state is the simulated one), after
    ``max_steps`` control steps, or when the gripper is more than (1 + ``max_stretch``) x the
    length from the fixed end (the strip scene fails such a pull as stretched: no contact).
    After a controller's end the gripper moves straight, ``step_m`` per step, to
    ``target_height`` above the fixed end and holds ``settle_steps`` steps, the contact still
    looked for. Returns per chain (B,): ``contact``, ``steps`` (of the first phase),
    ``misalignment_m`` (nan without contact), ``fx_mean_abs_n`` (over the first phase) and
    ``reward`` (-alpha mean |f_x| - |d|, or ``no_contact_reward`` without contact)."""
    ch = Chain(props, **chain_kw)
    B = ch.B
    length = np.asarray(props.length, float)
    active = np.ones(B, bool)  # still simulated
    ending = np.zeros(B, bool)  # the controller ended the first phase: straight to the target, then settle
    held = np.zeros(B, int)
    steps = np.zeros(B, int)
    fx_sum = np.zeros(B)
    d = np.full(B, np.nan)
    end_point = np.array([0.0, target_height])
    while active.any():
        folding = active & ~ending
        phi = np.zeros(B)
        if folding.any():
            out = policy(ch)
            if isinstance(out, tuple):
                out, done = out
                ending |= folding & np.asarray(done, bool).reshape(B)
                folding &= ~ending
            phi = np.where(folding, np.asarray(out, float).reshape(B), 0.0)
            if not np.isfinite(phi).all() or np.abs(phi).max() > np.pi:
                raise ValueError(f"the policy must give phi in [-pi, pi] for every chain, got {phi[~(np.abs(phi) <= np.pi)][:3]}")
        target = ch.grip + step_m * np.stack([-np.cos(phi), np.sin(phi)], -1) * folding[:, None]  # `pipelines.fold.motion_direction`
        to_end = end_point - ch.grip
        dist = np.linalg.norm(to_end, axis=1)
        target[ending] = (ch.grip + to_end * np.minimum(1.0, step_m / np.maximum(dist, 1e-12))[:, None])[ending]
        target[:, 1] = np.maximum(target[:, 1], 0.0)
        held += ending & (dist <= 1e-9)
        fx = ch.step(target, active)
        fx_sum += np.abs(fx) * folding
        steps += folding
        idx = np.flatnonzero(active)
        hit = np.zeros(B, bool)
        hit[idx], s_lower, s_upper = first_contacts(ch.x[idx], ch.seg[idx], gap, min_arc_ratio)
        new = hit[idx]
        # d (eq. 6.6): the lower branch's length from the contact to the fixed end minus the upper branch's to the moving end
        d[idx[new]] = (s_lower - (length[idx] - s_upper))[new]
        reach = np.linalg.norm(ch.grip, axis=1) <= (1 + max_stretch) * length
        active &= ~hit & reach & ~(folding & (steps >= max_steps)) & (held < settle_steps)
    fx_mean = fx_sum / np.maximum(steps, 1)
    contact = np.isfinite(d)
    reward = np.where(contact, -alpha * fx_mean - np.abs(np.nan_to_num(d)), no_contact_reward - alpha * fx_mean)
    return {"contact": contact, "steps": steps, "misalignment_m": d, "fx_mean_abs_n": fx_mean, "reward": reward}


def chain_properties(params: list[dict], stiffness_scale: float, damping_scale: float) -> ChainProperties:
    """The chains of strips drawn by `synth.scenes.strip.sample_trajectory` (its ``params``):
    their length and mass; joint stiffness ``stiffness_scale`` x the strip's
    ``strip_bending`` (the mass-spring model's bending stiffness: the units differ, hence a
    calibrated scale), joint damping ``damping_scale`` x that stiffness (N m s / rad)."""
    k = stiffness_scale * np.array([p["strip_bending"] for p in params], float)
    return ChainProperties(np.array([p["strip_length"] for p in params], float), np.array([p["strip_mass"] for p in params], float),
                           k, damping_scale * k)  # fmt: skip


def path_policy(kinds: list[str], step_m: float = 0.0025, end_height: float = 0.006):
    """A `fold_batch` policy that folds chain b along the path ``kinds[b]`` (triangular or
    circular, `synth.replay.fold.path_controller`: the same paths the strip scene's baselines
    follow)."""
    from synth.replay.fold import path_controller

    ctls = [path_controller(k, step_m, end_height) for k in kinds]

    def policy(ch: Chain) -> tuple[np.ndarray, np.ndarray]:
        phi = [c({"grip": np.array([g[0], 0.0, g[1]])}) for c, g in zip(ctls, ch.grip)]
        done = np.array([p is None for p in phi])
        return np.array([0.0 if p is None else p for p in phi]), done

    return policy
