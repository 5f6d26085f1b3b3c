"""FoldNet's frozen blocks, their cached output, the feature scale, and the frame protocol."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
import torch

from datasets import strip_features
from datasets.splits import FRAME_TEST_FRAMES, frame_split, load_split, split_path
from models.foldnet import FoldNet, preprocess
from tests.conftest import compose_train

SMALL = ["data.num_workers=0", "data.batch_size=4", "model.net.input_size=64", "trainer.enable_progress_bar=false"]


def test_blocks_split_the_net_where_its_pools_are_and_the_feature_scale_travels_in_the_state_dict():
    torch.manual_seed(0)
    net = FoldNet(input_size=64).eval()
    assert [net.block_end(k) for k in range(6)] == [0, 5, 10, 17, 24, 31]
    assert net.block_shape(4) == (512, 4, 4) and FoldNet().block_shape(4) == (512, 14, 14)
    x = torch.randn(2, 3, 64, 64)
    with torch.no_grad():
        for k in range(6):
            torch.testing.assert_close(net.forward_from(net.features[: net.block_end(k)](x), k), net(x))
        base = net(x)
        net.feature_scale.fill_(0.5)
        scaled = net(x)
        net.feature_mean.fill_(0.25)
        assert not torch.allclose(scaled, base) and not torch.allclose(net(x), scaled)
        torch.testing.assert_close(net.pooled(x), (torch.flatten(net.conv_output(x), 1) - 0.25) * 0.5)
    state = net.state_dict()
    assert state["feature_scale"].shape == (512,) and float(state["feature_scale"][0]) == 0.5
    other = FoldNet(input_size=64)
    other.load_state_dict(state)
    assert torch.equal(other.feature_scale, net.feature_scale) and torch.equal(other.feature_mean, net.feature_mean)
    del state["feature_scale"], state["feature_mean"]  # a checkpoint from before the normalisation: trained without
    other.load_state_dict(state)
    assert torch.equal(other.feature_scale, torch.ones(512)) and torch.equal(other.feature_mean, torch.zeros(512))
    with pytest.raises(ValueError, match="block must be an integer in 0..5"):
        net.block_end(6)


@pytest.fixture(scope="module")
def cache(tiny_strip, tmp_path_factory):
    out = tmp_path_factory.mktemp("cache") / "b3.h5"
    strip_features.write_cache(tiny_strip, 3, out, pretrained=None, input_size=64, precision="fp32", batch=8, log=lambda _: None)
    return out


def test_the_cache_holds_the_frozen_blocks_output_row_for_row(tiny_strip, cache):
    torch.manual_seed(0)
    net = FoldNet(input_size=64).eval()
    with h5py.File(cache) as f, h5py.File(tiny_strip) as s:
        feats = f["features"]
        assert feats.shape == (s["rgb"].shape[0], 256, 8, 8) and feats.dtype == np.float16
        rows = [0, 37, len(feats) - 1]
        with torch.no_grad():
            want = net.features[:17](preprocess(torch.from_numpy(s["rgb"][rows]), 64, net.convention)).numpy()
        np.testing.assert_allclose(feats[rows].astype(np.float32), want, rtol=2e-3, atol=2e-3 * float(np.abs(want).max()))
        assert f.attrs["blocks"] == 3 and f.attrs["precision"] == "fp32"
        assert f.attrs["weights_sha256"] == strip_features.prefix_sha256(net, 3)
        assert json.loads(f.attrs["init_info"]) == {"source": "kaiming"} and f.attrs["source_rows"] == len(feats)


def test_a_killed_cache_run_continues_to_the_same_bytes_and_a_wrong_cache_is_refused(tiny_strip, cache, tmp_path, monkeypatch):
    out = tmp_path / "b3.h5"
    real = strip_features._compute
    calls = []

    def dies_after_one(*args, **kwargs):
        if calls:
            raise KeyboardInterrupt  # a kill between parts
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(strip_features, "PART_ROWS", 124)
    monkeypatch.setattr(strip_features, "_compute", dies_after_one)
    with pytest.raises(KeyboardInterrupt):
        strip_features.write_cache(tiny_strip, 3, out, pretrained=None, input_size=64, precision="fp32", batch=8, log=lambda _: None)
    assert not out.exists() and len(list((tmp_path / "b3.h5.parts").glob("part-*.h5"))) == 1
    monkeypatch.setattr(strip_features, "_compute", real)
    strip_features.write_cache(tiny_strip, 3, out, pretrained=None, input_size=64, precision="fp32", batch=8, log=lambda _: None)
    assert not (tmp_path / "b3.h5.parts").exists()
    with h5py.File(out) as a, h5py.File(cache) as b:
        assert np.array_equal(a["features"][:], b["features"][:])  # parts of 124 rows or 1,004: the same rows
    net = FoldNet(input_size=64)  # another Kaiming draw: other weights
    with pytest.raises(ValueError, match="weights_sha256"):
        strip_features.check_cache(cache, strip_features.expected_attrs(tiny_strip, net, 3, "fp32"))
    torch.manual_seed(0)
    net = FoldNet(input_size=64)
    with pytest.raises(ValueError, match="blocks=3, this run needs blocks=2"):
        strip_features.check_cache(cache, strip_features.expected_attrs(tiny_strip, net, 2, "fp32"))
    with pytest.raises(FileNotFoundError, match="python -m datasets.strip_features"):
        strip_features.check_cache(tmp_path / "none.h5", strip_features.expected_attrs(tiny_strip, net, 3, "fp32"))
    assert strip_features.main([str(tiny_strip), "--blocks", "7"]) == 2


def _train(tiny_strip, out, *extra):
    from train import train

    cfg = compose_train(["experiment=foldnet", f"data.path={tiny_strip}", f"output_dir={out}", "trainer.limit_val_batches=2", "test=false",
                         "data.frames_per_epoch=8", "trainer.max_steps=2", "model.net.pretrained=null", "model.frozen_blocks=3",
                         "model.channels_last=false", *SMALL, *extra])  # fmt: skip
    metrics = train(cfg)["metrics"]
    ckpt = torch.load(out / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)
    return metrics, ckpt


def test_frozen_blocks_train_from_the_cache_as_from_the_pixels(tiny_strip, cache, tmp_path):
    m_pix, pix = _train(tiny_strip, tmp_path / "pix")
    m_feat, feat = _train(tiny_strip, tmp_path / "feat", f"data.features={cache}")
    assert feat["laundrylab"]["features"]["blocks"] == 3 and "features" not in pix["laundrylab"]
    torch.manual_seed(0)
    init = FoldNet(input_size=64).state_dict()
    for k, v in pix["state_dict"].items():
        name = k.removeprefix("net.")
        if name.startswith("features.") and int(name.split(".")[1]) < 17:
            assert torch.equal(v, init[name]) and torch.equal(v, feat["state_dict"][k]), k  # frozen
        elif v.is_floating_point() and v.ndim:
            # fp16 cache vs fp32 pixels: Adam's first steps are about lr * sign(gradient), so a
            # gradient that rounding flips moves its weight up to 2 lr a step the other way; the
            # rest agree (a cache of other rows or other weights would move most weights apart)
            d = (feat["state_dict"][k] - v).abs()
            assert float(d.max()) <= 2 * 2 * 1e-4 * 1.02 and float((d > 1.5e-4).float().mean()) < 0.03, k
    assert not torch.equal(pix["state_dict"]["net.features.17.weight"], init["features.17.weight"])  # block 4 trains
    assert abs(m_feat["val/mean_error_m"] - m_pix["val/mean_error_m"]) < 1e-2 * m_pix["val/mean_error_m"]
    assert 0.0 <= m_pix["train/dead_relu"] <= 1.0
    _, deeper = _train(tiny_strip, tmp_path / "b4", f"data.features={cache}", "model.frozen_blocks=4", "trainer.max_steps=1")
    for k in ("features.17.weight", "features.21.bias"):  # block 4, frozen, runs on the block-3 cache
        assert torch.equal(deeper["state_dict"][f"net.{k}"], init[k]), k
    assert not torch.equal(deeper["state_dict"]["net.features.24.weight"], init["features.24.weight"])
    with pytest.raises(ValueError, match="needs model.frozen_blocks >= 3"):
        _train(tiny_strip, tmp_path / "bad", f"data.features={cache}", "model.frozen_blocks=2")


def test_feature_norm_sets_the_pool5_statistics_of_training_frames(tiny_strip, tmp_path):
    from datasets.strip_datamodule import StripDataModule

    torch.manual_seed(0)
    net = FoldNet(input_size=64).eval()
    dm = StripDataModule(str(tiny_strip), batch_size=4)
    with torch.no_grad():
        f = torch.cat([net.conv_output(preprocess(b["rgb"], 64, net.convention)) for b in dm.first_train_batches(64)])
    per = f.transpose(0, 1).reshape(512, -1)
    _, std = _train(tiny_strip, tmp_path / "std", "model.feature_norm=standardize", "trainer.max_steps=1")
    assert "standardized" in std["laundrylab"]["init"]
    sd = std["state_dict"]
    torch.testing.assert_close(sd["net.feature_mean"], per.mean(1), rtol=1e-4, atol=1e-6)
    live = per.std(1) > 1e-6 * float(f.std())
    torch.testing.assert_close(sd["net.feature_scale"][live], 1.0 / per.std(1)[live], rtol=1e-4, atol=0)
    assert torch.all(sd["net.feature_scale"][~live] == 1.0)
    _, sc = _train(tiny_strip, tmp_path / "scale", "model.feature_norm=scale", "trainer.max_steps=1")
    assert torch.all(sc["state_dict"]["net.feature_mean"] == 0)
    torch.testing.assert_close(sc["state_dict"]["net.feature_scale"], torch.full((512,), 1.0 / float(f.std())), rtol=1e-4, atol=0)


def test_the_frame_protocol_draws_the_thesis_s_5712_test_frames_at_random(tiny_strip):
    big = frame_split(29_116)
    assert len(big["test"]) == FRAME_TEST_FRAMES and len(big["val"]) == round(0.2 * (29_116 - FRAME_TEST_FRAMES))
    parts = load_split(tiny_strip, "frame")
    n = sum(len(v) for v in parts.values())
    assert len(parts["test"]) == round(0.2 * n) and split_path(tiny_strip, "frame").exists()
    assert len(np.unique(np.concatenate(list(parts.values())))) == n
    with h5py.File(tiny_strip) as f:
        traj = f["trajectory"][:]
    assert set(traj[parts["test"]]) & set(traj[parts["train"]])  # frames, not trajectories: strips on both sides
    assert np.array_equal(load_split(tiny_strip, "frame")["test"], parts["test"])
    assert not np.array_equal(np.sort(load_split(tiny_strip)["test"]), parts["test"])
    with pytest.raises(ValueError, match="protocol must be one of"):
        load_split(tiny_strip, "random")


def test_a_cached_run_with_feature_norm_resumes_to_the_same_weights(tiny_strip, cache, tmp_path):
    over = [f"data.features={cache}", "model.feature_norm=standardize", "trainer.max_steps=-1", "data.frames_per_epoch=8"]
    _, a = _train(tiny_strip, tmp_path / "a", *over, "trainer.max_epochs=2")
    _train(tiny_strip, tmp_path / "b", *over, "trainer.max_epochs=1")
    _, b = _train(tiny_strip, tmp_path / "b", *over, "trainer.max_epochs=2", "ckpt_path=last")
    assert a["global_step"] == b["global_step"] == 4
    for k, v in a["state_dict"].items():
        assert torch.equal(v, b["state_dict"][k]), k


def test_a_camera_frame_net_learns_camera_midlines_and_predicts_in_the_strip_frame(tiny_strip, tmp_path):
    from datasets.strip_datamodule import StripDataModule
    from evaluation.fold.trials import _predict
    from models.foldnet import to_camera_frame, to_strip_frame
    from pipelines.fold import StripStateEstimator

    _, ckpt = _train(tiny_strip, tmp_path / "cam", "model.net.output_frame=camera", "model.head_init=mean_shape", "model.frozen_blocks=0",
                     "trainer.max_steps=1")  # fmt: skip
    assert ckpt["hyper_parameters"]["output_frame"] == "camera"
    dm = StripDataModule(str(tiny_strip))
    cam_mean = dm.mean_train_midline("camera")
    assert np.abs(cam_mean - dm.mean_train_midline()).max() > 0.1  # another frame: the camera is ~0.5 m away
    assert np.abs(ckpt["state_dict"]["net.head.3.bias"].numpy().reshape(241, 3) - cam_mean).max() < 0.01
    with h5py.File(tiny_strip) as f:
        rgb, pose, mid = f["rgb"][:2], f["camera_pose"][:2].astype(np.float64), f["midline"][:2].astype(np.float64)
    np.testing.assert_allclose(to_strip_frame(to_camera_frame(mid, pose), pose), mid, atol=1e-6)  # float32 poses
    path = tmp_path / "cam" / "checkpoints" / "last.ckpt"
    est = StripStateEstimator.from_checkpoint(path)
    full = np.zeros((2, 224, 224, 3), np.uint8)
    full[:, :64, :64] = rgb  # the estimator takes 224 px frames; the net crops and scales
    with pytest.raises(ValueError, match="give camera_pose"):
        est.predict(full)
    with torch.no_grad():
        raw = est.net(est.preprocess(full)).numpy().astype(np.float64)
    np.testing.assert_allclose(est.predict(full, pose), to_strip_frame(raw, pose), atol=1e-5)
    # the evaluation maps each test frame's prediction with its own pose
    np.testing.assert_allclose(_predict(est, rgb, "fp32", pose), to_strip_frame(_predict_raw(est, rgb), pose), atol=1e-5)


def _predict_raw(est, rgb):
    with torch.no_grad():
        return est.net(preprocess(torch.from_numpy(rgb), est.net.input_size, est.net.convention)).numpy().astype(np.float64)


def test_several_blocks_from_one_pass_are_the_bytes_of_their_own_runs(tiny_strip, cache, tmp_path):
    data = tmp_path / "strip.h5"
    data.symlink_to(tiny_strip)
    kw = dict(pretrained=None, input_size=64, precision="fp32", batch=8, log=lambda _: None)
    b2 = strip_features.write_cache(tiny_strip, 2, tmp_path / "b2.h5", **kw)
    paths = strip_features.write_cache(data, (2, 3), **kw)
    assert [p.name for p in paths] == ["strip.h5.kaiming-block2-64px.features.h5", "strip.h5.kaiming-block3-64px.features.h5"]
    for got, want in zip(paths, (b2, cache)):
        with h5py.File(got) as a, h5py.File(want) as b:
            assert np.array_equal(a["features"][:], b["features"][:]) and a.attrs["blocks"] == b.attrs["blocks"]
    with pytest.raises(ValueError, match="each goes to its default name"):
        strip_features.write_cache(tiny_strip, (2, 3), tmp_path / "x.h5", **kw)
    with pytest.raises(ValueError, match="distinct"):
        strip_features.write_cache(tiny_strip, (3, 3), **kw)
