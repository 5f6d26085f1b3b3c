"""Training of the neural folding controller (thesis 6.3) by separable CMA-ES on the chain of
balls, with domain randomisation of the strip (eq. 6.3):

    python train.py experiment=fold_policy state=petrik|ground_truth|foldnet [trainer.generations=N]
    python train.py experiment=fold_policy state=petrik ckpt_path=last      # resume

Why this optimiser: the reward (eq. 6.4) comes from a simulated episode that ends on a
contact event, so it has no useful gradient in the policy's parameters; the policy is small
(101 parameters with the 3-number state, 14,501 with a midline) and evaluating a whole
population of policies on the same strips is one batched chain simulation. Separable
CMA-ES (`models.sep_cmaes`) is the evolution strategy for that size: its cost per
generation is linear in the parameter count, and it needs no value function or
hand-tuned step size.

Each generation: the candidates (the population) each fold the same ``world.strips`` strips
(common random numbers: strip s of generation g is drawn by the strip scene's randomisation,
`synth.scenes.strip.sample_trajectory`, from ``default_rng([seed, g, s])``, and its chain's
stiffness and damping scales log-uniformly from the ``world`` ranges); a candidate's cost is
minus its mean reward (eq. 6.4: alpha mean |f_x| + |d|, or the no-contact penalty). Every
``trainer.eval_every`` generations the search's mean is scored on ``world.val_strips`` fixed
validation strips (from ``default_rng([seed, 2**20, s])``); the best so far is the policy file.
Training strips are drawn from list seeds, which never coincide with the integer seeds of the
evaluation's held-out strips (`evaluation.fold_control.config.EVAL_SEED_OFFSET`).

State variants (`models.fold_policy.STATE_DIMS`): ``petrik`` and ``ground_truth`` from the
chain's midline; ``foldnet``: the chain's midline plus a FoldNet residual (estimate minus
truth) drawn per chain and step from ``world.foldnet_residuals``, a bank measured on the strip
set's validation frames (`python -m models.fold_search residuals ...`): the chain has no
appearance to render, so FoldNet's error is replayed instead of re-estimated (ours). With
that state the first phase ends where the noisy midline shows the contact (at the balls'
points, the rule of `synth.replay.chain.first_contacts`), as the evaluation's FoldNet-state
controller ends it on FoldNet's estimate; then the chain is folded straight to the target and
settles, and d is read at its true first contact. With the other two states the chain's true
first contact ends the phase: their state is the simulated one.

Where the search starts (``trainer.init``): all-zero parameters, or (ours, the experiment's
default) the policy fitted to imitate a baseline path on 64 other chains (`imitation_start`).

Outputs in ``output_dir``: ``policy.pt`` (a `pipelines.fold.FoldingController` file: the best
validated policy, with its training record), ``search.pt`` (the search state after the last
whole generation, plain tensors: ``ckpt_path=last`` resumes from it, and a resumed run ends
with the same bytes as an uninterrupted one), ``history.jsonl`` (one line per generation),
``tensorboard/``, ``metrics.json``.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.fold_policy import INPUT_SCALES, STATE_DIMS, batched_phi, num_params
from models.sep_cmaes import SepCMAES
from synth.config import StripConfig
from synth.replay.fold import FoldEnvConfig

log = logging.getLogger("fold_search")
POLICY_SEARCH = "models.fold_search.PolicySearch"


@dataclass
class ChainWorldConfig:
    """``data/fold_chain``: the training world. ``stiffness_scale`` and ``damping_scale``:
    log-uniform ranges of `synth.replay.chain.chain_properties`' scales (a strip's joint
    stiffness = scale x its mass-spring bending stiffness, damping = scale x stiffness;
    `evaluation.diagnostics.fold_chain` found no single pair that matches the strip scene,
    so the range spans the pairs it probed)."""

    strips: int = 16  # strips per generation, each folded by every candidate
    redraw: bool = True  # new strips every generation; false: generation 0's strips throughout (less noise, fewer strips seen)
    val_strips: int = 64
    stiffness_scale: list[float] = field(default_factory=lambda: [0.0005, 0.05])
    damping_scale: list[float] = field(default_factory=lambda: [0.001, 1.0])
    balls: int = 25
    substeps: int = 20
    foldnet_residuals: str | None = None  # the FoldNet residual bank (.npz) for state=foldnet
    env: FoldEnvConfig = field(default_factory=FoldEnvConfig)
    strip: StripConfig = field(default_factory=StripConfig)


@dataclass
class PolicySearchConfig:
    """``trainer/cmaes``: separable CMA-ES."""

    _target_: str = POLICY_SEARCH
    generations: int = 150
    popsize: int | None = None  # None: 4 + 3 ln(parameters)
    sigma0: float = 1.0  # initial step size
    eval_every: int = 5
    # where the search starts: zeros (all-zero parameters: phi = 0; the thesis gives no start), or
    # ours: the policy fitted to imitate the triangular or circular baseline path on 64 chains
    init: str = "zeros"


@dataclass
class FoldPolicyModelConfig:
    """``model/fold_policy``: `models.fold_policy.FoldPolicy`."""

    _target_: str = "models.fold_policy.FoldPolicy"
    hidden: int = 20
    input_scale: float | None = None  # m; None: models.fold_policy.INPUT_SCALES[state]


def check(cfg) -> None:
    """Ranges of the policy search's keys; ValueError naming the key."""
    from omegaconf import OmegaConf

    if cfg.state not in STATE_DIMS:
        raise ValueError(f"state must be one of {sorted(STATE_DIMS)}, got {cfg.state!r}")
    if cfg.ckpt_path not in (None, "last"):
        raise ValueError(f"ckpt_path for a policy search is null or last, got {cfg.ckpt_path!r}")
    t, w = cfg.trainer, cfg.data
    for key, v in (("trainer.generations", t.generations), ("trainer.eval_every", t.eval_every), ("data.strips", w.strips),
                   ("data.val_strips", w.val_strips), ("model.hidden", cfg.model.hidden), ("data.balls", w.balls - 2),
                   ("data.substeps", w.substeps)):  # fmt: skip
        if not isinstance(v, int) or v < 1:
            raise ValueError(f"{key} must be a positive integer{' (balls >= 3)' if key == 'data.balls' else ''}, got {v!r}")
    if t.init not in ("zeros", "triangular", "circular"):
        raise ValueError(f"trainer.init must be zeros, triangular or circular, got {t.init!r}")
    if t.popsize is not None and t.popsize < 2:
        raise ValueError(f"trainer.popsize must be >= 2 or null, got {t.popsize}")
    if cfg.model.get("input_scale") is not None and not cfg.model.input_scale > 0:
        raise ValueError(f"model.input_scale must be > 0 (m) or null, got {cfg.model.input_scale}")
    if not t.sigma0 > 0:
        raise ValueError(f"trainer.sigma0 must be > 0, got {t.sigma0}")
    for key in ("stiffness_scale", "damping_scale"):
        r = list(w[key])
        if len(r) != 2 or not 0 < r[0] <= r[1]:
            raise ValueError(f"data.{key} must be [low, high] with 0 < low <= high, got {r}")
    if cfg.state == "foldnet" and not (w.foldnet_residuals and Path(w.foldnet_residuals).is_file()):
        raise ValueError(f"state=foldnet needs data.foldnet_residuals, a residual bank file; got {w.foldnet_residuals!r}")
    FoldEnvConfig(**OmegaConf.to_container(w.env, resolve=True)).check()


