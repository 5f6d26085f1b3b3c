"""The neural folding controller's policy (thesis 6.3, eq. 6.1; Petrik and Kyrki, IROS 2019).

A plain `nn.Module`: the strip state (B, D) -> one hidden layer of 20 tanh units -> the
gripper's motion angle phi (B,) = pi tanh(.), radians in (-pi, pi), in the strip's x-z plane
measured from the horizontal pointing towards the fixed end (-x) towards up (+z): 0 moves
the gripper towards the fixed end, pi/2 straight up, -pi/2 down, +-pi away from the fixed
end (`pipelines.fold.motion_direction`). Three states (`STATE_DIMS`):

- ``petrik``: the original 3 numbers, metres, strip frame: the grasp point's height and
  horizontal position and the contact point's horizontal position (where the strip leaves
  the table: `pipelines.fold.petrik_state`);
- ``ground_truth``: the true 241-point midline, flattened (723,), metres, strip frame;
- ``foldnet``: FoldNet's estimate of that midline from the camera frame (723,).

The policy is trained by a black-box optimiser over its flat parameter vector
(`get_flat` / `set_flat`); with 723 inputs it has 14,501 parameters, with 3 it has 101.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

#: the policy's input size per state variant
STATE_DIMS = {"petrik": 3, "ground_truth": 723, "foldnet": 723}
#: m: the state is divided by this before the hidden layer (ours), so that policies with
#: parameters of order one depend on it: 10 cm for the 3 numbers; for the midline
#: 10 cm x sqrt(241), as its 723 inputs add up in each hidden unit
INPUT_SCALES = {"petrik": 0.1, "ground_truth": 0.1 * math.sqrt(241), "foldnet": 0.1 * math.sqrt(241)}
HIDDEN = 20


class FoldPolicy(nn.Module):
    """``input_scale`` (m): the state is divided by it first (a buffer: it travels with the
    weights; `INPUT_SCALES` has the training's)."""

    def __init__(self, state_dim: int, hidden: int = HIDDEN, input_scale: float = 1.0):
        super().__init__()
        if not isinstance(state_dim, int) or state_dim < 1 or not isinstance(hidden, int) or hidden < 1:
            raise ValueError(f"state_dim and hidden must be positive integers, got {state_dim!r} and {hidden!r}")
        if not (math.isfinite(input_scale) and input_scale > 0):
            raise ValueError(f"input_scale must be a positive number of metres, got {input_scale!r}")
        self.state_dim, self.hidden_units = state_dim, hidden
        self.register_buffer("input_scale", torch.tensor(float(input_scale)))
        self.hidden = nn.Linear(state_dim, hidden)
        self.out = nn.Linear(hidden, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, state_dim) -> phi (B,), radians in (-pi, pi)."""
        return math.pi * torch.tanh(self.out(torch.tanh(self.hidden(x / self.input_scale)))).squeeze(-1)

    def get_flat(self) -> torch.Tensor:
        return nn.utils.parameters_to_vector(self.parameters()).detach().clone()

    def set_flat(self, theta) -> None:
        theta = torch.as_tensor(theta, dtype=torch.float32).reshape(-1)
        n = sum(p.numel() for p in self.parameters())
        if theta.numel() != n or not torch.isfinite(theta).all():
            raise ValueError(f"expected {n} finite policy parameters, got {theta.numel()} (finite: {bool(torch.isfinite(theta).all())})")
        nn.utils.vector_to_parameters(theta, self.parameters())


def batched_phi(thetas: np.ndarray, states: np.ndarray, hidden: int = HIDDEN, input_scale: float = 1.0) -> np.ndarray:
    """`FoldPolicy` for P parameter vectors at once, in numpy (the search's inner loop):
    ``thetas`` (P, n) in `FoldPolicy.get_flat`'s order (hidden.weight, hidden.bias, out.weight,
    out.bias), ``states`` (P, S, D) m -> phi (P, S) radians."""
    states = states / input_scale
    P, S, D = states.shape
    w1 = thetas[:, : hidden * D].reshape(P, hidden, D)
    b1 = thetas[:, hidden * D : hidden * D + hidden]
    w2 = thetas[:, hidden * D + hidden : hidden * D + 2 * hidden]
    b2 = thetas[:, -1]
    h = np.tanh(np.einsum("phd,psd->psh", w1, states) + b1[:, None, :])
    return math.pi * np.tanh(np.einsum("psh,ph->ps", h, w2) + b2[:, None])


def num_params(state_dim: int, hidden: int = HIDDEN) -> int:
    return hidden * state_dim + 2 * hidden + 1
