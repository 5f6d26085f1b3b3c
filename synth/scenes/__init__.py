"""Name -> scene factory for `python -m synth dataset=NAME`."""

from __future__ import annotations

from synth.writer import SceneFactory


def factory(name: str) -> SceneFactory:
    if name == "hanging":
        from synth.scenes.hanging import HangingScene

        return HangingScene
    if name == "strip":
        from synth.scenes.strip import StripScene

        return StripScene
    raise ValueError(f"unknown dataset {name!r}; expected one of: hanging, strip")
