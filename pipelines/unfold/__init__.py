"""Model-less garment unfolding (thesis chapter 4): `plan_unfold` on a top-view height map,
`plan_unfold_rgbd` (colour segmentation) and `plan_unfold_cloud` (3D segmentation) from
sensor data. Stages: `segmentation`, `contour`, `clustering`, `pick_place`."""

from pipelines.unfold.plan import METHODS, UnfoldPlan, plan_unfold, plan_unfold_cloud, plan_unfold_rgbd

__all__ = ["METHODS", "UnfoldPlan", "plan_unfold", "plan_unfold_cloud", "plan_unfold_rgbd"]