def input_scale(cfg) -> float:
    s = cfg.model.get("input_scale")
    return float(INPUT_SCALES[cfg.state] if s is None else s)


def load_residuals(path: str | Path) -> np.ndarray:
    """The FoldNet residual bank (R, 241, 3) float32, m; ValueError for a file that is not one."""
    try:
        with np.load(path, allow_pickle=False) as f:
            r = np.asarray(f["residuals"], np.float32)
    except (OSError, KeyError, ValueError) as e:
        raise ValueError(f"{path}: not a FoldNet residual bank (an .npz with residuals (R, 241, 3)): {e}") from None
    if r.ndim != 3 or r.shape[1:] != (241, 3) or len(r) < 1 or not np.isfinite(r).all():
        raise ValueError(f"{path}: residuals must be finite (R >= 1, 241, 3), got {r.shape}")
    return r


class Problem:
    """Scores parameter vectors on a set of strips in the chain world."""

    def __init__(self, cfg, rngs: list[np.random.Generator], residuals: np.ndarray | None):
        from synth.replay.chain import ChainProperties
        from synth.scenes.strip import plain, sample_trajectory

        self.state, self.hidden, w = cfg.state, int(cfg.model.hidden), cfg.data
        self.input_scale = input_scale(cfg)
        strip = plain(w.strip)
        lo_k, hi_k = (math.log(v) for v in w.stiffness_scale)
        lo_d, hi_d = (math.log(v) for v in w.damping_scale)
        rows = []
        for s, rng in enumerate(rngs):
            p = sample_trajectory(strip, s, rng).params
            ks, ds = math.exp(rng.uniform(lo_k, hi_k)), math.exp(rng.uniform(lo_d, hi_d))
            rows.append((p["strip_length"], p["strip_mass"], ks * p["strip_bending"], ds * ks * p["strip_bending"]))
        # length m, mass kg, stiffness N m / rad, damping N m s / rad (`synth.replay.chain.chain_properties` with per-strip scales)
        self.chains = ChainProperties(*np.array(rows).T)
        self.env = FoldEnvConfig(**dict(w.env))
        self.chain_kw = {"balls": int(w.balls), "substeps": int(w.substeps)}
        self.noise = None
        if residuals is not None:  # FoldNet's error, one residual per chain and control step
            self.noise = (residuals, rngs[0].integers(0, len(residuals), (len(rngs), self.env.max_steps)))

    def fold(self, chains, policy) -> dict:
        """`fold_batch` of ``chains`` under ``policy`` with this problem's environment settings."""
        from synth.replay.chain import fold_batch

        e = self.env
        return fold_batch(chains, policy, e.step_m, e.max_steps, e.contact_gap_m, e.contact_min_arc_ratio, e.alpha, e.no_contact_reward,
                          target_height=e.target_height_m, settle_steps=e.settle_steps, **self.chain_kw)  # fmt: skip

    def rewards(self, thetas: np.ndarray) -> dict:
        """Fold every strip with every candidate (P, n): the `fold_batch` outcomes as (P, S)."""
        from dataclasses import astuple

        from pipelines.fold import petrik_states
        from synth.replay.chain import ChainProperties, first_contacts

        P, S = len(thetas), len(self.chains.length)
        chains = ChainProperties(*(np.tile(v, P) for v in astuple(self.chains)))
        step = {"k": 0}
        e = self.env

        def policy(ch):
            mid = ch.midline()  # (P * S, 241, 3)
            done = None
            if self.noise is not None:  # what FoldNet would show; its contact ends the phase, as in the evaluation
                bank, idx = self.noise
                mid = mid + np.tile(bank[idx[:, min(step["k"], idx.shape[1] - 1)]], (P, 1, 1))
                stride = (mid.shape[1] - 1) // (ch.n - 1)  # the midline's points at the balls
                done = first_contacts(mid[:, ::stride][..., [0, 2]], ch.seg, e.contact_gap_m, e.contact_min_arc_ratio)[0]
            step["k"] += 1
            x = petrik_states(mid) if self.state == "petrik" else mid.reshape(P * S, -1)
            phi = batched_phi(thetas, x.reshape(P, S, -1).astype(float), self.hidden, self.input_scale).reshape(-1)
            return phi if done is None else (phi, done)

        return {k: np.asarray(v).reshape(P, S) for k, v in self.fold(chains, policy).items()}

    def baselines(self) -> dict:
        """The triangular and circular paths on these chains: mean reward, contact rate and mean |d|."""
        from synth.replay.chain import path_policy

        e, S = self.env, len(self.chains.length)
        return {kind: summary(self.fold(self.chains, path_policy([kind] * S, e.step_m, e.target_height_m)))
                for kind in ("triangular", "circular")}


