"""Ship a HangNet checkpoint to robots: `python export.py ckpt=PATH out=DIR`.

Writes ``DIR/model.onnx`` (dynamic batch), ``DIR/model.ts`` (TorchScript) and ``DIR/model.json``
(input shape and dtype, preprocessing constants, output meaning and units, the training
data's fingerprint, the git revision). Both exports take the *preprocessed* input
(B, 1, 180, 240); model.json says how to make it from a metric depth image.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig

from datasets.provenance import generator_string
from models.hangnet import CLIP_M, INPUT_HW, INPUT_SHAPE
from pipelines.hang import DEPTH_SHAPE, HangPredictor

log = logging.getLogger("export")

OUTPUTS = {
    "classification": {
        "name": "logit",
        "shape": ["B"],
        "meaning": "logit of P(fall); P(fall) = sigmoid(logit); fell = P > 0.5",
        "units": "none",
    },
    "regression": {
        "name": "com",
        "shape": ["B", 3],
        "meaning": "cloth centre of mass (x, y, z) at target_step after release, world frame",
        "units": "m",
    },
    "trajectory": {
        "name": "com_trajectory",
        "shape": ["B", 51, 3],
        "meaning": "cloth centre of mass at 24 fps from the release, world frame",
        "units": "m",
    },
}


def export(ckpt: str | Path, out: str | Path, opset: int = 17) -> Path:
    ckpt, out = Path(ckpt), Path(out)
    predictor = HangPredictor.from_checkpoint(ckpt)
    net = predictor.net.eval()
    meta = torch.load(ckpt, map_location="cpu", weights_only=False)
    hp = meta.get("hyper_parameters", {})
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}."))
    try:
        example = torch.zeros(2, *INPUT_SHAPE)
        out_name = OUTPUTS[net.head]["name"]
        torch.onnx.export(
            net, (example,), str(tmp / "model.onnx"), input_names=["input"], output_names=[out_name],
            dynamic_axes={"input": {0: "batch"}, out_name: {0: "batch"}}, opset_version=opset, dynamo=False,
        )  # fmt: skip
        torch.jit.save(torch.jit.trace(net, example), str(tmp / "model.ts"))
        card = {
            "model": "HangNet",
            "head": net.head,
            "input": {"name": "input", "shape": ["B", *INPUT_SHAPE], "dtype": "float32"},
            "preprocessing": {
                "from": {
                    "shape": list(DEPTH_SHAPE),
                    "dtype": "float32",
                    "units": "m",
                    "meaning": "z-depth of the thesis camera, far clip for no return",
                },
                "clip_m": [0.0, CLIP_M],
                "scale": "x = clip(depth, 0, 2) * (2 / 2) - 1, in [-1, 1]",
                "resize": {"to": list(INPUT_HW), "mode": "bilinear", "antialias": True, "align_corners": False},
                "reference": "models.hangnet.preprocess",
            },
            "output": OUTPUTS[net.head] | ({"target_step": hp.get("target_step")} if net.head == "regression" else {}),
            "output_activation": net.output_activation,
            "training": meta.get("laundrylab", {}),
            "checkpoint": str(ckpt),
            "epoch": meta.get("epoch"),
            "generator": generator_string(),
        }
        (tmp / "model.json").write_text(json.dumps(card, indent=1, sort_keys=True))
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    log.info("exported %s -> %s", ckpt, out)
    return out


@hydra.main(version_base="1.3", config_path="configs", config_name="export")
def main(cfg: DictConfig) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    export(cfg.ckpt, cfg.out, cfg.opset)


if __name__ == "__main__":
    main()
