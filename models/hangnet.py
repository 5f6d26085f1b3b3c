"""HangNet (thesis section 3.4): a small CNN on a preprocessed depth image.

Input: (B, 1, 180, 240) float32, the metric depth clipped at 2 m and scaled to [-1, 1]
(`preprocess` below, which the LightningModule and `pipelines.hang.HangPredictor` both apply). Trunk (the thesis and the authors' code):

    set 1: conv3x3(16, same) ELU, conv3x3(16, same) ELU, maxpool 2
    set 2: conv3x3(32, valid) ELU, maxpool 2
    set 3: like set 1;  set 4: like set 2     -> 32 x 10 x 13 = 4160 features
    dense 500 ELU  (the thesis text says 300; the published parameter counts need 500)

Heads:
- ``classification``: dense 1 -> logit of P(fall) (apply a sigmoid for the probability);
  2,099,705 trainable parameters.
- ``regression``: dense 3 -> CoM (x, y, z) in metres, world frame, at one time step;
  2,100,707 parameters. ``output_activation="elu"`` reproduces the thesis, which put an ELU on
  this layer; an ELU cannot output values below -1, so it cannot represent world
  coordinates below -1 m (and bends the output near 0); the default is linear.
- ``trajectory`` (ours): dense 153 -> all 51 x 3 CoM points (metres, world frame) at once.

A plain `nn.Module`: robots load it without Lightning (`pipelines.hang.HangPredictor`).
"""

from __future__ import annotations

import torch
from torch import nn

INPUT_SHAPE = (1, 180, 240)
HEADS = ("classification", "regression", "trajectory")


def _conv(cin: int, cout: int, same: bool) -> list[nn.Module]:
    return [nn.Conv2d(cin, cout, 3, padding=1 if same else 0), nn.ELU()]


class HangNet(nn.Module):
    def __init__(self, head: str = "classification", output_activation: str = "linear", hidden: int = 500, num_samples: int = 51):
        super().__init__()
        if head not in HEADS:
            raise ValueError(f"head must be one of {HEADS}, got {head!r}")
        if output_activation not in ("linear", "elu"):
            raise ValueError(f"output_activation must be 'linear' or 'elu', got {output_activation!r}")
        if output_activation == "elu" and head == "classification":
            raise ValueError("output_activation='elu' applies to the regression heads; classification outputs a logit")
        self.head, self.output_activation, self.num_samples = head, output_activation, num_samples
        self.features = nn.Sequential(
            *_conv(1, 16, True), *_conv(16, 16, True), nn.MaxPool2d(2, 2),
            *_conv(16, 32, False), nn.MaxPool2d(2, 2),
            *_conv(32, 16, True), *_conv(16, 16, True), nn.MaxPool2d(2, 2),
            *_conv(16, 32, False), nn.MaxPool2d(2, 2),
        )  # fmt: skip
        self.hidden = nn.Sequential(nn.Flatten(), nn.Linear(32 * 10 * 13, hidden), nn.ELU())
        out = {"classification": 1, "regression": 3, "trajectory": num_samples * 3}[head]
        self.out = nn.Linear(hidden, out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 1, 180, 240) -> classification (B,) logits; regression (B, 3) m;
        trajectory (B, 51, 3) m."""
        y = self.out(self.hidden(self.features(x)))
        if self.output_activation == "elu":
            y = nn.functional.elu(y)
        if self.head == "classification":
            return y[:, 0]
        if self.head == "trajectory":
            return y.view(-1, self.num_samples, 3)
        return y


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


#: Preprocessing constants (the authors' code), also written into exported model.json.
CLIP_M = 2.0
INPUT_HW = (180, 240)


def preprocess(depth: torch.Tensor) -> torch.Tensor:
    """Metric z-depth (B, 240, 320) float metres -> network input (B, 1, 180, 240):
    clipped to [0, 2] m, scaled to [-1, 1] (2 d / 2 - 1), anti-aliased bilinear resize.

    NaN and +-inf pixels are refused (ValueError): the clip would pass NaN through (a NaN
    P(fall) is not above the threshold, so it would read as "hangs") and the dataset has
    none; pixels that see nothing hold the far clip (the dataset's 100.0 m, any value >=
    `CLIP_M`). `pipelines.hang.HangPredictor` can map a sensor's no-return values first."""
    if not isinstance(depth, torch.Tensor) or not depth.is_floating_point() or depth.ndim != 3:
        what = f"{depth.dtype} {tuple(depth.shape)}" if isinstance(depth, torch.Tensor) else type(depth).__name__
        raise ValueError(f"depth must be a floating point tensor (B, H, W) of metres, got {what}")
    finite = torch.isfinite(depth)
    if not bool(finite.all()):
        n = {"NaN": int(torch.isnan(depth).sum()), "+inf": int((depth == torch.inf).sum()), "-inf": int((depth == -torch.inf).sum())}
        raise ValueError(f"depth must be finite metres, got {', '.join(f'{v} {k}' for k, v in n.items() if v)} pixels of "
                         f"{depth.numel()}: pixels that see nothing hold the far clip (>= {CLIP_M:g} m, the dataset's 100.0)")  # fmt: skip
    x = depth.clamp(0.0, CLIP_M) * (2.0 / CLIP_M) - 1.0
    return nn.functional.interpolate(x[:, None], size=INPUT_HW, mode="bilinear", align_corners=False, antialias=True)


