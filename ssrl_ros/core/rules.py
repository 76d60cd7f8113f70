"""The eight update rules of Table I and their equations (SPEC §2).

Rule names: SS/RS = sigma-update basis (SSRL eqs. 8/10, REINFORCE S eqs. 7/9); third letter =
input factor y_k in the sigma update (i/n); fourth letter = input factor in the weight update
(i/n). Each equation is one scalar function of one synapse kj, compiled with the network's
kernels; `a` is the advantage r - r_hat.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from ..errors import ParameterError, UnknownRuleError
from .jit import kernel

RULE_NAMES = ("SSii", "SSin", "SSni", "SSnn", "RSii", "RSin", "RSni", "RSnn")
DEFAULT_RULE = "SSin"
SS, RS = 0, 1  # sigma-update basis codes used inside kernels


@dataclass(frozen=True)
class Rule:
    name: str
    basis: int  # SS (SSRL) or RS (REINFORCE S)
    sigma_input: bool  # y_k in the sigma update (eqs. 8, 9)
    weight_input: bool  # y_k in the weight update (eq. 5)


def parse_rule(name: str) -> Rule:
    """The rule called `name` (one of RULE_NAMES)."""
    if name not in RULE_NAMES:
        raise UnknownRuleError(f"unknown rule '{name}' (valid: {', '.join(RULE_NAMES)})")
    return Rule(name, SS if name[:2] == "SS" else RS, name[2] == "i", name[3] == "i")


@dataclass(frozen=True)
class HyperParameters:
    """Defaults from the paper (§III); c_sigma is not given there (SPEC §2: 1.0)."""

    lam: float = 2.0  # logistic slope lambda
    eta_w: float = 0.5  # weight learning rate
    eta_sigma: float = 0.5  # sigma learning rate
    eta_hidden: float = 0.5  # hidden-layer learning rate
    discount: float = 0.5  # d in r_hat <- d r + (1 - d) r_hat
    c_sigma: float = 1.0  # SSRL's exploration constant (eq. 8)

    def __post_init__(self) -> None:
        for key, value in asdict(self).items():
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ParameterError(f"{key} must be a finite number, got {value!r}")
        for key in ("eta_w", "eta_sigma", "eta_hidden", "c_sigma"):
            if getattr(self, key) < 0:
                raise ParameterError(f"{key} must be >= 0, got {getattr(self, key)}")
        if self.lam <= 0:
            raise ParameterError(f"lam (lambda) must be > 0, got {self.lam}")
        if not 0.0 <= self.discount <= 1.0:
            raise ParameterError(f"discount must be in [0, 1], got {self.discount}")

    def with_changes(self, **changes: float) -> "HyperParameters":
        unknown = set(changes) - set(asdict(self))
        if unknown:
            raise ParameterError(f"unknown hyper-parameter(s): {', '.join(sorted(unknown))}")
        return replace(self, **{k: float(v) for k, v in changes.items()})

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}


@kernel
def logistic(u, lam):
    """f(u) = 1 / (1 + exp(-lambda u))   (eq. 3)."""
    return 1.0 / (1.0 + math.exp(-lam * u))


@kernel
def weight_delta(a, y_k, eps, weight_input):
    """delta_w = a eps (eq. 4, REINFORCE S)  or  a y_k eps (eq. 5, SSRL)."""
    if weight_input:
        return a * y_k * eps
    return a * eps


@kernel
def sigma_core(sigma, z, basis, c_sigma):
    """The sigma 'direction' g for eps = sigma z, in division-free form:
    SSRL  |eps| - c_sigma sigma          = sigma (|z| - c_sigma)   (eqs. 8, 10)
    RS    (eps^2 - sigma^2) / sigma      = sigma (z^2 - 1)         (eqs. 7, 9)
    Both vanish at sigma = 0, so a zero sigma stays zero."""
    if basis == 0:
        return sigma * (abs(z) - c_sigma)
    return sigma * (z * z - 1.0)


@kernel
def sigma_delta(sigma, z, y_k, basis, sigma_input, c_sigma):
    """delta_sigma = g (eqs. 7, 10)  or  y_k g (eqs. 8, 9)."""
    g = sigma_core(sigma, z, basis, c_sigma)
    if sigma_input:
        return y_k * g
    return g


@kernel
def sigma_next(sigma, eta_sigma, a, d_sigma):
    """sigma <- max(0, sigma + eta_sigma a delta_sigma)   (eq. 11, kept non-negative)."""
    return max(0.0, sigma + eta_sigma * a * d_sigma)


@kernel
def expected_reward_next(r_hat, r, discount):
    """r_hat(tau + 1) = d r(tau) + (1 - d) r_hat(tau)."""
    return discount * r + (1.0 - discount) * r_hat
