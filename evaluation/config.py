"""Typed configuration of `python evaluate.py` (Hydra structured configs).

`configs/evaluate.yaml` picks one option of the ``task`` group (`configs/task/<task>.yaml`),
whose schema is the task's dataclass (`evaluation.<task>.config`), registered here in Hydra's
ConfigStore at the global package. So every key is typed: an unknown key, or a value of the
wrong type (``unfold.workers=two``), fails at composition with Hydra's message naming the key;
ranges and choices are checked by the task's ``check`` before any trial runs. The replay
worlds' settings (``unfold.scene``, ``iron.scene``, ``iron.controller``) are the library's own
frozen dataclasses (`synth.replay.unfold.SceneConfig`, ...), so their defaults are written once,
and every field can be overridden without ``+``.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass

from omegaconf import DictConfig, ListConfig, OmegaConf


class ConfigError(ValueError):
    """A configuration value out of its range or choices; the message names the key."""


@dataclass
class EvaluateConfig:
    """Keys every task has. ``name``: the report's folder under ``reports/`` (default: the task);
    ``out``: the folder itself (default ``reports/<name>``); ``label``: the banner on the report
    (default per task); ``resume``: ``same`` resumes only rows of the same row config and code
    revision (`evaluation.harness`), ``any`` joins rows of other revisions after ``spot_rerun``
    rows of each rerun identical, ``rerun`` runs those rows again; rows of another row config
    are always refused."""

    task: str = "hang"
    name: str | None = None
    out: str | None = None
    seed: int = 0
    label: str | None = None
    resume: str = "same"
    spot_rerun: int = 1


def schema(cls: type) -> DictConfig:
    """``cls`` as a structured config whose nested frozen dataclasses can be overridden (OmegaConf
    makes a frozen dataclass read-only; here their nodes inherit the root's flag instead)."""
    node = OmegaConf.structured(cls)

    def walk(n) -> None:
        OmegaConf.set_readonly(n, None)
        for k in n.keys() if isinstance(n, DictConfig) else range(len(n)):
            child = n._get_node(k)
            if isinstance(child, (DictConfig, ListConfig)):
                walk(child)

    walk(node)
    return node


def register() -> None:
    """Register every task's schema as ``task/<task>_schema`` (package ``_global_``)."""
    from hydra.core.config_store import ConfigStore

    from evaluation.fold.config import FoldEvaluateConfig
    from evaluation.fold_control.config import FoldControlEvaluateConfig
    from evaluation.hang.config import HangEvaluateConfig
    from evaluation.iron.config import IronEvaluateConfig
    from evaluation.unfold.config import UnfoldEvaluateConfig

    cs = ConfigStore.instance()
    tasks = (("hang", HangEvaluateConfig), ("unfold", UnfoldEvaluateConfig), ("iron", IronEvaluateConfig), ("fold", FoldEvaluateConfig),
             ("fold_control", FoldControlEvaluateConfig))  # fmt: skip
    for task, cls in tasks:
        cs.store(group="task", name=f"{task}_schema", node=schema(cls), package="_global_")


def to_dataclass(cls: type, node, key: str):
    """A frozen library dataclass from its config node, tuples restored (lists in OmegaConf) and
    their lengths checked; ``key`` names the node in errors."""
    values = OmegaConf.to_container(node, resolve=True) if isinstance(node, (DictConfig, ListConfig)) else dict(node)
    hints = typing.get_type_hints(cls)
    out = {}
    for f in dataclasses.fields(cls):
        if f.name not in values:
            continue
        v, hint = values[f.name], hints[f.name]
        if typing.get_origin(hint) is tuple:
            args = typing.get_args(hint)
            if args and args[-1] is not Ellipsis and len(v) != len(args):
                raise ConfigError(f"{key}.{f.name} must have {len(args)} values, got {len(v)}: {v}")
            v = tuple(v)
        out[f.name] = v
    try:
        return cls(**out)
    except ValueError as e:  # the dataclass's own checks (e.g. `ControllerConfig.__post_init__`)
        raise ConfigError(f"{key}: {e}") from None


def require(ok: bool, key: str, expected: str, got) -> None:
    """Raise `ConfigError` naming ``key`` unless ``ok``."""
    if not ok:
        raise ConfigError(f"{key} must be {expected}, got {got!r}")


def conform(cfg, cls: type) -> None:
    """Refuse keys that ``cls`` does not have (Hydra's ``+key=`` adds keys even to a typed
    config) and values of the wrong type, naming the key."""
    from omegaconf.errors import OmegaConfBaseException

    try:
        OmegaConf.merge(schema(cls), OmegaConf.to_container(cfg, resolve=True))
    except OmegaConfBaseException as e:
        key = getattr(e, "full_key", None) or "?"
        hint = "the keys and types of this task: `python evaluate.py task=... --cfg job`"
        raise ConfigError(f"{key}: {str(e).splitlines()[0]} ({hint})") from None


def check_base(cfg, cls: type) -> None:
    """`conform` to ``cls``, then the keys every task has."""
    conform(cfg, cls)
    require(cfg.resume in ("same", "any", "rerun"), "resume", "'same', 'any' or 'rerun'", cfg.resume)
    require(cfg.spot_rerun >= 1, "spot_rerun", ">= 1 (rows of each other revision rerun before resume=any joins them)", cfg.spot_rerun)
    require(cfg.seed >= 0, "seed", ">= 0", cfg.seed)
