"""Ironing perception and control (thesis chapter 5): `segmentation` (RANSAC planes, k-means,
Euclidean clustering), `descriptors` (normals, WiLD, RSD), `path` (wrinkle mask, top view,
cleaning, skeleton path, waypoints), `plan` (`plan_ironing`), `controller` (eq. 5.6). No
simulator here: the simulated ironing scene is `synth.replay.iron`, its replay harness
`evaluation.iron` (`python evaluate.py task=iron`)."""

from pipelines.iron.controller import ControllerConfig, IroningController
from pipelines.iron.descriptors import normals, rsd, wild
from pipelines.iron.path import wrinkle_mask, wrinkleness
from pipelines.iron.plan import IroningPlan, plan_ironing

__all__ = ["ControllerConfig", "IroningController", "IroningPlan", "normals", "plan_ironing", "rsd", "wild", "wrinkle_mask", "wrinkleness"]
