"""Ironing perception and control (thesis chapter 5). So far: surface descriptors
(`descriptors`: normals, WiLD, RSD), the path stage (`path`: wrinkle mask, top view, cleaning,
skeleton path, waypoints) and the force controller (`controller`). The board/garment
segmentation, `plan_ironing` and the simulated scene are to come (issue 6)."""

from pipelines.iron.controller import ControllerConfig, IroningController
from pipelines.iron.descriptors import normals, rsd, wild
from pipelines.iron.path import wrinkle_mask, wrinkleness

__all__ = ["ControllerConfig", "IroningController", "normals", "rsd", "wild", "wrinkle_mask", "wrinkleness"]