#: What each head outputs (the model card's ``output``).
OUTPUTS = {
    "classification": {"name": "logit", "shape": ["B"], "units": "none",
                       "meaning": "logit of P(fall); P(fall) = sigmoid(logit); the cloth is predicted to fall when P(fall) > threshold"},
    "regression": {"name": "com", "shape": ["B", 3], "units": "m",
                   "meaning": "cloth centre of mass (x, y, z) at target_step after release, world frame"},
    "trajectory": {"name": "com_trajectory", "shape": ["B", 51, 3], "units": "m",
                   "meaning": "cloth centre of mass at 24 fps from the release (51 samples, 2.08 s), world frame"},
}  # fmt: skip
#: P(fall) above which `pipelines.hang.HangPredictor` and the reports call a cloth fallen.
THRESHOLD = 0.5
WORLD_FRAME = "the hanging scene's world frame: metres, z up, the floor at z = 0, the rack's top bar along y at x = 0"


def model_card(net: HangNet, camera: dict | None, target_step: int | None = None, test_metrics: dict | None = None,
               files: dict[str, str] | None = None) -> dict:  # fmt: skip
    """The exported HangNet's ``model.json``: what a robot integrator needs to feed it and read
    it. ``camera`` the training set's camera (`synth.config.CameraConfig` fields; None: not
    recorded), ``test_metrics`` the run's test metrics, ``files`` {file name: SHA-256} of the
    exported weights. Also its ``intended_use``, ``limitations`` and ``num_parameters`` (the
    count of the network's parameters, every one, trainable or not); a classifier's card has
    ``table_7_1`` (`table_7_1`)."""
    from pipelines.hang import DEPTH_SHAPE

    h, w = DEPTH_SHAPE
    cam = None
    if camera:
        fx, fy, cx, cy, width, height = camera["intrinsics"]
        cam = {"image_hw": [int(height), int(width)], "intrinsics_px": {"fx": fx, "fy": fy, "cx": cx, "cy": cy},
               "model": "pinhole, no distortion; depth is z along the optical axis: pixel (u, v) = (fx X / Z + cx, fy Y / Z + cy)",
               "world_from_camera": camera["world_from_camera"], "camera_axes": "OpenCV: x right, y down, z forward",
               "world_frame": WORLD_FRAME,
               "note": "the training set's nominal camera; the randomized preset jitters it (synth.config.CameraConfig)"}  # fmt: skip
    card = {
        "model": "HangNet",
        "head": net.head,
        "input": {"name": "input", "shape": ["B", *INPUT_SHAPE], "dtype": "float32", "memory_format": "NCHW"},
        "camera": cam or "not recorded in the checkpoint (trained before it was): the thesis camera, synth.config.CameraConfig",
        "preprocessing": {
            "from": {"shape": [h, w], "dtype": "float32", "units": "m", "meaning": "z-depth image of that camera"},
            "invalid_pixels": f"pixels that see nothing must hold the far clip (any value >= {CLIP_M:g} m), as in the training "
                              "data; a sensor's no-return values (0, NaN, +inf) are refused by pipelines.hang.HangPredictor unless "
                              "no_return='far' maps them to the far clip; negative depth is refused",
            "formula": f"x = min(max(depth, 0), {CLIP_M:g}) * {2 / CLIP_M:g} - 1  (in [-1, 1]), then resized {h}x{w} -> "
                       f"{INPUT_HW[0]}x{INPUT_HW[1]} bilinear with antialiasing, align_corners=False",
            "clip_m": [0.0, CLIP_M],
            "resize": {"to": list(INPUT_HW), "mode": "bilinear", "antialias": True, "align_corners": False},
            "reference": "models.hangnet.preprocess",
        },
        "output": OUTPUTS[net.head] | ({"target_step": target_step} if net.head == "regression" else {})
                  | ({"frame": WORLD_FRAME} if net.head != "classification" else {}),
        "output_activation": net.output_activation,
        "test_metrics": test_metrics or "not found beside the checkpoint (runs/<run>/metrics.json)",
        "files_sha256": files or {},
        "intended_use": INTENDED_USE,
        "limitations": list(LIMITATIONS),
        "num_parameters": sum(p.numel() for p in net.parameters()),
    }  # fmt: skip
    if net.head == "classification":
        card["decision"] = {"threshold": THRESHOLD, "rule": "fell = sigmoid(logit) > threshold"}
        card["table_7_1"] = table_7_1(test_metrics)
    return card


#: the model card's ``intended_use`` and ``limitations`` (every head)
INTENDED_USE = ("Research use: predicting from one simulated depth image whether a garment dropped on the hanger rack falls "
                "(or, for the regression heads, where its centre of mass goes), to choose the release point, as in the thesis "
                "(section 3.4).")  # fmt: skip
LIMITATIONS = [
    "trained and tested on simulated depth images only; not validated on a real depth sensor",
    "one nominal camera pose, the training set's (`camera`): other poses or intrinsics are untested",
    "only the garment families (types, sizes, materials) of its training set (`training.dataset`)",
]


def table_7_1(test_metrics: dict | None) -> dict | None:
    """A classifier's test precision, recall and F1 (fractions in [0, 1]) per class, as the
    thesis's table 7.1: ``{"floor": {...}, "hanged": {...}}`` from the run's ``test/{precision,
    recall,f1}_fell`` and ``test/{...}_hanged`` (`models.lit_hangnet`); a metric the run did not
    log is None, and the whole table None when it logged none of them."""
    metrics = test_metrics if isinstance(test_metrics, dict) else {}
    table = {row: {name: metrics.get(f"test/{name}_{label}") for name in ("precision", "recall", "f1")}
             for row, label in (("floor", "fell"), ("hanged", "hanged"))}  # fmt: skip
    return table if any(v is not None for row in table.values() for v in row.values()) else None
