"""FoldNet: its size, the VGG-16 transfer from a file on disk, and its preprocessing."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torchvision

from models.foldnet import IMAGENET_MEAN, IMAGENET_STD, FoldNet, count_parameters, preprocess


def test_foldnet_has_the_thesis_size_and_output_layout():
    torch.manual_seed(0)
    net = FoldNet()
    assert count_parameters(net) == 41_146_899
    assert "kaiming" in net.init
    with torch.no_grad():
        y = net(torch.zeros(1, 3, 224, 224))
    assert y.shape == (1, 241, 3) and torch.isfinite(y).all()
    # our reduced-resolution option keeps the conv stack and shrinks the first dense layer
    assert count_parameters(FoldNet(input_size=112)) == 41_146_899 - 512 * (49 - 9) * 1024
    with pytest.raises(ValueError, match="input_size"):
        FoldNet(input_size=16)


def test_conv_stack_loads_a_torchvision_vgg16_state_dict_from_disk(tmp_path):
    torch.manual_seed(1)
    vgg = torchvision.models.vgg16(weights=None)
    path = tmp_path / "vgg16.pth"
    torch.save(vgg.state_dict(), path)
    net = FoldNet(pretrained=path)
    assert str(path) in net.init and "ImageNet VGG-16" in net.init
    for k, v in vgg.features.state_dict().items():
        assert torch.equal(net.features.state_dict()[k], v)
    x = torch.randn(1, 3, 64, 64)
    with torch.no_grad():
        assert torch.allclose(net.features(x), vgg.features(x))  # same layout, same function


def test_batch_norm_option_has_the_vgg16_bn_layout_and_loads_its_state_dict(tmp_path):
    torch.manual_seed(2)
    vgg = torchvision.models.vgg16_bn(weights=None).eval()
    path = tmp_path / "vgg16_bn.pth"
    torch.save(vgg.state_dict(), path)
    net = FoldNet(pretrained=path, batch_norm=True).eval()
    assert count_parameters(net) == 41_146_899 + 2 * sum(c for c in (64, 64, 128, 128, 256, 256, 256) + (512,) * 6)
    x = torch.randn(1, 3, 64, 64)
    with torch.no_grad():
        assert torch.allclose(net.features(x), vgg.features(x), atol=1e-6)
    with pytest.raises(ValueError, match="not a VGG-16 state_dict"):
        FoldNet(pretrained=path)  # the plain stack cannot take vgg16_bn's tensors


def test_start_at_shape_makes_the_untrained_net_predict_that_shape():
    torch.manual_seed(3)
    net = FoldNet(input_size=64).eval()
    shape = np.stack([np.linspace(0, 0.4, 241), np.zeros(241), np.zeros(241)], 1)
    x, target = torch.randn(2, 3, 64, 64), torch.as_tensor(shape, dtype=torch.float32)
    with torch.no_grad():
        before = (net(x) - target).norm(dim=-1).mean()
        net.start_at_shape(shape)
        after = (net(x) - target).norm(dim=-1).mean()
    assert after < 0.02 * before
    with pytest.raises(ValueError, match=r"\(241, 3\)"):
        net.start_at_shape(np.zeros((240, 3)))
    with pytest.raises(ValueError, match="finite"):
        net.start_at_shape(np.full((241, 3), np.nan))


def test_pretrained_weights_are_never_downloaded_and_bad_files_are_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothing is downloaded"):
        FoldNet(pretrained=tmp_path / "missing.pth")
    resnet = tmp_path / "resnet.pth"
    torch.save(torchvision.models.resnet18(weights=None).state_dict(), resnet)
    with pytest.raises(ValueError, match="not a VGG-16 state_dict"):
        FoldNet(pretrained=resnet)
    small = tmp_path / "vgg11.pth"
    torch.save(torchvision.models.vgg11(weights=None).state_dict(), small)
    with pytest.raises(ValueError, match="VGG-16"):
        FoldNet(pretrained=small)
    junk = tmp_path / "junk.pth"
    junk.write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="could not load"):
        FoldNet(pretrained=junk)


class _Payload:
    def __reduce__(self):
        import os

        return (os.system, ("touch /tmp/laundrylab-foldnet-payload-ran",))


def test_a_pickle_payload_in_the_weights_file_does_not_run(tmp_path):
    import pathlib

    marker = pathlib.Path("/tmp/laundrylab-foldnet-payload-ran")
    marker.unlink(missing_ok=True)
    evil = tmp_path / "evil.pth"
    torch.save({"features.0.weight": _Payload()}, evil)
    with pytest.raises(ValueError, match="could not load"):
        FoldNet(pretrained=evil)
    assert not marker.exists()


def test_preprocess_crops_square_scales_and_normalises():
    rgb = np.zeros((1, 240, 320, 3), np.uint8)
    rgb[:, :, :40] = 255  # a band outside the centred 240 x 240 crop
    rgb[:, :, 40:280] = (124, 116, 104)  # ~ the ImageNet mean
    x = preprocess(torch.from_numpy(rgb))
    assert x.shape == (1, 3, 224, 224) and x.dtype == torch.float32
    expected = (np.array([124, 116, 104]) / 255 - np.array(IMAGENET_MEAN)) / np.array(IMAGENET_STD)
    assert np.allclose(x[0, :, 112, 112].numpy(), expected, atol=1e-5) and np.abs(expected).max() < 0.01
    same = preprocess(torch.from_numpy(np.full((2, 224, 224, 3), 255, np.uint8)))
    assert torch.allclose(same[:, 0], torch.full((2, 224, 224), (1 - IMAGENET_MEAN[0]) / IMAGENET_STD[0]))
    for bad in (torch.zeros(1, 224, 224, 3), torch.zeros(1, 224, 224, 4, dtype=torch.uint8), torch.zeros(224, 224, 3, dtype=torch.uint8)):
        with pytest.raises(ValueError, match="uint8 RGB"):
            preprocess(bad)


def _checkpoint(tmp_path, input_size: int = 64):
    torch.manual_seed(2)
    net = FoldNet(input_size=input_size)
    path = tmp_path / "foldnet.ckpt"
    torch.save({"state_dict": {f"net.{k}": v for k, v in net.state_dict().items()},
                "hyper_parameters": {"input_size": input_size, "init": net.init}}, path)  # fmt: skip
    return net, path


def test_strip_state_estimator_predicts_the_midline_and_refuses_bad_input(tmp_path):
    from pipelines.fold import StripStateEstimator

    net, path = _checkpoint(tmp_path)
    est = StripStateEstimator.from_checkpoint(path)
    rgb = np.random.default_rng(0).integers(0, 256, (2, 224, 224, 3), dtype=np.uint8)
    out = est.predict(rgb)
    assert out.shape == (2, 241, 3) and out.dtype == np.float32
    with torch.no_grad():
        ref = net.eval()(preprocess(torch.from_numpy(rgb), 64)).numpy()
    assert np.allclose(out, ref, atol=1e-5)
    assert est.predict(rgb[0]).shape == (241, 3) and est.preprocess(rgb).shape == (2, 3, 64, 64)
    for bad, match in ((rgb.astype(np.float32), "uint8"), (rgb[..., :2], "shape"), (rgb[:, :100], "shape"),
                       (rgb[:0], "shape"), (rgb.tolist(), "numpy array")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            est.predict(bad)


def test_strip_state_estimator_refuses_files_that_are_not_sound_foldnet_checkpoints(tmp_path):
    from pipelines.fold import StripStateEstimator

    with pytest.raises(FileNotFoundError):
        StripStateEstimator.from_checkpoint(tmp_path / "none.ckpt")
    _, path = _checkpoint(tmp_path)
    ckpt = torch.load(path, weights_only=True)
    ckpt["state_dict"]["net.head.3.bias"][0] = float("nan")
    torch.save(ckpt, tmp_path / "nan.ckpt")
    with pytest.raises(ValueError, match="non-finite"):
        StripStateEstimator.from_checkpoint(tmp_path / "nan.ckpt")
    torch.save({"state_dict": {"net.conv1.weight": torch.zeros(1)}, "hyper_parameters": {"head": "classification"}}, tmp_path / "h.ckpt")
    with pytest.raises(ValueError, match="not a FoldNet checkpoint"):
        StripStateEstimator.from_checkpoint(tmp_path / "h.ckpt")
    torch.save({"state_dict": _Payload()}, tmp_path / "evil.ckpt")
    with pytest.raises(ValueError, match="weights_only"):
        StripStateEstimator.from_checkpoint(tmp_path / "evil.ckpt")
    assert not __import__("pathlib").Path("/tmp/laundrylab-foldnet-payload-ran").exists()


def test_export_recognises_foldnet_and_onnx_runtime_matches_pytorch(tmp_path):
    import json

    import onnxruntime as ort

    from export import export
    from pipelines.fold import StripStateEstimator

    _, path = _checkpoint(tmp_path)
    out = export(path, tmp_path / "exported")
    card = json.loads((out / "model.json").read_text())
    assert card["model"] == "FoldNet" and card["input"]["shape"] == ["B", 3, 64, 64] and card["output"]["units"] == "m"
    assert card["preprocessing"]["mean"] == list(IMAGENET_MEAN) and "kaiming" in card["initialisation"]
    assert card["preprocessing"]["convention"] == "torchvision" and card["preprocessing"]["channel_order"] == "RGB"
    assert card["preprocessing"]["std"] == list(IMAGENET_STD) and card["initialisation_source"] == {"source": "unknown"}
    est = StripStateEstimator.from_checkpoint(path)
    rgb = np.random.default_rng(3).integers(0, 256, (3, 224, 224, 3), dtype=np.uint8)
    x = est.preprocess(rgb).numpy()
    (onnx_out,) = ort.InferenceSession(str(out / "model.onnx")).run(["midline"], {"input": x})
    assert onnx_out.shape == (3, 241, 3) and np.abs(onnx_out - est.predict(rgb)).max() < 1e-4
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []  # no half-written folder left
