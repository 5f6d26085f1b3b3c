"""Separable CMA-ES (Ros and Hansen, PPSN 2008): CMA-ES with a diagonal covariance matrix,
O(n) time and memory per sample, the variant for thousands of parameters (the 723-input
folding policy has 14,501).

Minimises. The search's whole state is plain numbers and arrays (`state_dict` /
`load_state_dict`), so a stopped search resumes from a file read with ``weights_only=True``
and continues exactly as an uninterrupted one: generation g draws its samples from
``numpy.random.default_rng([seed, g])``. (The ``cma`` package has the same algorithm, option
``CMA_diagonal``; its state is saved by pickling the whole object, which a file must not need.)
Parameters are the defaults of Hansen's tutorial (arXiv:1604.00772, table 1) with the
separable variant's learning rates scaled by (n + 2) / 3.
"""

from __future__ import annotations

import math

import numpy as np


class SepCMAES:
    def __init__(self, mean, sigma: float, popsize: int | None = None, seed: int = 0):
        m = np.asarray(mean, float).reshape(-1)
        if m.size < 1 or not np.isfinite(m).all():
            raise ValueError(f"mean must be a finite non-empty vector, got shape {np.shape(mean)}")
        if not (isinstance(sigma, (int, float)) and math.isfinite(sigma) and sigma > 0):
            raise ValueError(f"sigma must be a positive number, got {sigma!r}")
        n = m.size
        lam = int(popsize) if popsize is not None else 4 + int(3 * math.log(n))
        if lam < 2:
            raise ValueError(f"popsize must be >= 2, got {popsize!r}")
        self.n, self.lam, self.mu, self.seed = n, lam, lam // 2, int(seed)
        w = math.log(self.mu + 0.5) - np.log(np.arange(1, self.mu + 1))
        self.weights = w / w.sum()
        self.mueff = 1.0 / float((self.weights**2).sum())
        me = self.mueff
        self.cc = (4 + me / n) / (n + 4 + 2 * me / n)
        self.cs = (me + 2) / (n + me + 5)
        c1 = 2 / ((n + 1.3) ** 2 + me)
        cmu = min(1 - c1, 2 * (me - 2 + 1 / me) / ((n + 2) ** 2 + me))
        self.c1 = min(1.0, c1 * (n + 2) / 3)
        self.cmu = min(1 - self.c1, cmu * (n + 2) / 3)
        self.damps = 1 + 2 * max(0.0, math.sqrt((me - 1) / (n + 1)) - 1) + self.cs
        self.chi_n = math.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n * n))
        self.mean, self.sigma = m, float(sigma)
        self.diag = np.ones(n)  # the covariance's diagonal
        self.ps, self.pc = np.zeros(n), np.zeros(n)
        self.generation = 0

    def ask(self) -> np.ndarray:
        """This generation's (popsize, n) candidates (the same for the same state)."""
        z = np.random.default_rng([self.seed, self.generation]).standard_normal((self.lam, self.n))
        self._z = z
        return self.mean + self.sigma * np.sqrt(self.diag) * z

    def tell(self, costs) -> None:
        """Update from the costs (popsize,) of the candidates of the last `ask` (lower is better)."""
        f = np.asarray(costs, float).reshape(-1)
        if f.shape != (self.lam,) or not np.isfinite(f).all():
            raise ValueError(f"costs must be {self.lam} finite numbers, got shape {f.shape}")
        z = self._z[np.argsort(f, kind="stable")[: self.mu]]
        y = np.sqrt(self.diag) * z
        zw, yw = self.weights @ z, self.weights @ y
        self.mean = self.mean + self.sigma * yw
        self.ps = (1 - self.cs) * self.ps + math.sqrt(self.cs * (2 - self.cs) * self.mueff) * zw
        norm_ps = float(np.linalg.norm(self.ps))
        hsig = norm_ps / math.sqrt(1 - (1 - self.cs) ** (2 * (self.generation + 1))) / self.chi_n < 1.4 + 2 / (self.n + 1)
        self.pc = (1 - self.cc) * self.pc + hsig * math.sqrt(self.cc * (2 - self.cc) * self.mueff) * yw
        dh = (1 - hsig) * self.cc * (2 - self.cc)
        self.diag = (1 - self.c1 - self.cmu + self.c1 * dh) * self.diag + self.c1 * self.pc**2 + self.cmu * (self.weights @ y**2)
        self.sigma *= math.exp(self.cs / self.damps * (norm_ps / self.chi_n - 1))
        self.generation += 1

    def state_dict(self) -> dict:
        return {"mean": self.mean.copy(), "sigma": self.sigma, "diag": self.diag.copy(), "ps": self.ps.copy(), "pc": self.pc.copy(),
                "generation": self.generation, "popsize": self.lam, "seed": self.seed}  # fmt: skip

    def load_state_dict(self, s: dict) -> None:
        if int(s["popsize"]) != self.lam or np.asarray(s["mean"]).size != self.n:
            raise ValueError(f"a search state of popsize {s['popsize']} and {np.asarray(s['mean']).size} parameters "
                             f"does not fit popsize {self.lam} and {self.n} parameters")  # fmt: skip
        for k in ("mean", "diag", "ps", "pc"):
            setattr(self, k, np.asarray(s[k], float).copy())
        self.sigma, self.generation, self.seed = float(s["sigma"]), int(s["generation"]), int(s["seed"])
