"""Robot-facing folding: FoldNet's strip state from one RGB image (thesis 6.4.2) and the
neural folding controller that turns a state into the gripper's next motion (6.3).

    est = StripStateEstimator.from_checkpoint("runs/foldnet/checkpoints/best.ckpt")
    midline = est.predict(rgb)     # rgb: uint8 (224, 224, 3) or (B, 224, 224, 3)
                                   # -> float32 (241, 3) or (B, 241, 3), metres, strip frame
    ctl = FoldingController.from_file("reports/fold_control/policies/foldnet/policy.pt")
    phi = ctl.act(midline)         # radians in [-pi, pi]: the gripper's next motion (`motion_direction`)

The strip frame: origin at the fixed end, x along the flat strip, z up. Needs torch only (no
Lightning, no simulator). The checkpoint (a Lightning checkpoint of
`models.lit_foldnet.FoldNetModule`, or a plain ``{"state_dict", "hyper_parameters"}``) is
read with ``weights_only=True``: a file cannot run code. Frames are preprocessed in the input
convention the checkpoint records (``hyper_parameters["convention"]``: ``caffe_bgr`` for a
HED-initialised FoldNet; a checkpoint without it, written before it was recorded, ``torchvision``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from models.fold_policy import HIDDEN, STATE_DIMS, FoldPolicy
from models.foldnet import CONVENTIONS, INPUT_SIZE, OUTPUT_FRAMES, FoldNet, preprocess, to_strip_frame
from pipelines.checkpoint import read_checkpoint, stamp

IMAGE_SHAPE = (INPUT_SIZE, INPUT_SIZE, 3)


def _as_batch(rgb) -> tuple[torch.Tensor, bool]:
    """Validate an RGB image or batch; returns (B, 224, 224, 3) uint8 and whether the input
    was a single image."""
    if isinstance(rgb, torch.Tensor):
        arr = rgb.detach().cpu()
    elif isinstance(rgb, np.ndarray):
        if rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be uint8 (0-255), got dtype {rgb.dtype}")
        arr = torch.from_numpy(np.ascontiguousarray(rgb))
    else:
        raise ValueError(f"rgb must be a numpy array or torch tensor of uint8, got {type(rgb).__name__}")
    if arr.dtype != torch.uint8:
        raise ValueError(f"rgb must be uint8 (0-255), got dtype {arr.dtype}")
    single = arr.ndim == 3
    if single:
        arr = arr[None]
    if arr.ndim != 4 or tuple(arr.shape[1:]) != IMAGE_SHAPE or arr.shape[0] == 0:
        raise ValueError(f"rgb must have shape {IMAGE_SHAPE} or (B, {', '.join(map(str, IMAGE_SHAPE))}) with B >= 1, "
                         f"got {tuple(rgb.shape)}")  # fmt: skip
    return arr, single


@dataclass
class StripStateEstimator:
    """FoldNet's 241 midline points (metres, strip frame) from 224 x 224 RGB frames of the
    strip scene's camera."""

    net: FoldNet
    device: str = "cpu"

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str = "cpu") -> StripStateEstimator:
        path = Path(path)
        _, state, hp = read_checkpoint(path, "FoldNet")
        if "head.3.weight" not in state:
            raise ValueError(f"{path}: not a FoldNet checkpoint (no head.3.weight: a HangNet or another network?)")
        convention = hp.get("convention", "torchvision")  # checkpoints before it was recorded: torchvision's
        if convention not in CONVENTIONS:
            raise ValueError(f"{path}: hyper_parameters.convention must be one of {sorted(CONVENTIONS)}, got {convention!r}")
        frame = hp.get("output_frame", "strip")  # checkpoints before it was recorded: the strip frame
        if frame not in OUTPUT_FRAMES:
            raise ValueError(f"{path}: hyper_parameters.output_frame must be one of {OUTPUT_FRAMES}, got {frame!r}")
        net = FoldNet(input_size=int(hp.get("input_size", INPUT_SIZE)), batch_norm=bool(hp.get("batch_norm", False)), convention=convention,
                      output_frame=frame)  # fmt: skip
        try:
            net.load_state_dict(state)
        except RuntimeError as e:
            raise ValueError(f"{path}: weights do not fit FoldNet(input_size={net.input_size}): {e}") from None
        net.init = str(hp.get("init", "unknown"))
        net.init_info = dict(hp.get("init_info") or {"source": "unknown"})
        net.eval().to(device)
        return cls(net, device)

    def preprocess(self, rgb) -> torch.Tensor:
        """uint8 (224, 224, 3) or (B, 224, 224, 3) -> the network input (B, 3, S, S) float32, in the
        network's convention (`FoldNet.convention`)."""
        batch, _ = _as_batch(rgb)
        return preprocess(batch, self.net.input_size, self.net.convention)

    @torch.no_grad()
    def predict(self, rgb, camera_pose=None) -> np.ndarray:
        """float32 (241, 3) or (B, 241, 3): the midline, metres, strip frame; ValueError when the
        network's output is not finite. ``camera_pose``: the frame's strip_from_camera (4, 4) or
        (B, 4, 4) (OpenCV axes), needed by a net that predicts in the camera frame
        (``net.output_frame == "camera"``; unused otherwise)."""
        batch, single = _as_batch(rgb)
        out = self.net(preprocess(batch, self.net.input_size, self.net.convention).to(self.device)).float().cpu().numpy()
        if self.net.output_frame == "camera":
            if camera_pose is None:
                raise ValueError("this FoldNet predicts in the camera frame: give camera_pose, the frame's strip_from_camera (4, 4)")
            pose = np.asarray(camera_pose, np.float64)
            if pose.shape not in ((4, 4), (len(out), 4, 4)) or not np.isfinite(pose).all():
                raise ValueError(f"camera_pose must be a finite (4, 4) or ({len(out)}, 4, 4) array, got shape {pose.shape}")
            out = to_strip_frame(out.astype(np.float64), pose).astype(np.float32)
        bad = ~np.isfinite(out.reshape(len(out), -1)).all(axis=1)
        if bad.any():
            raise ValueError(f"the checkpoint's weights give non-finite outputs for this input ({int(bad.sum())} of "
                             f"{len(out)} images): the network is broken (diverged or corrupt weights), not the image")  # fmt: skip
        return out[0] if single else out


