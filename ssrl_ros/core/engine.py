"""The batch engine: many networks (kinds x rules x runs) through the paper's protocol.

Each network runs the compiled trial loop `run_trials` (the same `forward`/`update` kernels as
the single `Network`), so a batch result equals, trial for trial and bit for bit, B separate
single networks with the same seeds. Networks run concurrently on a thread pool (the kernels
release the GIL); all rules of run i share its data set, initial parameters and noise (SPEC §2).
"""

from __future__ import annotations

import os
import threading
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from ..errors import ParameterError
from .datasets import Dataset, PhaseLayout, generate_dataset, get_kind, get_layout
from .jit import kernel
from .network import Parameters, forward, init_parameters, layer_sizes, update
from .robot import puma560
from .rules import HyperParameters, RULE_NAMES, expected_reward_next, parse_rule
from .seeding import generator, run_seeds
from .task import from_unit, reward_eq12, to_unit


@kernel
def run_trials(X, T, Z, V, W, S, r_hat, start, stop, lam, eta_w, eta_sigma, eta_hidden,
               discount, c_sigma, basis, sigma_input, weight_input, lower, upper, rewards):
    """Trials [start, stop) of one network, in place on V, W, S; returns the final r_hat.

    Per trial: act (eqs. 1-3), the reward of the action as radians in scaled joint space
    (eq. 12), learn with a = r - r_hat, then r_hat <- d r + (1 - d) r_hat."""
    n_hidden = V.shape[1]
    n_k = W.shape[0]
    n_out = W.shape[1]
    u = np.empty(n_hidden)
    y = np.empty(n_k)
    eps = np.empty((n_k, n_out))
    o = np.empty(n_out)
    q = np.empty(n_out)
    s = np.empty(n_out)
    e = np.empty(n_out)
    delta = np.empty(n_hidden)
    for trial in range(start, stop):
        forward(X[trial], V, W, S, Z[trial], lam, u, y, eps, o)
        from_unit(o, lower, upper, q)
        to_unit(q, lower, upper, s)
        r = reward_eq12(T[trial], s)
        update(X[trial], V, W, S, Z[trial], eps, y, r - r_hat, lam, eta_w, eta_sigma,
               eta_hidden, c_sigma, basis, sigma_input, weight_input, e, delta)
        r_hat = expected_reward_next(r_hat, r, discount)
        rewards[trial] = r
    return r_hat


@dataclass
class RunInputs:
    """Everything random about one run, shared by all its rules."""

    dataset: Dataset
    params: Parameters  # initial V, W, Sigma
    noise: np.ndarray  # z, (T, K, J)


def prepare_run(kind_name: str, trials: int, seed: int, run: int,
                layout: PhaseLayout | None = None, hidden_units: int | None = None) -> RunInputs:
    """The data set, initial parameters and noise of run `run` (SPEC §2 streams)."""
    kind = get_kind(kind_name)
    seeds = run_seeds(seed, run)
    dataset = generate_dataset(kind, trials, generator(seeds.data), layout)
    params = init_parameters(generator(seeds.init), kind.n_inputs, kind.n_joints, hidden_units)
    _, _, n_k, n_out = layer_sizes(kind.n_inputs, kind.n_joints, hidden_units)
    noise = generator(seeds.noise).standard_normal((int(trials), n_k, n_out))
    return RunInputs(dataset, params, noise)


@dataclass
class Trajectory:
    rewards: np.ndarray  # (T,)
    params: Parameters  # after the last trial
    r_hat: float


def simulate(inputs: RunInputs, rule: str, hyper: HyperParameters | None = None,
             switches: Sequence[tuple[int, str, HyperParameters | None]] = ()) -> Trajectory:
    """One network on one run. `switches` lists (trial, rule, hyper) changes taking effect from
    that trial on, keeping V, W, Sigma and r_hat (a runtime rule swap)."""
    hyper = hyper or HyperParameters()
    ds = inputs.dataset
    trials = ds.trials
    robot = puma560()
    lower = np.ascontiguousarray(robot.lower[: ds.kind.n_joints])
    upper = np.ascontiguousarray(robot.upper[: ds.kind.n_joints])
    p = inputs.params.copy()
    rewards = np.empty(trials)
    plan = [(0, rule, hyper)] + [(int(t), r, h or hyper) for t, r, h in sorted(switches)]
    r_hat = 0.0
    for idx, (start, rule_name, hp) in enumerate(plan):
        stop = plan[idx + 1][0] if idx + 1 < len(plan) else trials
        if not 0 <= start <= stop <= trials:
            raise ParameterError(f"rule switch at trial {start} is outside 0..{trials}")
        spec = parse_rule(rule_name)
        r_hat = run_trials(ds.inputs, ds.targets, inputs.noise, p.V, p.W, p.S, r_hat, start,
                           stop, hp.lam, hp.eta_w, hp.eta_sigma, hp.eta_hidden, hp.discount,
                           hp.c_sigma, spec.basis, spec.sigma_input, spec.weight_input, lower,
                           upper, rewards)
    return Trajectory(rewards, p, float(r_hat))


