import json
import os

import numpy as np
import onnxruntime as ort
import pytest
import torch

from models.hangnet import INPUT_SHAPE, HangNet
from pipelines.hang import HangPredictor, choose_release


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    """Plain checkpoints of each head (random weights, fixed seed)."""
    root = tmp_path_factory.mktemp("ckpt")
    paths = {}
    camera = {"intrinsics": [288.6, 288.6, 160.0, 120.0, 320.0, 240.0], "world_from_camera": np.eye(4).tolist()}
    for head in ("classification", "regression", "trajectory"):
        torch.manual_seed(0)
        net = HangNet(head)
        (root / head / "checkpoints").mkdir(parents=True)
        paths[head] = root / head / "checkpoints" / "best.ckpt"  # as train.py lays a run out
        extra = {"laundrylab": {"camera": camera}} if head == "classification" else {}  # the others: trained before cards had it
        torch.save({"state_dict": {f"net.{k}": v for k, v in net.state_dict().items()},
                    "hyper_parameters": {"head": head, "output_activation": "linear", "target_step": 50}, **extra},
                   paths[head])  # fmt: skip
    (root / "classification" / "metrics.json").write_text(json.dumps({"metrics": {"test/f1_hanged": 0.61, "val/loss": 0.5}}))
    return paths


def test_predictor_outputs_and_input_checks(checkpoints):
    p = HangPredictor.from_checkpoint(checkpoints["classification"])
    depth = np.full((240, 320), 100.0, np.float32)
    depth[60:200, 100:220] = 1.2
    prob = p.predict(depth)
    assert np.ndim(prob) == 0 and 0 <= prob <= 1
    assert p.predict(np.stack([depth, depth])).shape == (2,)
    assert p.preprocess(depth).shape == (1, *INPUT_SHAPE)
    assert HangPredictor.from_checkpoint(checkpoints["trajectory"]).predict(depth).shape == (51, 3)
    assert HangPredictor.from_checkpoint(checkpoints["regression"]).predict(depth[None]).shape == (1, 3)
    with pytest.raises(ValueError, match=r"\(240, 320\).*got \(180, 240\)"):
        p.predict(np.zeros((180, 240), np.float32))
    with pytest.raises(ValueError, match="dtype"):
        p.predict(np.zeros((240, 320), np.uint16))
    bad = depth.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        p.predict(bad)
    with pytest.raises(FileNotFoundError):
        HangPredictor.from_checkpoint("nope.ckpt")


def test_choose_release_picks_the_lowest_p_fall(checkpoints):
    p = HangPredictor.from_checkpoint(checkpoints["classification"])
    candidates = np.array([[0, y, 1.5] for y in (-0.2, 0.0, 0.2)])

    def render(c):
        d = np.full((240, 320), 100.0, np.float32)
        d[50:150, 100 + int(c[1] * 300) : 180 + int(c[1] * 300)] = 1.0 + c[1]
        return d

    choice = choose_release(p, render, candidates)
    assert choice.scores.shape == (3,) and choice.best == int(np.argmin(choice.scores))
    with pytest.raises(ValueError, match=r"\(K, 3\)"):
        choose_release(p, render, np.zeros((3, 2)))


@pytest.mark.parametrize("head", ["classification", "trajectory"])
def test_export_parity_onnx_torch_export_pytorch_and_the_model_card(checkpoints, tmp_path, head):
    import hashlib

    from export import export

    out = export(checkpoints[head], tmp_path / "exp")
    card = json.loads((out / "model.json").read_text())
    assert card["input"]["shape"] == ["B", 1, 180, 240] and card["preprocessing"]["clip_m"] == [0.0, 2.0]
    assert card["head"] == head and "git" in card["generator"]
    assert "far clip" in card["preprocessing"]["invalid_pixels"] and "x = min(max(depth, 0), 2) * 1 - 1" in card["preprocessing"]["formula"]
    for name, digest in card["files_sha256"].items():
        assert hashlib.sha256((out / name).read_bytes()).hexdigest() == digest
    assert set(card["files_sha256"]) == {"model.onnx", "model.pt2"} and not (out / "model.ts").exists()
    if head == "classification":
        assert card["decision"]["threshold"] == 0.5
        assert card["camera"]["intrinsics_px"]["fx"] == 288.6 and card["camera"]["world_from_camera"] == np.eye(4).tolist()
        assert card["test_metrics"] == {"test/f1_hanged": 0.61}  # from the run's metrics.json beside the checkpoint
    else:
        assert "world frame" in card["output"]["frame"]
        assert "not recorded" in card["camera"] and "not found" in card["test_metrics"]
    net = HangPredictor.from_checkpoint(checkpoints[head]).net
    sess = ort.InferenceSession(str(out / "model.onnx"))
    pt2 = torch.export.load(str(out / "model.pt2")).module()
    for batch in (1, 5):
        x = torch.randn(batch, *INPUT_SHAPE)
        ref = net(x).detach().numpy()
        assert np.abs(sess.run(None, {"input": x.numpy()})[0] - ref).max() <= 1e-4
        assert np.abs(pt2(x).detach().numpy() - ref).max() <= 1e-4


