"""The folding controller's policy and its robot-facing wrapper: sizes, output range, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from models.fold_policy import STATE_DIMS, FoldPolicy
from pipelines.fold import FoldingController


def test_policy_sizes_and_output_range():
    torch.manual_seed(0)
    assert sum(p.numel() for p in FoldPolicy(723).parameters()) == 14_501
    assert sum(p.numel() for p in FoldPolicy(3).parameters()) == 101
    pol = FoldPolicy(3)
    theta = pol.get_flat()
    pol.set_flat(theta * 100)  # saturated: still inside (-pi, pi)
    phi = pol(torch.randn(64, 3) * 10)
    assert phi.shape == (64,) and (phi.abs() <= math.pi).all() and (phi < 0).any() and (phi > 0).any()
    with pytest.raises(ValueError, match="101 finite"):
        pol.set_flat(theta[:-1])
    with pytest.raises(ValueError, match="finite"):
        pol.set_flat(torch.full_like(theta, float("nan")))
    with pytest.raises(ValueError, match="positive integers"):
        FoldPolicy(0)


@pytest.mark.parametrize("state", sorted(STATE_DIMS))
def test_controller_round_trips_through_a_file_and_refuses_bad_states(state, tmp_path):
    torch.manual_seed(1)
    ctl = FoldingController(FoldPolicy(STATE_DIMS[state]), state)
    path = tmp_path / f"{state}.pt"
    ctl.save(path, note="test")
    back = FoldingController.from_file(path)
    x = np.random.default_rng(0).normal(0, 0.1, (3,) if state == "petrik" else (241, 3))
    assert back.state == state and back.act(x) == pytest.approx(ctl.act(x)) and abs(back.act(x)) < math.pi
    if state != "petrik":
        assert back.act(x.reshape(-1)) == pytest.approx(back.act(x))
        assert back.act(torch.as_tensor(x, dtype=torch.float32)) == pytest.approx(back.act(x), abs=1e-6)
    for bad, match in ((np.zeros((4,)), "shape"), (np.zeros((2, 241, 3)), "shape"), ([0.0, 0.0, 0.0], "numpy array"),
                       (np.array(["a", "b", "c"]), "numeric")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            back.act(bad)
    nan = x.copy()
    nan.flat[1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        back.act(nan)


def test_controller_refuses_files_that_are_not_sound_policies(tmp_path):
    with pytest.raises(FileNotFoundError):
        FoldingController.from_file(tmp_path / "missing.pt")
    p = tmp_path / "wrong.pt"
    torch.save({"state_dict": FoldPolicy(3).state_dict(), "hyper_parameters": {"state": "ground_truth"}}, p)
    with pytest.raises(ValueError, match="do not fit"):
        FoldingController.from_file(p)
    torch.save({"state_dict": FoldPolicy(3).state_dict(), "hyper_parameters": {"state": "telepathy"}}, p)
    with pytest.raises(ValueError, match="one of"):
        FoldingController.from_file(p)
    sd = FoldPolicy(3).state_dict()
    sd["out.bias"][0] = float("inf")
    torch.save({"state_dict": sd, "hyper_parameters": {"state": "petrik"}}, p)
    with pytest.raises(ValueError, match="non-finite"):
        FoldingController.from_file(p)


def _first_touch(x_touch: float, beyond: float = 0.0, c: float = 0.2, H: float = 0.05, n: int = 241):
    """A midline at its first self-contact: the lower layer on z = 0 from x = 0 to the crease
    at x = c, up to z = H, then the upper layer straight down to (x_touch, 3 mm), then (when
    ``beyond`` > 0) on past it towards -x for ``beyond`` m, rising; resampled to n points."""
    pts = [(0, 0), (c, 0), (c, H), (x_touch, 0.003)]
    if beyond > 0:
        pts.append((x_touch - beyond, 0.003 + beyond * 0.5))
    p = np.array(pts, float)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0], np.cumsum(seg)])
    t = np.linspace(0, s[-1], n)
    x, z = np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])
    return np.c_[x, np.zeros(n), z]


def test_self_contact_and_misalignment_on_hand_made_first_contacts():
    from pipelines.fold import layer_misalignment, self_contact

    flat = np.c_[np.linspace(0, 0.4, 241), np.zeros(241), np.zeros(241)]
    assert self_contact(flat, gap=0.006, min_arc=0.04) is None
    assert self_contact(_first_touch(0.03)[:200], gap=0.006, min_arc=0.04) is None  # still in the air
    for m, want in ((_first_touch(0.03), 0.03), (_first_touch(0.0), 0.0), (_first_touch(0.0, beyond=0.02), -0.0224)):
        c = self_contact(m, gap=0.006, min_arc=0.04)
        assert c is not None and c[0] < c[1]
        assert layer_misalignment(m, c) == pytest.approx(want, abs=0.003)
    with pytest.raises(ValueError, match="finite"):
        self_contact(np.full((10, 3), np.nan), 0.006, 0.04)


def test_petrik_state_reads_grasp_point_and_table_lift_off():
    from pipelines.fold import petrik_state

    s = np.linspace(0, 0.4, 241)
    m = np.c_[s, np.zeros(241), np.where(s > 0.3, (s - 0.3) * 0.5, 0.0)]
    z, x, contact = petrik_state(m)
    assert z == pytest.approx(0.05) and x == pytest.approx(0.4) and contact == pytest.approx(0.3 + 0.008, abs=0.003)
    buckled = m.copy()  # a buckle near the fixed end does not move the contact point
    buckled[5:15, 2] = 0.01
    assert petrik_state(buckled)[2] == pytest.approx(contact)
    with pytest.raises(ValueError, match=r"\(241, 3\)"):
        petrik_state(m[:10])