def summary(out: dict) -> dict:
    """Mean reward, contact rate and mean |d| (m, over the contacts; None without) of `fold_batch` outcomes."""
    d = np.abs(np.asarray(out["misalignment_m"]))
    return {"reward": float(np.mean(out["reward"])), "contact_rate": float(np.mean(out["contact"])),
            "misalignment_mean_abs_m": float(np.nanmean(d)) if np.isfinite(d).any() else None}  # fmt: skip


def imitation_start(cfg, kind: str, chains: int = 64, iterations: int = 1500) -> np.ndarray:
    """Parameters (ours) of a policy fitted to imitate the ``kind`` baseline path: the path
    folds ``chains`` chains (drawn from ``default_rng([seed, 2**21, s])``), each step's state
    and the path's phi are recorded, and the policy is fitted by Adam to minimise the mean
    1 - cos(phi - phi_path). Deterministic for the seed."""
    import torch

    from models.fold_policy import FoldPolicy
    from pipelines.fold import petrik_states
    from synth.replay.chain import path_policy

    pb = Problem(cfg, [np.random.default_rng([int(cfg.seed), 1 << 21, s]) for s in range(chains)], None)
    e = pb.env
    path = path_policy([kind] * chains, e.step_m, e.target_height_m)
    seen: list[tuple[np.ndarray, np.ndarray]] = []
    last = {"grip": None}

    def record(ch):
        phi, done = path(ch)
        moving = ~done if last["grip"] is None else ~done & (np.abs(ch.grip - last["grip"]).sum(1) > 0)
        last["grip"] = ch.grip
        mid = ch.midline()
        x = petrik_states(mid) if pb.state == "petrik" else mid.reshape(len(mid), -1)
        seen.append((x[moving], phi[moving]))
        return phi, done

    pb.fold(pb.chains, record)
    x = torch.as_tensor(np.concatenate([a for a, _ in seen]), dtype=torch.float32)
    y = torch.as_tensor(np.concatenate([b for _, b in seen]), dtype=torch.float32)
    torch.manual_seed(int(cfg.seed))
    policy = FoldPolicy(x.shape[1], pb.hidden, pb.input_scale)
    opt = torch.optim.Adam(policy.parameters(), lr=1e-2)
    for _ in range(iterations):
        opt.zero_grad()
        loss = (1 - torch.cos(policy(x) - y)).mean()
        loss.backward()
        opt.step()
    log.info("imitating the %s path: %d states, final loss %.5f (1 - cos of the angle error)", kind, len(x), loss.item())
    return policy.get_flat().double().numpy()


