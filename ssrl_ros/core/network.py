"""The stochastic-synapse network (SPEC §2, eqs. 1-3) and the single-network API.

Shapes (SPEC §2 names): x in [0,1]^n, x~ = (x, 1), I = n + 1; V is I x H; y~ = (y, 1), K = H + 1;
W, Sigma (S) and the noise z are K x J. The kernels below are the implementation of the
forward pass and the update (for more than one lane their synapse loops run as the vector code
of `simd.py`, the same operations); the batch engine loops them over trials, the learner node
calls them once per message.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataFileError, ParameterError
from .jit import kernel, kernel_after
from .rules import (HyperParameters, Rule, logistic, parse_rule, sigma_delta, sigma_next,
                    weight_delta, expected_reward_next)
from .seeding import generator, run_seeds
from .simd import backprop_simd, forward_synapses_simd, update_synapses_simd

STATE_FORMAT = "ssrl_ros.network/1"


def _compile_lane_kernels(n_lanes: int):
    """`forward` and `update` for exactly `n_lanes` networks ("lanes") that share the input x and
    the noise z. The lane count is a compile-time constant; with 1 lane the code is the plain
    single-network kernel. With more (and numba), the loops over the K x J synapses run as
    B-wide vector code (`simd.py`, the same operations as the scalar loops they replace, which
    stay here as the reference), and the loops over (h, b) and (j, b) as one index, which
    LLVM vectorises.

    The last axis of every state array is the lane b: V (I, H, B), W and S (K, J, B), scratch
    u (H, B), y (K, B, = y~), eps (K, J, B), o (J, B), e (J, B), delta (H, B), all
    C-contiguous with exactly B lanes (unchecked, as every index here). Each lane does
    exactly what a single network would, the same operations in the same order, so lane b of
    the batch engine equals the learner node's network bit for bit.

    Their names carry the lane count and a digest of the callees' sources (rules.py, simd.py):
    numba's disk cache checks only this file, and would otherwise load kernels built on old
    rules."""

    vector_lanes = n_lanes > 1 and update_synapses_simd is not None

    def forward(x, V, W, S, z, lam, u, y, eps, o):
        """One stochastic pass. Hidden: u_h = (1/I) sum_i x~_i V_ih, y_h = f(u_h); output: the
        noise eps_kj = sigma_kj z_kj (eq. 1, mu = 0), net_j = (1/K) sum_k y~_k (w_kj + eps_kj)
        (eq. 2), o_j = f(net_j) (eq. 3)."""
        n_in, n_hidden = V.shape[0], V.shape[1]
        n_k, n_out = W.shape[0], W.shape[1]
        # (h, b) run as one contiguous index m: long loops the compiler vectorises
        n_hb = n_hidden * n_lanes
        V_rows = V.reshape(n_in, n_hb)
        u_flat = u.reshape(n_hb)
        y_flat = y.reshape(n_k * n_lanes)
        for m in range(n_hb):
            u_flat[m] = 0.0
        for i in range(n_in - 1):
            xi = x[i]
            if xi != 0.0:  # binary inputs are mostly 0; skipping them changes no bit of u
                for m in range(n_hb):
                    u_flat[m] += xi * V_rows[i, m]
        for m in range(n_hb):
            u_flat[m] += V_rows[n_in - 1, m]  # bias input x~_I = 1
        for m in range(n_hb):
            y_flat[m] = logistic(u_flat[m] / n_in, lam)
        for b in range(n_lanes):
            y[n_hidden, b] = 1.0  # bias input of the output layer
        if vector_lanes:  # the loop below as vector code (simd.py), the same bits
            forward_synapses_simd(W, S, z, y, eps, o, n_lanes)
        else:
            for j in range(n_out):
                for b in range(n_lanes):
                    o[j, b] = 0.0
            for k in range(n_k):
                for j in range(n_out):
                    zkj = z[k, j]
                    for b in range(n_lanes):
                        e = S[k, j, b] * zkj
                        eps[k, j, b] = e
                        o[j, b] += y[k, b] * (W[k, j, b] + e)
        o_flat = o.reshape(n_out * n_lanes)
        for m in range(n_out * n_lanes):  # (j, b) as one index: the logistics vectorise
            o_flat[m] = logistic(o_flat[m] / n_k, lam)

    def update(x, V, W, S, z, eps, y, a, lam, eta_w, eta_sigma, eta_hidden, c_sigma, basis,
               sigma_input, weight_input, e, delta):
        """One trial's learning; lane b has the advantage a[b] = r - r_hat and its own rule
        (basis[b], sigma_input[b], weight_input[b]). Every delta is computed from the values
        before this update (the hidden error uses the old W).

        Output layer: w += eta_w delta_w (eqs. 4/5, 6); sigma by eqs. 7-11.
        Hidden layer (SPEC §2): e_j = a (1/K) sum_k y~_k eps_kj; delta_h = lambda y_h (1 - y_h)
        (1/K) sum_j w_hj e_j; V_ih += eta_h (1/I) x~_i delta_h."""
        n_in, n_hidden = V.shape[0], V.shape[1]
        n_k, n_out = W.shape[0], W.shape[1]
        if vector_lanes:  # the loops below as vector code (simd.py), the same bits
            backprop_simd(W, eps, y, a, e, delta, n_hidden, n_lanes)
        else:
            for j in range(n_out):
                for b in range(n_lanes):
                    e[j, b] = 0.0
            for k in range(n_k):
                for j in range(n_out):
                    for b in range(n_lanes):
                        e[j, b] += y[k, b] * eps[k, j, b]
            for j in range(n_out):
                for b in range(n_lanes):
                    e[j, b] = a[b] * e[j, b] / n_k
            for h in range(n_hidden):
                for b in range(n_lanes):
                    delta[h, b] = 0.0
                for j in range(n_out):
                    for b in range(n_lanes):
                        delta[h, b] += W[h, j, b] * e[j, b]
        n_hb = n_hidden * n_lanes
        V_rows = V.reshape(n_in, n_hb)
        delta_flat = delta.reshape(n_hb)
        y_flat = y.reshape(n_k * n_lanes)
        for m in range(n_hb):  # (h, b) as one index, as in forward
            delta_flat[m] = lam * y_flat[m] * (1.0 - y_flat[m]) * delta_flat[m] / n_k
        for i in range(n_in - 1):
            xi = x[i]
            if xi != 0.0:
                c = eta_hidden * xi / n_in
                for m in range(n_hb):
                    V_rows[i, m] += c * delta_flat[m]
        c = eta_hidden / n_in
        for m in range(n_hb):
            V_rows[n_in - 1, m] += c * delta_flat[m]
        if vector_lanes:  # the loop below as vector code (simd.py), the same bits
            update_synapses_simd(W, S, eps, y, z, a, basis, sigma_input, weight_input, eta_w,
                                 eta_sigma, c_sigma, n_lanes)
        else:
            for k in range(n_k):
                for j in range(n_out):
                    zkj = z[k, j]
                    for b in range(n_lanes):
                        yk = y[k, b]
                        d_w = weight_delta(a[b], yk, eps[k, j, b], weight_input[b])
                        d_sigma = sigma_delta(S[k, j, b], zkj, yk, basis[b], sigma_input[b],
                                              c_sigma)
                        W[k, j, b] += eta_w * d_w
                        S[k, j, b] = sigma_next(S[k, j, b], eta_sigma, a[b], d_sigma)

    for fn in (forward, update):
        fn.__qualname__ = f"{fn.__name__}_{n_lanes}_lanes"
    after_callees = kernel_after("rules.py", "simd.py")
    return after_callees(forward), after_callees(update)


@functools.lru_cache(maxsize=None)
def lane_kernels(n_lanes: int):
    """(forward, update) compiled for `n_lanes` lanes (see `_compile_lane_kernels`)."""
    if int(n_lanes) < 1:
        raise ParameterError(f"a kernel needs >= 1 lane, got {n_lanes}")
    return _compile_lane_kernels(int(n_lanes))


def rule_lanes(rules) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The per-lane rule codes (basis, sigma_input, weight_input) that `update` takes."""
    specs = [r if isinstance(r, Rule) else parse_rule(r) for r in rules]
    return (np.array([r.basis for r in specs], dtype=np.int64),
            np.array([r.sigma_input for r in specs], dtype=np.bool_),
            np.array([r.weight_input for r in specs], dtype=np.bool_))


