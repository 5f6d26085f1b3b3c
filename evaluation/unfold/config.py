"""Settings of the unfolding replay (``unfold.*`` in `configs/task/unfold.yaml`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from evaluation.config import EvaluateConfig, check_base, require, to_dataclass
from pipelines.unfold import METHODS as PLAN_METHODS
from synth.replay.garments import CATEGORIES
from synth.replay.unfold import SceneConfig

VARIANTS = ("colour", "3d")
#: The methods compared on the same trials: `pipelines.unfold.METHODS` by name.
METHODS = tuple(PLAN_METHODS)
#: The robot's manipulation paths (`synth.replay.unfold.UnfoldWorld.unfold_action`); the
#: thesis unfolded with rectangular or trapezoidal ones (4.6).
PATHS = ("trapezoidal", "rectangular", "circular")
IOU_MIN = 0.9  # segmentation succeeds at this mask IoU with the true silhouette
MAX_ACTIONS = 3  # actions per trial
PLACE_TOLERANCE = 0.05  # m: pick & place succeeds with the place this close to where the picked point belongs
#: Categories of the thesis's table 7.4 (its "all" column); others get columns of their own.
TABLE_7_4_CATEGORIES = ("skirt", "jacket", "pants", "polo", "robe")


@dataclass
class UnfoldConfig:
    """``trials_7_3`` trials per category for table 7.3 (both variants; 3 single and 2 double
    folds in every 5, as the thesis), ``trials_7_4`` per category for table 7.4 (3D variant; its
    first trials are 7.3's, the rest make half of them single and half double folds, as the
    thesis), each with every method of ``methods`` (`pipelines.unfold.METHODS`); ``path`` the
    robot's manipulation path (`PATHS`; the thesis's unfolding used trapezoidal or rectangular
    ones); ``max_actions`` per trial; ``workers`` processes; ``overlays`` draws figure 7.8 (12
    more short simulations);
    ``run_missing`` false reports only the trials already in ``trials.jsonl``; ``scene`` the
    simulated world (`synth.replay.unfold.SceneConfig`)."""

    categories: list[str] = field(default_factory=lambda: list(CATEGORIES))
    trials_7_3: int = 5
    trials_7_4: int = 20
    variants: list[str] = field(default_factory=lambda: list(VARIANTS))
    methods: list[str] = field(default_factory=lambda: ["thesis", "ours"])
    path: str = "trapezoidal"
    max_actions: int = MAX_ACTIONS
    workers: int = 2
    overlays: bool = True
    run_missing: bool = True
    scene: SceneConfig = field(default_factory=SceneConfig)


@dataclass
class UnfoldEvaluateConfig(EvaluateConfig):
    task: str = "unfold"
    unfold: UnfoldConfig = field(default_factory=UnfoldConfig)


def check(cfg) -> SceneConfig:
    """Ranges and choices of ``cfg.unfold``; returns the scene as the library's dataclass."""
    check_base(cfg, UnfoldEvaluateConfig)
    u = cfg.unfold
    for c in u.categories:
        require(c in CATEGORIES, "unfold.categories", f"among {CATEGORIES}", c)
    for v in u.variants:
        require(v in VARIANTS, "unfold.variants", f"among {VARIANTS}", v)
    for m in u.methods:
        require(m in METHODS, "unfold.methods", f"among {tuple(METHODS)}", m)
    for k in ("trials_7_3", "trials_7_4"):
        require(u[k] >= 0, f"unfold.{k}", ">= 0", u[k])
    require(u.path in PATHS, "unfold.path", f"one of {PATHS}", u.path)
    require(u.max_actions >= 1, "unfold.max_actions", ">= 1", u.max_actions)
    require(u.workers >= 1, "unfold.workers", ">= 1", u.workers)
    require(len(u.categories) > 0, "unfold.categories", "non-empty", list(u.categories))
    require(len(u.methods) > 0, "unfold.methods", "non-empty", list(u.methods))
    scene = to_dataclass(SceneConfig, u.scene, "unfold.scene")
    require(scene.dt > 0, "unfold.scene.dt", "> 0 s", scene.dt)
    require(scene.max_edge > 0, "unfold.scene.max_edge", "> 0 m", scene.max_edge)
    return scene


def row_config(scene: SceneConfig, path: str = "trapezoidal", max_actions: int = MAX_ACTIONS) -> dict:
    """What decides an unfolding row besides its spec: the scene, the manipulation path, the
    action limit (and the code's revision)."""
    return {"scene": asdict(scene), "path": path, "max_actions": int(max_actions)}
