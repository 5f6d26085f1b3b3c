"""Settings of the unfolding replay (``unfold.*`` in `configs/task/unfold.yaml`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from evaluation.config import EvaluateConfig, check_base, require, to_dataclass
from synth.replay.garments import CATEGORIES
from synth.replay.unfold import SceneConfig

VARIANTS = ("colour", "3d")
#: The thesis's planner and ours (both on the same trials): clustering and fold-edge rule.
METHODS = {
    "thesis": {"clustering": "watershed", "rule": "bumpiness", "pick": "extend"},
    "ours": {"clustering": "threshold", "rule": "steps", "pick": "farthest", "start": "centre"},
    # ours with a stopping rule (an option, compared on the same trials): a highest region under
    # 5% of the garment is a crumple, not a fold (the share chosen before running it)
    "ours_stop": {"clustering": "threshold", "rule": "steps", "pick": "farthest", "start": "centre", "min_region_share": 0.05},
}
IOU_MIN = 0.9  # segmentation succeeds at this mask IoU with the true silhouette
MAX_ACTIONS = 3  # actions per trial


@dataclass
class UnfoldConfig:
    """``trials_7_3`` trials per category for table 7.3 (both variants), ``trials_7_4`` per
    category for table 7.4 (3D variant; its first trials are 7.3's), each with every method;
    ``workers`` processes; ``overlays`` draws figure 7.8 (12 more short simulations);
    ``run_missing`` false reports only the trials already in ``trials.jsonl``; ``scene`` the
    simulated world (`synth.replay.unfold.SceneConfig`)."""

    categories: list[str] = field(default_factory=lambda: list(CATEGORIES))
    trials_7_3: int = 5
    trials_7_4: int = 20
    variants: list[str] = field(default_factory=lambda: list(VARIANTS))
    methods: list[str] = field(default_factory=lambda: ["thesis", "ours"])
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
    require(u.workers >= 1, "unfold.workers", ">= 1", u.workers)
    require(len(u.categories) > 0, "unfold.categories", "non-empty", list(u.categories))
    require(len(u.methods) > 0, "unfold.methods", "non-empty", list(u.methods))
    scene = to_dataclass(SceneConfig, u.scene, "unfold.scene")
    require(scene.dt > 0, "unfold.scene.dt", "> 0 s", scene.dt)
    require(scene.max_edge > 0, "unfold.scene.max_edge", "> 0 m", scene.max_edge)
    return scene


def row_config(scene: SceneConfig) -> dict:
    """What decides an unfolding row besides its spec: the scene (and the code's revision)."""
    return {"scene": asdict(scene)}