def _save_atomic(obj, path: Path) -> None:
    import torch

    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def _search_file(es: SepCMAES, best: dict) -> dict:
    import torch

    s = es.state_dict()
    arrays = {k: torch.from_numpy(np.asarray(s[k], np.float64)) for k in ("mean", "diag", "ps", "pc")}
    return {**arrays, "sigma": s["sigma"], "generation": s["generation"], "popsize": s["popsize"], "seed": s["seed"],
            "best_val_reward": best["reward"], "best_generation": best["generation"],
            "best_theta": torch.from_numpy(np.asarray(best["theta"], np.float64))}  # fmt: skip


def train_policy(cfg, revision: str = "unknown") -> dict:
    """Run (or resume with ``ckpt_path=last``) the search of ``cfg`` (composed
    `configs/train.yaml` with ``experiment=fold_policy``); ``revision``: the code's, recorded in
    the policy file and metrics.json. Returns the metrics written."""
    import torch
    from omegaconf import OmegaConf
    from torch.utils.tensorboard import SummaryWriter

    from models.fold_policy import FoldPolicy
    from pipelines.fold import FoldingController

    check(cfg)
    out = Path(cfg.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    state, t, w = cfg.state, cfg.trainer, cfg.data
    n = num_params(STATE_DIMS[state], int(cfg.model.hidden))
    resume = cfg.ckpt_path == "last" and (out / "search.pt").exists()
    start = imitation_start(cfg, t.init) if t.init != "zeros" and not resume else np.zeros(n)
    es = SepCMAES(start, float(t.sigma0), t.popsize, int(cfg.seed))
    best = {"reward": -math.inf, "generation": -1, "theta": start.copy()}
    search, history = out / "search.pt", out / "history.jsonl"
    if resume:
        s = torch.load(search, map_location="cpu", weights_only=True)
        es.load_state_dict({k: (v.numpy() if isinstance(v, torch.Tensor) else v) for k, v in s.items()})
        best = {"reward": float(s["best_val_reward"]), "generation": int(s["best_generation"]), "theta": s["best_theta"].numpy()}
        log.info("resuming the search at generation %d (best validation reward %.4f)", es.generation, best["reward"])
        lines = history.read_text().splitlines()[: es.generation] if history.exists() else []
        history.write_text("".join(line + "\n" for line in lines))  # drop lines of a generation the stop cut short
    elif history.exists():
        history.unlink()
    residuals = load_residuals(w.foldnet_residuals) if state == "foldnet" else None
    val = Problem(cfg, [np.random.default_rng([int(cfg.seed), 1 << 20, s]) for s in range(int(w.val_strips))], residuals)
    writer = SummaryWriter(str(out / "tensorboard"))
    paths_val = val.baselines()
    log.info("the paths on the validation chains: %s", ", ".join(f"{k} reward {v['reward']:.4f}, contact {100 * v['contact_rate']:.0f}%"
                                                               for k, v in paths_val.items()))  # fmt: skip
    start_val = summary(val.rewards(es.mean[None]))
    log.info("the start (%s) on the validation chains: reward %.4f, contact %.0f%%", t.init, start_val["reward"],
             100 * start_val["contact_rate"])  # fmt: skip
    log.info("sep-CMA-ES: %d parameters (%s state), population %d, %d strips per generation, generations %d..%d",
             n, state, es.lam, w.strips, es.generation, t.generations)  # fmt: skip
    t0, g0, train = time.perf_counter(), es.generation, None
    while es.generation < t.generations:
        g = es.generation
        if w.redraw or train is None:
            train = Problem(cfg, [np.random.default_rng([int(cfg.seed), g if w.redraw else 0, s]) for s in range(int(w.strips))], residuals)
        thetas = es.ask()
        r = train.rewards(thetas)
        fitness = r["reward"].mean(1)
        es.tell(-fitness)
        row = {"generation": g, "reward_best": float(fitness.max()), "reward_mean": float(fitness.mean()),
               "contact_rate": float(r["contact"].mean()), "sigma": es.sigma}  # fmt: skip
        if (g + 1) % t.eval_every == 0 or g + 1 == t.generations:
            row.update({f"val_{k}": v for k, v in summary(val.rewards(es.mean[None])).items()})
            if row["val_reward"] > best["reward"]:
                best = {"reward": row["val_reward"], "generation": g, "theta": es.mean.copy()}
                policy = FoldPolicy(STATE_DIMS[state], int(cfg.model.hidden), input_scale(cfg))
                policy.set_flat(torch.from_numpy(best["theta"]))
                FoldingController(policy, state).save(out / "policy.pt.tmp", generation=g, val_reward=best["reward"],
                                                      run_name=str(cfg.run_name), seed=int(cfg.seed), revision=revision)  # fmt: skip
                os.replace(out / "policy.pt.tmp", out / "policy.pt")
        for k, v in row.items():
            if k != "generation" and v is not None:
                writer.add_scalar(f"search/{k}", v, g)
        _save_atomic(_search_file(es, best), search)
        with history.open("a") as f:
            f.write(json.dumps(row, sort_keys=True) + "\n")
        done = es.generation - g0
        per = (time.perf_counter() - t0) / done
        log.info("generation %d/%d: reward best %.4f mean %.4f, contact %.0f%%, sigma %.3f%s | %.1f s/generation, ETA %s",
                 es.generation, t.generations, row["reward_best"], row["reward_mean"], 100 * row["contact_rate"], es.sigma,
                 f", validation {row['val_reward']:.4f}" if "val_reward" in row else "", per,
                 time.strftime("%H:%M:%S", time.gmtime(per * (t.generations - es.generation))))  # fmt: skip
    writer.close()
    result = {"run_name": cfg.run_name, "revision": revision, "policy": str(out / "policy.pt"), "state": state, "parameters": n,
              "popsize": es.lam,
              "generations": int(t.generations), "best_generation": best["generation"], "best_val_reward": best["reward"],
              "paths_on_validation_chains": paths_val, "start_on_validation_chains": start_val,
              "config": OmegaConf.to_container(cfg, resolve=True)}  # fmt: skip
    (out / "metrics.json").write_text(json.dumps(result, indent=1, sort_keys=True, default=str))
    return result


def residual_bank(foldnet: str, data_file: str, out: str, frames: int = 1000, seed: int = 0) -> Path:
    """FoldNet's residuals (estimate minus true midline, m) on ``frames`` random validation
    frames of a strip set, saved as float16 in an .npz (``residuals``, and the frames used)."""
    from datasets.strip import StripDataset
    from pipelines.fold import StripStateEstimator

    est = StripStateEstimator.from_checkpoint(foldnet)
    ds = StripDataset(data_file, split="val")
    pick = np.sort(np.random.default_rng(seed).choice(len(ds), min(frames, len(ds)), replace=False))
    res = []
    for i0 in range(0, len(pick), 32):
        items = [ds[int(i)] for i in pick[i0 : i0 + 32]]
        pred = est.predict(np.stack([it["rgb"].numpy() for it in items]))
        res.append(pred - np.stack([it["midline"].numpy() for it in items]))
    r = np.concatenate(res).astype(np.float16)
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez_compressed(tmp, residuals=r, frames=pick)
    os.replace(tmp, path)
    log.info("%d residuals, mean point error %.1f mm, in %s", len(r), 1e3 * np.linalg.norm(r.astype(float), axis=-1).mean(), path)
    return path


def main(argv: list[str] | None = None) -> None:
    import argparse

    ap = argparse.ArgumentParser(description="python -m models.fold_search residuals: FoldNet's residual bank for state=foldnet")
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("residuals")
    r.add_argument("--foldnet", required=True, help="a FoldNet checkpoint")
    r.add_argument("--data", default="data/strip.h5")
    r.add_argument("--out", default="reports/fold_control/foldnet_residuals.npz")
    r.add_argument("--frames", type=int, default=1000)
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    residual_bank(a.foldnet, a.data, a.out, a.frames)


if __name__ == "__main__":
    main()
