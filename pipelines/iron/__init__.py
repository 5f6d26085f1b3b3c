"""Ironing perception (thesis chapter 5): surface descriptors so far (`descriptors`: normals,
WiLD, RSD). The segmentation, path and controller stages are to come (issue 6)."""

from pipelines.iron.descriptors import normals, rsd, wild

__all__ = ["normals", "rsd", "wild"]