@dataclass
class Parameters:
    """The learnable state of one network."""

    V: np.ndarray  # I x H
    W: np.ndarray  # K x J
    S: np.ndarray  # K x J, sigma >= 0

    def copy(self) -> "Parameters":
        return Parameters(self.V.copy(), self.W.copy(), self.S.copy())


@kernel
def _in_unit_interval(x) -> bool:
    """Every value in [0, 1] (NaN is not): one compiled loop instead of three numpy calls."""
    for v in x:
        if not 0.0 <= v <= 1.0:
            return False
    return True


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
        self.rule = rule
        self._forward, self._update = lane_kernels(1)
        self._views_key: tuple | None = None
        self.hyper = hyper or HyperParameters()
        self.r_hat = 0.0
        self.trials = 0
        # scratch of one lane (B = 1) for the kernels
        self._u = np.empty((self.hidden_units, 1))
        self._e = np.empty((self.n_outputs, 1))
        self._delta = np.empty((self.hidden_units, 1))
        self._a = np.empty(1)
        # the pending sample: input, noise and the activations they produced
        self._x = np.empty(self.n_inputs)
        self._z = np.empty((n_k, self.n_outputs))
        self._y = np.empty(n_k)
        self._eps = np.empty((n_k, self.n_outputs))
        self._o = np.empty(self.n_outputs)
        # the same buffers as one-lane views, the shapes the kernels take
        self._lane_buffers = (self._y[:, None], self._eps[..., None], self._o[:, None])
        self.pending = False
        self.extra: dict = {}  # JSON-serialisable state of the caller, saved with the network

    # -- rule -------------------------------------------------------------------------------
    @property
    def rule(self) -> str:
        return self._rule.name

    @rule.setter
    def rule(self, name: str) -> None:
        self._rule = parse_rule(name)
        self._rule_lanes = rule_lanes([self._rule])

    def _lane_params(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """V, W, Sigma as one-lane views (I, H, 1), (K, J, 1) that share their memory."""
        p = self.params
        key = self._views_key
        if key is None or p.V is not key[0] or p.W is not key[1] or p.S is not key[2]:
            p.V, p.W, p.S = (np.ascontiguousarray(a, dtype=np.float64) for a in (p.V, p.W, p.S))
            self._views_key = (p.V, p.W, p.S)
            self._views = (p.V[..., None], p.W[..., None], p.S[..., None])
        return self._views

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
        if not _in_unit_interval(x):  # also rejects NaN
            raise ValueError("inputs must lie in [0, 1] (SPEC §2)")
        self._x[:] = x
        self.noise.standard_normal(out=self._z)  # the same draws as standard_normal(shape)
        V, W, S = self._lane_params()
        y, eps, o = self._lane_buffers
        self._forward(self._x, V, W, S, self._z, self.hyper.lam, self._u, y, eps, o)
        self.pending = True
        return self._o.copy()

    def learn(self, reward: float) -> float:
        """Update from the reward of the pending action; returns the advantage r - r_hat."""
        if not self.pending:
            raise RuntimeError("learn() without a pending action (call act() first)")
        r = float(reward)
        if not 0.0 <= r <= 1.0:  # eq. 12's range; also rejects NaN and infinities
            raise ValueError(f"reward must lie in [0, 1], got {reward!r}")
        hp = self.hyper
        a = r - self.r_hat
        self._a[0] = a
        V, W, S = self._lane_params()
        y, eps, _ = self._lane_buffers
        self._update(self._x, V, W, S, self._z, eps, y, self._a,
               hp.lam, hp.eta_w, hp.eta_sigma, hp.eta_hidden, hp.c_sigma, *self._rule_lanes,
               self._e, self._delta)
        self.r_hat = expected_reward_next(self.r_hat, r, hp.discount)
        self.trials += 1
        self.pending = False
        return a

    @property
    def pending_output(self) -> np.ndarray | None:
        return self._o.copy() if self.pending else None

    # -- checkpoints ------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The complete state: parameters, r_hat, trial count, RNG, rule, hyper-parameters,
        the pending sample (if any) and `extra` (the learner node's protocol state)."""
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
            "extra": self.extra,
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
        net.extra = dict(meta.get("extra") or {})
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