@dataclass
class FoldingController:
    """The neural folding controller (eq. 6.1): ``act(state)`` -> the gripper's motion angle
    phi, radians in [-pi, pi] (`motion_direction`: 0 towards the fixed end, pi/2 up). ``state``
    is what the policy was trained on (``self.state``): ``petrik`` (3,) metres, or a midline
    (241, 3) / (723,) metres, strip frame (``ground_truth``, ``foldnet``: the output of
    `StripStateEstimator.predict` plugs in directly)."""

    policy: FoldPolicy
    state: str

    @classmethod
    def from_file(cls, path: str | Path) -> FoldingController:
        path = Path(path)
        _, weights, hp = read_checkpoint(path, "folding policy")
        state = hp.get("state")
        if state not in STATE_DIMS:
            raise ValueError(f"{path}: not a folding policy (hyper_parameters.state must be one of {sorted(STATE_DIMS)}, got {state!r})")
        policy = FoldPolicy(STATE_DIMS[state], int(hp.get("hidden", HIDDEN)), float(hp.get("input_scale", 1.0)))
        try:
            policy.load_state_dict(weights)
        except RuntimeError as e:
            raise ValueError(f"{path}: weights do not fit a {state} folding policy: {e}") from None
        return cls(policy.eval(), state)

    def save(self, path: str | Path, **info) -> None:
        """Write the policy as a plain ``{"state_dict", "hyper_parameters", "laundrylab"}`` file, with the
        content hash of its weights (`pipelines.checkpoint.HASH_KEY`, checked by `from_file`)."""
        hp = {"state": self.state, "hidden": self.policy.hidden_units, "input_scale": float(self.policy.input_scale)}
        torch.save(stamp({"state_dict": self.policy.state_dict(), "hyper_parameters": hp, "laundrylab": dict(info)}), Path(path))

    @torch.no_grad()
    def act(self, state) -> float:
        """phi (radians) for one state; ValueError on a wrong type (complex included), shape, a
        non-finite value (or one beyond float32), or a policy whose output is not finite."""
        if isinstance(state, torch.Tensor):
            t = state.detach().cpu()
            state = (t.float() if t.dtype == torch.bfloat16 else t.resolve_conj()).numpy()  # numpy has no bfloat16
        if not isinstance(state, np.ndarray) or state.dtype.kind not in "fiu":
            what = f"dtype {state.dtype}" if isinstance(state, np.ndarray) else type(state).__name__
            raise ValueError(f"state must be a real numeric numpy array or tensor of metres (float or integer, not complex), got {what}")
        n = STATE_DIMS[self.state]
        shapes = [(3,)] if self.state == "petrik" else [(241, 3), (723,)]
        if state.shape not in shapes:
            raise ValueError(f"a {self.state} state must have shape {' or '.join(map(str, shapes))}, got {state.shape}")
        with np.errstate(over="ignore"):
            x = torch.as_tensor(state.reshape(1, n).astype(np.float32))
        if not torch.isfinite(x).all():
            raise ValueError(f"the {self.state} state holds {int((~torch.isfinite(x)).sum())} non-finite values "
                             "(NaN, inf, or beyond float32's range); expected finite metres")  # fmt: skip
        phi = float(self.policy(x)[0])
        if not math.isfinite(phi):
            raise ValueError(f"the policy's weights give a non-finite motion angle ({phi}) for this {self.state} state: "
                             "the policy is broken (diverged or corrupt weights), not the state")  # fmt: skip
        return min(max(phi, -math.pi), math.pi)  # float32's pi is above float64's


