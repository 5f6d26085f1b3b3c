"""The folding policy's training: separable CMA-ES, the batched policy, and
`python train.py experiment=fold_policy` (a short search, its resume, its errors)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from models.fold_policy import FoldPolicy, batched_phi, num_params
from models.sep_cmaes import SepCMAES
from tests.conftest import compose_train


def test_sep_cmaes_minimises_an_ill_scaled_separable_function_and_resumes_from_its_state():
    scale = 10.0 ** np.linspace(0, 3, 20)
    f = lambda x: ((scale * (x - 1)) ** 2).sum(-1)  # noqa: E731
    es = SepCMAES(np.zeros(20), 1.0, seed=3)
    for _ in range(400):
        es.tell(f(es.ask()))
    assert f(es.mean) < 1e-6 < f(np.zeros(20))
    back = SepCMAES(np.zeros(20), 1.0, seed=0)
    back.load_state_dict(es.state_dict())
    assert np.array_equal(back.ask(), es.ask())  # the same next generation
    with pytest.raises(ValueError, match="finite"):
        es.tell(np.full(es.lam, np.nan))
    with pytest.raises(ValueError, match="does not fit"):
        SepCMAES(np.zeros(5), 1.0).load_state_dict(es.state_dict())
    with pytest.raises(ValueError, match="sigma"):
        SepCMAES(np.zeros(5), 0.0)


@pytest.mark.parametrize("dim", [3, 723])
def test_the_batched_policy_is_the_torch_policy(dim):
    rng = np.random.default_rng(0)
    thetas = rng.normal(0, 0.3, (4, num_params(dim)))
    states = rng.normal(0, 0.2, (4, 5, dim))
    phi = batched_phi(thetas, states)
    pol = FoldPolicy(dim)
    for p in range(4):
        pol.set_flat(torch.from_numpy(thetas[p]))
        ref = pol(torch.as_tensor(states[p], dtype=torch.float32)).detach().numpy()
        assert np.allclose(phi[p], ref, atol=1e-5)


def _cfg(out, *extra):
    return compose_train(["experiment=fold_policy", "state=petrik", f"output_dir={out}", "trainer.generations=2", "trainer.popsize=4",
                          "trainer.eval_every=1", "data.strips=2", "data.val_strips=2", "data.substeps=4", "data.env.max_steps=60",
                          *extra])  # fmt: skip


def test_a_short_search_writes_a_policy_and_resumes_to_the_same_bytes(tmp_path):
    from pipelines.fold import FoldingController
    from train import train

    full = train(_cfg(tmp_path / "full"))
    assert full["parameters"] == 101 and full["popsize"] == 4
    ctl = FoldingController.from_file(tmp_path / "full" / "policy.pt")
    assert ctl.state == "petrik" and abs(ctl.act(np.array([0.0, 0.4, 0.4], np.float32))) <= np.pi
    assert float(ctl.policy.input_scale) == pytest.approx(0.1)
    hist = [json.loads(line) for line in (tmp_path / "full" / "history.jsonl").read_text().splitlines()]
    assert [h["generation"] for h in hist] == [0, 1] and all("val_reward" in h for h in hist)
    train(_cfg(tmp_path / "cut", "trainer.generations=1"))
    train(_cfg(tmp_path / "cut", "ckpt_path=last"))  # resumed to 2 generations
    for name in ("search.pt", "history.jsonl"):
        a, b = (tmp_path / d / name for d in ("full", "cut"))
        if name.endswith(".pt"):
            sa, sb = (torch.load(p, weights_only=True) for p in (a, b))
            assert all(torch.equal(sa[k], sb[k]) if isinstance(sa[k], torch.Tensor) else sa[k] == sb[k] for k in sa)
        else:
            assert a.read_text() == b.read_text()
    pa, pb = (torch.load(tmp_path / d / "policy.pt", weights_only=True)["state_dict"] for d in ("full", "cut"))
    assert all(torch.equal(pa[k], pb[k]) for k in pa)


@pytest.mark.parametrize("override, match", [("state=rgb", "state must be one of"), ("trainer.generations=0", "trainer.generations"),
                                             ("data.stiffness_scale=[0.1,0.01]", "data.stiffness_scale"),
                                             ("state=foldnet", "data.foldnet_residuals"),
                                             ("ckpt_path=x.ckpt", "null or last")])  # fmt: skip
def test_bad_search_settings_fail_naming_the_key(override, match, tmp_path):
    from train import train

    with pytest.raises(ValueError, match=match):
        train(_cfg(tmp_path, override))


def test_the_foldnet_state_reads_a_residual_bank_and_refuses_a_bad_one(tmp_path):
    from models.fold_search import load_residuals
    from train import train

    bank = tmp_path / "res.npz"
    np.savez(bank, residuals=np.random.default_rng(0).normal(0, 0.01, (7, 241, 3)).astype(np.float16))
    out = train(_cfg(tmp_path / "fn", "state=foldnet", f"data.foldnet_residuals={bank}", "trainer.generations=1"))
    assert out["parameters"] == 14_501 and (tmp_path / "fn" / "policy.pt").is_file()
    np.savez(tmp_path / "bad.npz", residuals=np.zeros((3, 240, 3)))
    with pytest.raises(ValueError, match=r"\(R >= 1, 241, 3\)"):
        load_residuals(tmp_path / "bad.npz")
