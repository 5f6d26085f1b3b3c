"""Robot-facing HangNet predictor and the release-point choice (thesis section 3.2).

    predictor = HangPredictor.from_checkpoint("runs/hangnet_classification/checkpoints/last.ckpt")
    p_fall = predictor.predict(depth)          # depth: (240, 320) or (B, 240, 320) metres

Needs torch only (no Lightning at inference, no simulator). The checkpoint may be a Lightning
checkpoint of `models.lit_hangnet.HangNetModule` or a plain ``{"state_dict", "hparams"}``.

Depth accepted: float metres, finite and > 0; pixels that see nothing hold the far clip (any
value >= `models.hangnet.CLIP_M`, as in the training data). A sensor's "no return" (0, NaN or
+inf, by sensor) is refused by default (``no_return="refuse"``): the network never saw it, and
0 m would read as an object at the lens. ``no_return="far"`` maps 0, NaN and +inf to the far
clip explicitly. Negative or -inf depth is always refused.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from models.hangnet import CLIP_M, HangNet, preprocess
from pipelines.checkpoint import read_checkpoint

DEPTH_SHAPE = (240, 320)
#: what a depth sensor's "no return" pixels (0, NaN, +inf) do: refused, or read as the far clip
NO_RETURN = ("refuse", "far")


def _as_batch(depth: np.ndarray | torch.Tensor, no_return: str = "refuse") -> tuple[torch.Tensor, bool]:
    """Validate a metric depth image or batch (see the module docstring for what is accepted);
    returns (B, 240, 320) float32 and whether the input was a single image."""
    if isinstance(depth, torch.Tensor):
        arr = depth.detach().cpu()
    elif isinstance(depth, np.ndarray):
        if depth.dtype.kind != "f":
            raise ValueError(f"depth must be a float array of metres, got dtype {depth.dtype}")
        arr = torch.from_numpy(np.ascontiguousarray(depth, dtype=np.float32))
    else:
        raise ValueError(f"depth must be a numpy array or torch tensor, got {type(depth).__name__}")
    if not arr.is_floating_point():
        raise ValueError(f"depth must be floating point metres, got dtype {arr.dtype}")
    single = arr.ndim == 2
    if single:
        arr = arr[None]
    if arr.ndim != 3 or tuple(arr.shape[1:]) != DEPTH_SHAPE or arr.shape[0] == 0:
        h, w = DEPTH_SHAPE
        raise ValueError(f"depth must have shape ({h}, {w}) or (B, {h}, {w}) with B >= 1, got {tuple(depth.shape)}")
    arr = arr.float()
    negative = arr < 0  # -inf included
    if negative.any():
        raise ValueError(f"depth must be metres >= 0, got {int(negative.sum())} negative pixels (min {float(arr[negative].min()):.3g})")
    missing = torch.isnan(arr) | (arr == 0) | (arr == torch.inf)
    if missing.any():
        if no_return == "refuse":
            n = {"NaN": int(torch.isnan(arr).sum()), "0": int((arr == 0).sum()), "+inf": int((arr == torch.inf).sum())}
            raise ValueError(f"depth holds a sensor's no-return values ({', '.join(f'{v} {k}' for k, v in n.items() if v)} "
                             f"pixels); mark invalid pixels with the far clip (>= {CLIP_M} m), or pass no_return='far'")  # fmt: skip
        arr = torch.where(missing, torch.tensor(CLIP_M, dtype=arr.dtype), arr)
    return arr, single


@dataclass
class HangPredictor:
    """P(fall) (classification) or CoM in metres, world frame (regression: (3,), trajectory:
    (51, 3)) from metric depth images of the thesis camera; ``no_return`` (`NO_RETURN`) what a
    sensor's 0 / NaN / +inf pixels do (module docstring)."""

    net: HangNet
    device: str = "cpu"
    no_return: str = "refuse"

    def __post_init__(self) -> None:
        if self.no_return not in NO_RETURN:
            raise ValueError(f"no_return must be one of {NO_RETURN}, got {self.no_return!r}")

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str = "cpu", no_return: str = "refuse") -> HangPredictor:
        path = Path(path)
        _, state, hp = read_checkpoint(path, "HangNet")
        if "head" not in hp:
            raise ValueError(f"{path}: checkpoint does not say which HangNet head it holds (hparams 'head')")
        net = HangNet(head=hp["head"], output_activation=hp.get("output_activation", "linear"))
        try:
            net.load_state_dict(state)
        except RuntimeError as e:
            raise ValueError(f"{path}: weights do not fit HangNet(head={hp['head']!r}): {e}") from None
        net.eval().to(device)
        return cls(net, device, no_return)

    @property
    def head(self) -> str:
        return self.net.head

    def preprocess(self, depth: np.ndarray | torch.Tensor) -> torch.Tensor:
        """(240, 320) or (B, 240, 320) metres -> (B, 1, 180, 240) network input."""
        batch, _ = _as_batch(depth, self.no_return)
        return preprocess(batch)

    @torch.no_grad()
    def predict(self, depth: np.ndarray | torch.Tensor) -> np.ndarray:
        """P(fall) (scalar or (B,)), or CoM (m): (3,)/(B, 3) or (51, 3)/(B, 51, 3); ValueError
        when the network's output is not finite (broken weights: no result is returned)."""
        batch, single = _as_batch(depth, self.no_return)
        out = self.net(preprocess(batch).to(self.device))
        if self.head == "classification":
            out = torch.sigmoid(out)
        out = out.float().cpu().numpy()
        bad = ~np.isfinite(out.reshape(len(out), -1)).all(axis=1)
        if bad.any():
            raise ValueError(f"the checkpoint's weights give non-finite outputs for this input ({int(bad.sum())} of "
                             f"{len(out)} images: NaN or inf {'P(fall)' if self.head == 'classification' else 'CoM'}): "
                             "the network is broken (diverged or corrupt weights), not the image")  # fmt: skip
        return out[0] if single else out


@dataclass
class ReleaseChoice:
    best: int  # index of the chosen candidate
    scores: np.ndarray  # (K,) P(fall) of each candidate


def choose_release(predictor: HangPredictor, render: Callable[[np.ndarray], np.ndarray], candidates: np.ndarray) -> ReleaseChoice:
    """Closing the loop: for each candidate release position (K, 3) m, world frame, get the
    depth image of the held cloth there (``render``, from the robot's camera or a simulator)
    and release where HangNet predicts the lowest P(fall). Candidates must be finite real
    numbers (ValueError before any rendering otherwise)."""
    if predictor.head != "classification":
        raise ValueError(f"choose_release needs a classification HangNet, got head {predictor.head!r}")
    c = np.asarray(candidates)
    if c.dtype.kind not in "fiu" or c.ndim != 2 or c.shape[1] != 3 or len(c) == 0:
        raise ValueError(f"candidates must be finite real metres of shape (K, 3) with K >= 1, got dtype {c.dtype} shape {c.shape}")
    candidates = c.astype(float)
    if not np.isfinite(candidates).all():
        rows = np.flatnonzero(~np.isfinite(candidates).all(axis=1))
        raise ValueError(f"candidates must be finite real metres of shape (K, 3); rows {rows.tolist()[:10]} of "
                         f"{len(candidates)} hold NaN or inf")  # fmt: skip
    depth = np.stack([render(k) for k in candidates])
    scores = np.atleast_1d(predictor.predict(depth))
    if not np.all(np.isfinite(scores)):
        raise ValueError(f"HangNet gave non-finite P(fall) {scores.tolist()}: no release can be chosen from them")
    return ReleaseChoice(int(np.argmin(scores)), scores)
