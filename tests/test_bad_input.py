"""Bad input to the robot-facing entry points: each raises a ValueError that names the argument,
what was expected and what came, instead of a silent wrong result, a numpy TypeError or
OverflowError, or an allocation of gigabytes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from tests.test_iron_descriptors import plane
from tests.test_iron_plan import scene
from tests.test_unfold import folded_map, table_cloud

# --- hanging -------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_hangnet_preprocess_refuses_non_finite_depth(bad):
    from models.hangnet import preprocess

    depth = torch.full((2, 240, 320), 100.0)
    depth[1, 10, 10:13] = bad
    with pytest.raises(ValueError, match=r"depth .*3 .*pixels.*far clip"):
        preprocess(depth)
    with pytest.raises(ValueError, match=r"depth must be a floating point"):
        preprocess(torch.zeros((1, 240, 320), dtype=torch.int64))


def test_the_readme_example_cannot_print_hangs_for_nan_depth():
    """The README's shipped-weights example: preprocess, then the ONNX logit; a NaN pixel must
    stop it at preprocess (a NaN P(fall) is not > 0.5 and would print "hangs")."""
    from models.hangnet import preprocess

    ex = np.load(Path(__file__).resolve().parent.parent / "weights" / "examples.npz")
    depth = ex["depth"].copy()
    depth[0, 120, 160] = np.nan
    with pytest.raises(ValueError, match="1 NaN"):
        preprocess(torch.from_numpy(depth))


def _huge(head: str = "classification"):
    from models.hangnet import HangNet

    torch.manual_seed(0)
    net = HangNet(head).eval()
    with torch.no_grad():
        for p in net.parameters():
            p.mul_(1e18)  # finite weights, but the activations overflow float32
    return net


def test_hang_predictor_refuses_non_finite_network_outputs():
    from pipelines.hang import HangPredictor, choose_release

    depth = np.full((240, 320), 100.0, np.float32)
    depth[60:200, 100:220] = 1.2
    for head in ("classification", "trajectory"):
        p = HangPredictor(_huge(head))
        with pytest.raises(ValueError, match="checkpoint's weights give non-finite outputs"):
            p.predict(depth)
    with pytest.raises(ValueError, match="non-finite outputs"):
        choose_release(HangPredictor(_huge()), lambda c: depth, np.zeros((2, 3)))


@pytest.mark.parametrize("candidates", [[[0, 0, np.nan]], [[0, np.inf, 1.5], [0, 0, 1.5]], [[0, 0, 1 + 1j]], [["a", "b", "c"]]])
def test_choose_release_refuses_non_finite_or_non_real_candidates(candidates):
    from models.hangnet import HangNet
    from pipelines.hang import HangPredictor, choose_release

    torch.manual_seed(0)
    calls = []

    def render(c):
        calls.append(c)
        return np.full((240, 320), 100.0, np.float32)

    with pytest.raises(ValueError, match=r"candidates must be finite .*\(K, 3\)"):
        choose_release(HangPredictor(HangNet("classification").eval()), render, np.array(candidates))
    assert not calls  # refused before any rendering


# --- folding -------------------------------------------------------------------------------


def test_folding_controller_refuses_complex_and_non_finite_states():
    from models.fold_policy import FoldPolicy
    from pipelines.fold import FoldingController

    torch.manual_seed(0)
    ctl = FoldingController(FoldPolicy(3).eval(), "petrik")
    assert np.isfinite(ctl.act(np.array([0.1, 0.2, 0.3])))
    for bad in (np.array([0.1 + 1j, 0.2, 0.3]), torch.tensor([0.1 + 1j, 0.2, 0.3]), np.array([0.1, 0.2, 0.3]) + 0j):
        with pytest.raises(ValueError, match=r"state must be a real numeric .*not complex\), got dtype complex"):
            ctl.act(bad)
    with pytest.raises(ValueError, match="non-finite"):
        ctl.act(np.array([0.1, np.nan, 0.3]))
    with torch.no_grad():  # finite parameters whose activations overflow: +inf and -inf meet in the hidden layer
        ctl.policy.input_scale.fill_(1e-38)
        ctl.policy.hidden.weight.copy_(torch.tensor([[1.0, -1.0, 0.0]] * 20))
    with pytest.raises(ValueError, match="policy's weights give a non-finite motion angle"):
        ctl.act(np.array([10.0, 10.0, 0.0]))


# --- ironing -------------------------------------------------------------------------------


def test_exact_wild_refuses_a_millimetre_cloud_as_the_voxel_method_does():
    from pipelines.iron import normals, wild

    mm = plane() * 1000.0  # the 0.3 m test plane in millimetres
    vp = [0.0, 0.0, 1000.0]
    with pytest.raises(ValueError, match="voxel method would need"):
        wild(mm, viewpoint=vp, method="voxel")
    with pytest.raises(ValueError, match=r"exact method found .*normal_radius.*in metres"):
        wild(mm, viewpoint=vp, method="exact")
    with pytest.raises(ValueError, match=r"exact method found .*in metres"):
        normals(mm, 0.02, viewpoint=vp)
    assert np.nanmin(wild(mm / 1000.0, viewpoint=[0, 0, 1.0], method="exact")) > 0.999  # in metres it works


def test_given_normals_are_normalised_and_zero_or_infinite_ones_refused():
    from pipelines.iron import normals, rsd, wild

    pts = plane()
    vp = [0.0, 0.0, 1.0]
    n = normals(pts, 0.02, viewpoint=vp)
    for method in ("exact", "voxel"):
        w = wild(pts, viewpoint=vp, method=method, point_normals=n * 1e10)
        assert np.nanmax(np.abs(w - 1.0)) < 1e-6, method  # not 1e20
        assert np.allclose(w, wild(pts, viewpoint=vp, method=method, point_normals=n), equal_nan=True)
    lo, hi = rsd(pts, point_normals=n * 1e-3)
    assert np.allclose(lo, 0.09) and np.allclose(hi, 0.11)
    nan_row = n.copy()
    nan_row[0] = np.nan  # an undefined normal (as `normals` returns them) stays allowed
    assert np.isnan(wild(pts, viewpoint=vp, point_normals=nan_row)[0])
    for bad, what in ((0.0, "zero-length"), (np.inf, "inf")):
        b = n.copy()
        b[5] = bad
        with pytest.raises(ValueError, match=f"point_normals .*1 {what}"):
            wild(pts, viewpoint=vp, point_normals=b)
        with pytest.raises(ValueError, match=f"point_normals .*1 {what}"):
            rsd(pts, point_normals=b)
    with pytest.raises(ValueError, match="point_normals must be real"):
        wild(pts, viewpoint=vp, point_normals=n + 0j)


def test_rsd_bounds_its_bins():
    from pipelines.iron import rsd

    with pytest.raises(ValueError, match=r"nr_subdiv=1000000 .*GiB"):
        rsd(plane(), nr_subdiv=10**6)
    with pytest.raises(ValueError, match="nr_subdiv must be an integer"):
        rsd(plane(), nr_subdiv=True)


@pytest.fixture(scope="module")
def board():
    pts, cols, _, _ = scene(step=0.008)
    return pts, cols


@pytest.mark.parametrize(("kw", "match"), [({"resolution": 1e-6}, r"resolution=1e-06 .*cells"),
                                           ({"resolution": 1e300}, "resolution must be > 0"),
                                           ({"resolution": "0.005"}, "resolution must be > 0"),
                                           ({"up": (0, 1)}, r"up must be a finite non-zero \(3,\)"),
                                           ({"up": (0, 0, 0)}, r"up must be a finite non-zero \(3,\)"),
                                           ({"up": (0, np.nan, 1)}, r"up must be a finite non-zero \(3,\)"),
                                           ({"viewpoint": (0, 1)}, r"viewpoint must be a finite \(3,\)")])  # fmt: skip
def test_plan_ironing_refuses_huge_grids_and_bad_directions(board, kw, match):
    from pipelines.iron import plan_ironing

    pts, cols = board
    with pytest.raises(ValueError, match=match):
        plan_ironing(pts, cols, **kw)


# --- unfolding -----------------------------------------------------------------------------


@pytest.mark.parametrize(("kw", "match"), [({"resolution": "0.005"}, "resolution must be > 0 .*got '0.005'"),
                                           ({"resolution": 1e300}, "resolution must be > 0 .*got 1e"),
                                           ({"resolution": True}, "resolution must be > 0"),
                                           ({"resolution": 1e-300}, "resolution must be > 0 m/px and at least 1e-06"),
                                           ({"stop_flat": "no"}, "stop_flat must be True, False or None .*got 'no'"),
                                           ({"equalize": 1}, "equalize must be True or False, got 1"),
                                           ({"layer_step": 1e302}, "layer_step must be > 0 m"),
                                           ({"layer_step": "4 mm"}, "layer_step must be > 0 m"),
                                           ({"step": 1e-9}, "step must be > 0 px"),
                                           ({"step": None}, "step must be > 0 px"),
                                           ({"method": ["thesis"]}, "method must be one of"),
                                           ({"rule": {"crease"}}, "rule must be one of")])  # fmt: skip
def test_plan_unfold_checks_the_type_and_range_of_its_settings(kw, match):
    from pipelines.unfold import plan_unfold

    with pytest.raises(ValueError, match=match):
        plan_unfold(folded_map(), **kw)


def test_plan_unfold_cloud_bounds_its_map_and_checks_up():
    from pipelines.unfold import plan_unfold_cloud

    pts = table_cloud()
    with pytest.raises(ValueError, match=r"resolution=1e-07 .*cells"):
        plan_unfold_cloud(pts, resolution=1e-7)
    with pytest.raises(ValueError, match=r"up must be a finite non-zero \(3,\)"):
        plan_unfold_cloud(pts, up=(0, 1))