@dataclass
class ExperimentConfig:
    """What `ssrl experiment` runs; `to_dict` is written to config.json and reruns it."""

    kinds: list[str] = field(default_factory=lambda: ["3x3", "6x3", "6x6", "21x3", "30x3",
                                                      "24x6"])
    rules: list[str] = field(default_factory=lambda: list(RULE_NAMES))
    runs: int = 50
    trials: int = 20000
    seed: int = 0
    hyper: HyperParameters = field(default_factory=HyperParameters)
    layout: PhaseLayout = field(default_factory=get_layout)
    hidden_units: int | None = None

    def __post_init__(self) -> None:
        for k in self.kinds:
            get_kind(k)
        for r in self.rules:
            parse_rule(r)
        if not self.kinds or not self.rules:
            raise ParameterError("at least one kind and one rule are needed")
        if len(set(self.kinds)) != len(self.kinds) or len(set(self.rules)) != len(self.rules):
            raise ParameterError("kinds and rules must not repeat")
        if int(self.runs) < 1:
            raise ParameterError(f"runs must be >= 1, got {self.runs}")
        if int(self.trials) < 2:
            raise ParameterError(f"trials must be >= 2 (one per phase), got {self.trials}")
        if int(self.seed) < 0:
            raise ParameterError(f"seed must be >= 0, got {self.seed}")
        if self.hidden_units is not None and int(self.hidden_units) < 0:
            raise ParameterError(f"hidden_units must be >= 0, got {self.hidden_units}")

    @property
    def work(self) -> int:
        """Total network-trials."""
        return len(self.kinds) * len(self.rules) * int(self.runs) * int(self.trials)

    def to_dict(self) -> dict:
        return {
            "kinds": list(self.kinds), "rules": list(self.rules), "runs": int(self.runs),
            "trials": int(self.trials), "seed": int(self.seed), "hyper": self.hyper.as_dict(),
            "phase_preset": self.layout.name, "phase_a": list(self.layout.phase_a),
            "phase_b": list(self.layout.phase_b), "hidden_units": self.hidden_units,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "ExperimentConfig":
        layout = get_layout(d.get("phase_preset") if d.get("phase_preset") != "custom" else None,
                            d.get("phase_a"), d.get("phase_b"))
        return cls(kinds=list(d["kinds"]), rules=list(d["rules"]), runs=int(d["runs"]),
                   trials=int(d["trials"]), seed=int(d["seed"]),
                   hyper=HyperParameters(**d.get("hyper", {})), layout=layout,
                   hidden_units=d.get("hidden_units"))


Progress = Callable[[str, str, int], None]  # (kind, rule, trials just finished)


def run_experiment(cfg: ExperimentConfig, progress: Progress | None = None,
                   workers: int | None = None) -> dict[str, np.ndarray]:
    """Rewards per kind, shape (rules, runs, trials), float64.

    One job per run: generate its inputs, then run every rule on them. Jobs run on a thread
    pool (numpy's generators and the kernels release the GIL); a few runs are in flight."""
    workers = max(1, int(workers or os.cpu_count() or 1))
    results: dict[str, np.ndarray] = {}
    lock = threading.Lock()

    def job(kind: str, out: np.ndarray, run: int) -> None:
        inputs = prepare_run(kind, cfg.trials, cfg.seed, run, cfg.layout, cfg.hidden_units)
        for i, rule in enumerate(cfg.rules):
            out[i, run] = simulate(inputs, rule, cfg.hyper).rewards
            if progress is not None:
                with lock:
                    progress(kind, rule, cfg.trials)

    with ThreadPoolExecutor(max_workers=workers) as pool:
        inflight: deque[Future] = deque()
        for kind in cfg.kinds:
            out = np.empty((len(cfg.rules), cfg.runs, cfg.trials))
            results[kind] = out
            for run in range(cfg.runs):
                inflight.append(pool.submit(job, kind, out, run))
                while len(inflight) > 2 * workers:
                    inflight.popleft().result()
        while inflight:
            inflight.popleft().result()
    return results


def config_summary(cfg: ExperimentConfig) -> str:
    return (f"{len(cfg.kinds)} kinds x {len(cfg.rules)} rules x {cfg.runs} runs x "
            f"{cfg.trials} trials ({cfg.work / 1e6:.1f} M network-trials), seed {cfg.seed}, "
            f"phases {cfg.layout.name} A={list(cfg.layout.phase_a)} B={list(cfg.layout.phase_b)}")


