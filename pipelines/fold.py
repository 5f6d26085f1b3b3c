"""Robot-facing FoldNet: the strip's state from one RGB image (thesis 6.4.2).

    est = StripStateEstimator.from_checkpoint("runs/foldnet/checkpoints/best.ckpt")
    midline = est.predict(rgb)     # rgb: uint8 (224, 224, 3) or (B, 224, 224, 3)
                                   # -> float32 (241, 3) or (B, 241, 3), metres, strip frame

The strip frame: origin at the fixed end, x along the flat strip, z up. Needs torch only (no
Lightning, no simulator). The checkpoint (a Lightning checkpoint of
`models.lit_foldnet.FoldNetModule`, or a plain ``{"state_dict", "hyper_parameters"}``) is
read with ``weights_only=True``: a file cannot run code.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from models.foldnet import INPUT_SIZE, FoldNet, preprocess
from pipelines.checkpoint import read_checkpoint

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
        net = FoldNet(input_size=int(hp.get("input_size", INPUT_SIZE)))
        try:
            net.load_state_dict(state)
        except RuntimeError as e:
            raise ValueError(f"{path}: weights do not fit FoldNet(input_size={net.input_size}): {e}") from None
        bad = [k for k, v in net.state_dict().items() if not torch.isfinite(v).all()]
        if bad:
            raise ValueError(f"{path}: non-finite weights in {bad[0]} ({len(bad)} tensors): a corrupt checkpoint")
        net.init = str(hp.get("init", "unknown"))
        net.eval().to(device)
        return cls(net, device)

    def preprocess(self, rgb) -> torch.Tensor:
        """uint8 (224, 224, 3) or (B, 224, 224, 3) -> the network input (B, 3, S, S) float32."""
        batch, _ = _as_batch(rgb)
        return preprocess(batch, self.net.input_size)

    @torch.no_grad()
    def predict(self, rgb) -> np.ndarray:
        """float32 (241, 3) or (B, 241, 3): the midline, metres, strip frame."""
        batch, single = _as_batch(rgb)
        out = self.net(preprocess(batch, self.net.input_size).to(self.device)).float().cpu().numpy()
        return out[0] if single else out
