"""The stochastic-synapse network (SPEC §2, eqs. 1-3) and the single-network API.

Shapes (SPEC §2 names): x in [0,1]^n, x~ = (x, 1), I = n + 1; V is I x H; y~ = (y, 1), K = H + 1;
W, Sigma (S) and the noise z are K x J. The kernels below are the only implementation of the
forward pass and the update; the batch engine loops them over trials, the learner node calls
them once per message.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataFileError, ParameterError
from .jit import kernel
from .rules import (HyperParameters, Rule, logistic, parse_rule, sigma_delta, sigma_next,
                    weight_delta, expected_reward_next)
from .seeding import generator, run_seeds

STATE_FORMAT = "ssrl_ros.network/1"


@kernel
def forward(x, V, W, S, z, lam, u, y, eps, o):
    """One stochastic pass. Hidden: u_h = (1/I) sum_i x~_i V_ih, y_h = f(u_h); output: the noise
    eps_kj = sigma_kj z_kj (eq. 1, mu = 0), net_j = (1/K) sum_k y~_k (w_kj + eps_kj) (eq. 2),
    o_j = f(net_j) (eq. 3). Fills u, y (= y~, length K), eps and o."""
    n_in = V.shape[0]
    n_hidden = V.shape[1]
    n_k = W.shape[0]
    n_out = W.shape[1]
    for h in range(n_hidden):
        u[h] = 0.0
    for i in range(n_in - 1):
        xi = x[i]
        if xi != 0.0:  # binary inputs are mostly 0; skipping them changes no bit of u
            for h in range(n_hidden):
                u[h] += xi * V[i, h]
    for h in range(n_hidden):
        u[h] += V[n_in - 1, h]  # bias input x~_I = 1
        y[h] = logistic(u[h] / n_in, lam)
    y[n_hidden] = 1.0  # bias input of the output layer
    for j in range(n_out):
        o[j] = 0.0
    for k in range(n_k):
        yk = y[k]
        for j in range(n_out):
            e = S[k, j] * z[k, j]
            eps[k, j] = e
            o[j] += yk * (W[k, j] + e)
    for j in range(n_out):
        o[j] = logistic(o[j] / n_k, lam)


@kernel
def update(x, V, W, S, z, eps, y, a, lam, eta_w, eta_sigma, eta_hidden, c_sigma, basis,
           sigma_input, weight_input, e, delta):
    """Apply one trial's learning with advantage a = r - r_hat; every delta is computed from the
    values before this update (the hidden error uses the old W).

    Output layer: w += eta_w delta_w (eqs. 4/5, 6); sigma by eqs. 7-11.
    Hidden layer (SPEC §2): e_j = a (1/K) sum_k y~_k eps_kj; delta_h = lambda y_h (1 - y_h)
    (1/K) sum_j w_hj e_j; V_ih += eta_h (1/I) x~_i delta_h."""
    n_in = V.shape[0]
    n_hidden = V.shape[1]
    n_k = W.shape[0]
    n_out = W.shape[1]
    for j in range(n_out):
        e[j] = 0.0
    for k in range(n_k):
        for j in range(n_out):
            e[j] += y[k] * eps[k, j]
    for j in range(n_out):
        e[j] = a * e[j] / n_k
    for h in range(n_hidden):
        s = 0.0
        for j in range(n_out):
            s += W[h, j] * e[j]
        delta[h] = lam * y[h] * (1.0 - y[h]) * s / n_k
    for i in range(n_in - 1):
        xi = x[i]
        if xi != 0.0:
            c = eta_hidden * xi / n_in
            for h in range(n_hidden):
                V[i, h] += c * delta[h]
    c = eta_hidden / n_in
    for h in range(n_hidden):
        V[n_in - 1, h] += c * delta[h]
    for k in range(n_k):
        yk = y[k]
        for j in range(n_out):
            d_w = weight_delta(a, yk, eps[k, j], weight_input)
            d_sigma = sigma_delta(S[k, j], z[k, j], yk, basis, sigma_input, c_sigma)
            W[k, j] += eta_w * d_w
            S[k, j] = sigma_next(S[k, j], eta_sigma, a, d_sigma)


@dataclass
class Parameters:
    """The learnable state of one network."""

    V: np.ndarray  # I x H
    W: np.ndarray  # K x J
    S: np.ndarray  # K x J, sigma >= 0

    def copy(self) -> "Parameters":
        return Parameters(self.V.copy(), self.W.copy(), self.S.copy())


def layer_sizes(n_inputs: int, n_outputs: int, hidden_units: int | None = None
                ) -> tuple[int, int, int, int]:
    """(I, H, K, J) for n inputs and J outputs; H defaults to n + 1 (the paper)."""
    if int(n_inputs) < 1 or int(n_outputs) < 1:
        raise ParameterError(f"a network needs >= 1 input and output (got {n_inputs}, "
                             f"{n_outputs})")
    hidden = int(n_inputs) + 1 if hidden_units is None or hidden_units == 0 else int(hidden_units)
    if hidden < 1:
        raise ParameterError(f"hidden_units must be >= 1 (or 0 for n + 1), got {hidden_units}")
    return int(n_inputs) + 1, hidden, hidden + 1, int(n_outputs)


def init_parameters(rng: np.random.Generator, n_inputs: int, n_outputs: int,
                    hidden_units: int | None = None) -> Parameters:
    """V, W ~ U[-2, 2], sigma ~ U[0, 1] (paper §III), drawn in that order."""
    n_in, n_hidden, n_k, n_out = layer_sizes(n_inputs, n_outputs, hidden_units)
    V = rng.uniform(-2.0, 2.0, size=(n_in, n_hidden))
    W = rng.uniform(-2.0, 2.0, size=(n_k, n_out))
    S = rng.uniform(0.0, 1.0, size=(n_k, n_out))
    return Parameters(V, W, S)


class Network:
    """One learner: `act` on an input, then `learn` from the reward of that action.

    >>> net = Network(n_inputs=6, n_outputs=6, rule="SSin", seed=0)
    >>> o = net.act(x)          # o in [0,1]^J; the sample stays pending
    >>> net.learn(reward)       # updates V, W, Sigma, r_hat from the pending sample

    The rule and hyper-parameters may be changed between trials; the state is kept.
    Seeded from run `run` of `seed` (SPEC §2): the same parameters and noise as that run in the
    batch engine.
    """

    def __init__(self, n_inputs: int, n_outputs: int, rule: str = "SSin",
                 hyper: HyperParameters | None = None, seed: int = 0, run: int = 0,
                 hidden_units: int | None = None, params: Parameters | None = None):
        n_in, self.hidden_units, n_k, self.n_outputs = layer_sizes(n_inputs, n_outputs,
                                                                   hidden_units)
        self.n_inputs = n_in - 1
        seeds = run_seeds(seed, run)
        self.params = params or init_parameters(generator(seeds.init), self.n_inputs,
                                                self.n_outputs, self.hidden_units)
        self.noise = generator(seeds.noise)
        self._rule = parse_rule(rule)
        self.hyper = hyper or HyperParameters()
        self.r_hat = 0.0
        self.trials = 0
        self._u = np.empty(self.hidden_units)
        self._e = np.empty(self.n_outputs)
        self._delta = np.empty(self.hidden_units)
        # the pending sample: input, noise and the activations they produced
        self._x = np.empty(self.n_inputs)
        self._z = np.empty((n_k, self.n_outputs))
        self._y = np.empty(n_k)
        self._eps = np.empty((n_k, self.n_outputs))
        self._o = np.empty(self.n_outputs)
        self.pending = False

    # -- rule -------------------------------------------------------------------------------
    @property
    def rule(self) -> str:
        return self._rule.name

    @rule.setter
    def rule(self, name: str) -> None:
        self._rule = parse_rule(name)

    @property
    def rule_spec(self) -> Rule:
        return self._rule

    # -- the trial --------------------------------------------------------------------------
    def act(self, x: np.ndarray) -> np.ndarray:
        """Sample an action for input x (length n, values in [0, 1]). Replaces any pending
        sample that was never rewarded."""
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (self.n_inputs,):
            raise ValueError(f"expected {self.n_inputs} inputs, got shape {x.shape}")
        if not np.all((x >= 0.0) & (x <= 1.0)):  # also rejects NaN
            raise ValueError("inputs must lie in [0, 1] (SPEC §2)")
        self._x[:] = x
        self._z[:] = self.noise.standard_normal(self._z.shape)
        p = self.params
        forward(self._x, p.V, p.W, p.S, self._z, self.hyper.lam, self._u, self._y, self._eps,
                self._o)
        self.pending = True
        return self._o.copy()

    def learn(self, reward: float) -> float:
        """Update from the reward of the pending action; returns the advantage r - r_hat."""
        if not self.pending:
            raise RuntimeError("learn() without a pending action (call act() first)")
        r = float(reward)
        if not 0.0 <= r <= 1.0:  # eq. 12's range; also rejects NaN and infinities
            raise ValueError(f"reward must lie in [0, 1], got {reward!r}")
        hp, rule, p = self.hyper, self._rule, self.params
        a = r - self.r_hat
        update(self._x, p.V, p.W, p.S, self._z, self._eps, self._y, a, hp.lam, hp.eta_w,
               hp.eta_sigma, hp.eta_hidden, hp.c_sigma, rule.basis, rule.sigma_input,
               rule.weight_input, self._e, self._delta)
        self.r_hat = expected_reward_next(self.r_hat, r, hp.discount)
        self.trials += 1
        self.pending = False
        return a

    @property
    def pending_output(self) -> np.ndarray | None:
        return self._o.copy() if self.pending else None

    # -- checkpoints ------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The complete state: parameters, r_hat, trial count, RNG, rule, hyper-parameters and
        the pending sample (if any)."""
        meta = {
            "format": STATE_FORMAT,
            "n_inputs": self.n_inputs,
            "n_outputs": self.n_outputs,
            "hidden_units": self.hidden_units,
            "rule": self.rule,
            "hyper": self.hyper.as_dict(),
            "r_hat": self.r_hat,
            "trials": self.trials,
            "pending": self.pending,
            "rng": self.noise.bit_generator.state,
        }
        arrays = {"V": self.params.V, "W": self.params.W, "S": self.params.S}
        if self.pending:
            arrays.update(x=self._x, z=self._z, y=self._y, eps=self._eps, o=self._o)
        return {"meta": meta, "arrays": {k: v.copy() for k, v in arrays.items()}}

    @classmethod
    def from_state(cls, state: dict) -> "Network":
        meta, arrays = state["meta"], state["arrays"]
        if meta.get("format") != STATE_FORMAT:
            raise DataFileError(f"not an ssrl_ros network state (format {meta.get('format')!r})")
        params = Parameters(*(np.array(arrays[k], dtype=np.float64) for k in ("V", "W", "S")))
        net = cls(meta["n_inputs"], meta["n_outputs"], rule=meta["rule"],
                  hyper=HyperParameters(**meta["hyper"]), hidden_units=meta["hidden_units"],
                  params=params)
        if params.V.shape != (net.n_inputs + 1, net.hidden_units) or params.W.shape != (
                net.hidden_units + 1, net.n_outputs) or params.S.shape != params.W.shape:
            raise DataFileError("network state: parameter shapes do not match its sizes")
        net.noise.bit_generator.state = meta["rng"]
        net.r_hat = float(meta["r_hat"])
        net.trials = int(meta["trials"])
        if meta.get("pending"):
            for name in ("x", "z", "y", "eps", "o"):
                getattr(net, "_" + name)[...] = arrays[name]
            net.pending = True
        return net

    def save(self, path: str | Path) -> None:
        """Write the state to an .npz file atomically (write to a temporary, then rename)."""
        path = Path(path)
        state = self.state_dict()
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "wb") as f:
            np.savez(f, meta=np.array(json.dumps(state["meta"])), **state["arrays"])
        tmp.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> "Network":
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                arrays = {k: data[k] for k in data.files if k != "meta"}
        except FileNotFoundError:
            raise DataFileError(f"{path}: no such checkpoint") from None
        except (OSError, ValueError, KeyError) as exc:
            raise DataFileError(f"{path}: not a readable network checkpoint ({exc})") from None
        try:
            return cls.from_state({"meta": meta, "arrays": arrays})
        except (KeyError, TypeError) as exc:
            raise DataFileError(f"{path}: incomplete network checkpoint ({exc!r})") from None