def motion_direction(phi: float) -> np.ndarray:
    """The gripper's unit motion (dx, dz) in the strip's x-z plane for the motion angle phi
    (eq. 6.1: relative to the horizontal axis), radians: measured from the horizontal pointing
    towards the fixed end (-x) towards up (+z): 0 towards the fixed end, pi/2 straight up,
    -pi/2 down, +-pi away from the fixed end. (Ours: the thesis does not say which way its
    horizontal axis points. From -x, every folding motion lies well inside (-pi, pi), away
    from the wrap-around of the policy's pi tanh output.)"""
    return np.array([-math.cos(phi), math.sin(phi)])


def motion_angle(dx: float, dz: float) -> float:
    """The motion angle phi (radians, `motion_direction`'s convention) of the motion (dx, dz)."""
    return math.atan2(dz, -dx)


def arc_length(midline: np.ndarray) -> np.ndarray:
    """Cumulative arc length (N,) m along a midline (N, 3) m, 0 at the fixed end."""
    seg = np.linalg.norm(np.diff(np.asarray(midline, float), axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def self_contact(midline: np.ndarray, gap: float, min_arc: float) -> tuple[int, int] | None:
    """The strip's first contact with itself in one midline (N, 3) m, strip frame: the pair
    (i, j), i < j, of points closer than ``gap`` m whose arc-length separation exceeds
    ``min_arc`` m (so that neighbours and the fold's crease do not count), the closest such
    pair; None when there is none. i lies on the lower branch (towards the fixed end), j on
    the upper one."""
    m = np.asarray(midline, float)
    if m.ndim != 2 or m.shape[1] != 3 or len(m) < 3 or not np.isfinite(m).all():
        raise ValueError(f"midline must be a finite (N >= 3, 3) array, got shape {m.shape}")
    s = arc_length(m)
    d = np.linalg.norm(m[:, None] - m[None], axis=-1)
    far = (s[None] - s[:, None]) > min_arc  # j after i by more than min_arc
    d = np.where(far, d, np.inf)
    i, j = np.unravel_index(np.argmin(d), d.shape)
    return (int(i), int(j)) if d[i, j] < gap else None


def layer_misalignment(midline: np.ndarray, contact: tuple[int, int]) -> float:
    """d (eq. 6.6), m: the lower branch's length from the contact point to the fixed end minus
    the upper branch's from the contact point to the moving end, along the midline (N, 3).
    0: the moving end lands on the fixed end; > 0 it falls short, < 0 it overshoots."""
    i, j = contact
    s = arc_length(midline)
    return float(s[i] - (s[-1] - s[j]))


def petrik_state(midline: np.ndarray, table_tolerance: float = 0.004) -> np.ndarray:
    """The original 3-number state (Petrik and Kyrki), float32 (3,), metres, strip frame: the
    grasp point's (the moving end's) height and horizontal position, and the horizontal
    position of the contact point, read here (ours: the thesis does not define it further)
    as where the strip's hanging part meets the table: going from the grasped end towards the
    fixed end, the first point within ``table_tolerance`` m of the flat strip's height
    (z = 0). (Read from the fixed end instead, a buckle of the pushed strip near the fixed
    end would put it there.)"""
    m = np.asarray(midline, float)
    if m.shape != (241, 3) or not np.isfinite(m).all():
        raise ValueError(f"midline must be a finite (241, 3) array, got shape {m.shape}")
    return petrik_states(m[None], table_tolerance)[0]


def petrik_states(midlines: np.ndarray, table_tolerance: float = 0.004) -> np.ndarray:
    """`petrik_state` of a batch of midlines (B, N, 3) m -> float32 (B, 3)."""
    m = np.asarray(midlines, float)
    on = np.abs(m[..., 2]) <= table_tolerance  # (B, N)
    n = m.shape[1]
    last = np.where(on.any(1), n - 1 - on[:, ::-1].argmax(1), 0)  # the on-table point nearest the grasped end
    b = np.arange(len(m))
    return np.stack([m[:, -1, 2], m[:, -1, 0], m[b, last, 0]], axis=1).astype(np.float32)
