"""The eight update rules of Table I and their equations (SPEC §2).

Rule names: SS/RS = sigma-update basis (SSRL eqs. 8/10, REINFORCE S eqs. 7/9); third letter =
input factor y_k in the sigma update (i/n); fourth letter = input factor in the weight update
(i/n). Each equation is one scalar function of one synapse kj, compiled with the network's
kernels; `a` is the advantage r - r_hat. For more than one lane, `simd.py` writes the same
operations of eqs. 4-11 as vector code: a change here must be made there too (the lane tests
compare the two bit for bit).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from ..errors import ParameterError, UnknownRuleError
from .jit import ROUNDER, kernel, kernel_after, scale_by_pow2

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


# exp(x) = 2^k e^r with x = k ln 2 + r, |r| <= ln(2) / 2 (Cody-Waite: k ln 2 in two parts)
_LOG2E = 1.4426950408889634  # 1 / ln 2
_LN2_HI = 6.93147180369123816490e-01  # ln 2 to 32 bits, so k * _LN2_HI is exact
_LN2_LO = 1.90821492927058770002e-10  # ln 2 - _LN2_HI


@kernel_after()  # it calls jit.py's scale_by_pow2
def exp(x):
    """e^x in plain IEEE double arithmetic, within 1 ulp of the correctly rounded value (~90 %
    of results equal libm's). The logistic uses it instead of libm's exp for two reasons: the
    bits are the same on every machine (libm's exp differs between C libraries and CPU
    variants), and a loop of logistics vectorises (no call, no branch): ~2.5x faster there.

    e^r is its Taylor polynomial to r^13 (remainder < 2^-56 on |r| <= ln(2) / 2), in Horner
    form; 2^k scales it exactly (`scale_by_pow2`). Out of range: inf above ~709.8, 0 below
    ~-745.1, the subnormals in between rounded once; NaN stays NaN."""
    xc = x if x > -746.0 else -746.0  # e^-746 rounds to 0; NaN takes this branch too
    xc = xc if xc < 710.0 else 710.0  # e^710 overflows
    t = xc * _LOG2E + ROUNDER  # k = x / ln 2 rounded to an integer, held in t
    k = t - ROUNDER
    r = (xc - k * _LN2_HI) - k * _LN2_LO
    p = 1.6059043836821613e-10  # 1/13!, then 1/12! ... 1/2! (Horner)
    p = p * r + 2.08767569878681e-09
    p = p * r + 2.505210838544172e-08
    p = p * r + 2.755731922398589e-07
    p = p * r + 2.7557319223985893e-06
    p = p * r + 2.48015873015873e-05
    p = p * r + 0.0001984126984126984
    p = p * r + 0.001388888888888889
    p = p * r + 0.008333333333333333
    p = p * r + 0.041666666666666664
    p = p * r + 0.16666666666666666
    p = p * r + 0.5
    p = p * r * r + r + 1.0
    e = scale_by_pow2(p, t)
    return e if x == x else x


@kernel_after()  # exp, compiled into it, calls jit.py
def logistic(u, lam):
    """f(u) = 1 / (1 + exp(-lambda u))   (eq. 3), with the `exp` above."""
    return 1.0 / (1.0 + exp(-lam * u))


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