class _Payload:
    def __reduce__(self):
        import os

        return (os.system, ("touch /tmp/laundrylab-hangnet-payload-ran",))


def test_a_pickle_payload_in_a_hangnet_checkpoint_does_not_run(tmp_path):
    import pathlib

    from export import export
    from pipelines.hang import HangPredictor

    marker = pathlib.Path("/tmp/laundrylab-hangnet-payload-ran")
    marker.unlink(missing_ok=True)
    evil = tmp_path / "evil.ckpt"
    torch.save({"state_dict": {}, "hyper_parameters": {"head": _Payload()}}, evil)
    with pytest.raises(ValueError, match="weights_only=True"):
        HangPredictor.from_checkpoint(evil)
    with pytest.raises(ValueError, match="weights_only=True"):
        export(evil, tmp_path / "out")
    assert not marker.exists() and not (tmp_path / "out").exists()


def test_non_finite_weights_are_refused_at_load_and_by_export(checkpoints, tmp_path):
    from export import export

    ckpt = torch.load(checkpoints["classification"], weights_only=True)
    name = next(k for k, v in ckpt["state_dict"].items() if v.is_floating_point() and v.numel() > 10)
    ckpt["state_dict"][name].view(-1)[:3] = torch.tensor([float("nan"), float("inf"), 1e-3])
    bad = tmp_path / "corrupt.ckpt"
    torch.save(ckpt, bad)
    with pytest.raises(ValueError, match=r"2 non-finite weights in 1 tensors \(first '"):
        HangPredictor.from_checkpoint(bad)
    with pytest.raises(ValueError, match="non-finite weights"):
        export(bad, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_choose_release_refuses_non_finite_scores():
    class Broken:
        head = "classification"

        def predict(self, depth):
            return np.array([np.nan, np.nan, np.nan])

    with pytest.raises(ValueError, match="non-finite P\\(fall\\)"):
        choose_release(Broken(), lambda c: np.ones((240, 320), np.float32), np.zeros((3, 3)))


def test_depth_no_return_pixels_are_refused_or_mapped_to_the_far_clip_on_request(checkpoints):
    from models.hangnet import CLIP_M

    depth = np.full((240, 320), 100.0, np.float32)
    depth[60:200, 100:220] = 1.2
    strict = HangPredictor.from_checkpoint(checkpoints["classification"])
    lenient = HangPredictor.from_checkpoint(checkpoints["classification"], no_return="far")
    for value, what in ((0.0, "1 0 pixels"), (np.inf, "1 \\+inf pixels"), (np.nan, "1 NaN pixels")):
        d = depth.copy()
        d[0, 0] = value
        with pytest.raises(ValueError, match=f"no-return values \\({what}\\)"):
            strict.predict(d)
        assert lenient.predict(d) == pytest.approx(strict.predict(depth))  # the corner pixel was background
        far = depth.copy()
        far[0, 0] = CLIP_M
        assert np.allclose(lenient.preprocess(d).numpy(), strict.preprocess(far).numpy())
    for value in (-0.5, -np.inf):
        d = depth.copy()
        d[5, 5] = value
        for p in (strict, lenient):
            with pytest.raises(ValueError, match="negative pixels"):
                p.predict(d)
    with pytest.raises(ValueError, match="no_return must be one of"):
        HangPredictor.from_checkpoint(checkpoints["classification"], no_return="zero")


def test_export_formats_writes_only_the_named_files_and_refuses_unknown_ones(checkpoints, tmp_path):
    from export import export

    out = export(checkpoints["classification"], tmp_path / "onnx_only", formats=["onnx"])
    card = json.loads((out / "model.json").read_text())
    assert sorted(p.name for p in out.iterdir()) == ["model.json", "model.onnx"] and set(card["files_sha256"]) == {"model.onnx"}
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o777 & ~umask  # an ordinary folder, not the staging dir's 0700
    for bad in ([], ["ts"], ["onnx", "onnx"]):
        with pytest.raises(ValueError, match=r"formats must be .*\['onnx', 'pt2'\]"):
            export(checkpoints["classification"], tmp_path / "bad", formats=bad)
    assert not (tmp_path / "bad").exists()
