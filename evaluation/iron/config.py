"""Settings of the ironing replay (``iron.*`` in `configs/task/iron.yaml`) and the constants of
its protocol.

Words: the *WiLD band* (low, high) is eq. 5.5's window on the normalised WiLD value that flags
a wrinkle (the thesis's is `pipelines.iron.path.BAND`, (0.4, 0.95)); `BAND_GRID` is the grid of
candidate bands searched by the calibration; a *plan band* (``iron.ironing_bands``, a row's
``spec.band``) names which band and normalisation an ironing trial plans and stops with:
``thesis`` (the thesis's band, min-max normalised), ``calibrated`` (the band calibrated on the
calibration trials, min-max normalised) or ``raw`` (ours: the thesis's band on the descriptor's
own values, `pipelines.iron.path.normalisation_bounds` "none").
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from evaluation.config import EvaluateConfig, check_base, require, to_dataclass
from pipelines.iron import ControllerConfig
from synth.replay.iron import IroningSceneConfig

PLAN_BANDS = ("thesis", "calibrated", "raw")
#: the normalisation (`pipelines.iron.path.NORMALISATIONS`) each plan band plans with
PLAN_NORMALISE = {"thesis": "minmax", "calibrated": "minmax", "raw": "none"}
KINDS = ("perception", "calibration", "ironing", "flat")
SEED_OFFSET = {"perception": 0, "calibration": 10_000, "ironing": 20_000, "flat": 30_000}
RSD_THRESHOLD = 0.05  # m: RSD flags a wrinkle where r_min is below it (half the plane radius; the thesis gives no value)
#: An ironing trial stops when the garment's footprint on the board in a scan (the plan's
#: ``stages["footprint_m2"]``) falls below this share of the first scan's: the garment was pushed
#: off the board or rucked up, a failed trial, not one to iron again. The scan decides; the
#: simulator's share of nodes beyond the board's outline is recorded beside it, as a measurement.
FOOTPRINT_LIMIT = 0.9
#: The calibration grids: WiLD bands (low, high) in steps of 0.05, RSD r_min thresholds (m).
_STEPS = np.round(np.arange(0.0, 1.0001, 0.05), 2)
BAND_GRID = [(float(lo), float(hi)) for lo in _STEPS for hi in _STEPS if hi > lo]
RSD_GRID = [float(t) for t in np.round(np.arange(0.005, 0.1001, 0.0025), 4)]
WILD_NAMES = ("wild_exact", "wild_voxel", "wild_exact_pct")  # the WiLD masks calibrated on the grid


def grid_key(band) -> str:
    """A band's key in a row's calibration grid."""
    return f"{band[0]:.2f},{band[1]:.2f}"


def threshold_key(t: float) -> str:
    """An RSD threshold's key in a row's calibration grid."""
    return f"{t:.4f}"


@dataclass
class IronConfig:
    """``perception_trials`` (table 7.5, half one wrinkle, half two), ``calibration_trials``
    (separate scenes that calibrate the WiLD band and the RSD threshold), ``ironing_trials``
    (table 7.6 / figure 7.10) run once per plan band of ``ironing_bands``, ``max_iterations``
    ironing passes per trial; ``workers`` processes; ``run_missing`` false reports only the
    trials already in ``trials.jsonl``; ``scene`` the simulated world
    (`synth.replay.iron.IroningSceneConfig`), ``controller`` the eq. 5.6 force controller
    (`pipelines.iron.ControllerConfig`; thesis: -20 N, K_f 0.005 (m/s)/N per period in eq. 5.6's velocity form)."""

    perception_trials: int = 10
    calibration_trials: int = 10
    ironing_trials: int = 5
    max_iterations: int = 3
    ironing_bands: list[str] = field(default_factory=lambda: list(PLAN_BANDS))
    workers: int = 2
    run_missing: bool = True
    scene: IroningSceneConfig = field(default_factory=IroningSceneConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)


@dataclass
class IronEvaluateConfig(EvaluateConfig):
    task: str = "iron"
    iron: IronConfig = field(default_factory=IronConfig)


def check(cfg) -> tuple[IroningSceneConfig, ControllerConfig]:
    """Ranges and choices of ``cfg.iron``; returns the scene and controller as the library's
    dataclasses."""
    check_base(cfg, IronEvaluateConfig)
    c = cfg.iron
    for k in ("perception_trials", "calibration_trials", "ironing_trials", "max_iterations"):
        require(c[k] >= 0, f"iron.{k}", ">= 0", c[k])
    require(c.workers >= 1, "iron.workers", ">= 1", c.workers)
    for b in c.ironing_bands:
        require(b in PLAN_BANDS, "iron.ironing_bands", f"among {PLAN_BANDS}", b)
    require(not (c.calibration_trials == 0 and c.perception_trials > 0), "iron.calibration_trials",
            "> 0 to calibrate the thresholds reported beside the thesis's", c.calibration_trials)  # fmt: skip
    require(not ("calibrated" in c.ironing_bands and c.calibration_trials == 0), "iron.calibration_trials",
            "> 0 for ironing with the calibrated band", c.calibration_trials)  # fmt: skip
    scene = to_dataclass(IroningSceneConfig, c.scene, "iron.scene")
    controller = to_dataclass(ControllerConfig, c.controller, "iron.controller")
    require(scene.dt > 0 and scene.iron_dt > 0, "iron.scene.dt and iron.scene.iron_dt", "> 0 s", (scene.dt, scene.iron_dt))
    require(controller.target_force < 0, "iron.controller.target_force", "< 0 N (pressing down)", controller.target_force)
    return scene, controller


def row_config(scene: IroningSceneConfig, controller: ControllerConfig, max_iterations: int) -> dict:
    """What decides an ironing row besides its spec (and the code's revision)."""
    return {"scene": asdict(scene), "controller": asdict(controller), "max_iterations": int(max_iterations)}
