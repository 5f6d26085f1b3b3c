import numpy as np
import pytest
import torch

from models.hangnet import HangNet, count_parameters, preprocess


@pytest.mark.parametrize("head, count", [("classification", 2_099_705), ("regression", 2_100_707)])
def test_parameter_counts_are_the_thesis_ones(head, count):
    assert count_parameters(HangNet(head)) == count


def test_output_shapes_and_elu_switch():
    x = torch.randn(3, 1, 180, 240)
    assert HangNet("classification")(x).shape == (3,)
    assert HangNet("regression")(x).shape == (3, 3)
    assert HangNet("trajectory")(x).shape == (3, 51, 3)
    torch.manual_seed(0)
    elu = HangNet("regression", output_activation="elu")
    with torch.no_grad():
        elu.out.bias.fill_(-5.0)
    assert (elu(x) >= -1.0).all()  # the thesis's ELU output cannot go below -1 m
    with pytest.raises(ValueError, match="head"):
        HangNet("segmentation")


def test_preprocess_clips_scales_and_resizes():
    depth = torch.full((2, 240, 320), 100.0)
    depth[:, :120] = 1.0
    x = preprocess(depth)
    assert x.shape == (2, 1, 180, 240)
    assert x.min() >= -1 and x.max() <= 1
    assert torch.allclose(x[:, 0, :80], torch.zeros(1)) and torch.allclose(x[:, 0, 100:], torch.ones(1))
    assert np.isclose(preprocess(torch.zeros(1, 240, 320)).mean().item(), -1.0)
