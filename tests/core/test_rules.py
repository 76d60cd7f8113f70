"""The eight rules on a tiny network (n = 1, H = 1, J = 1) against values worked out by hand from
SPEC §2, written as plain scalar arithmetic independent of the implementation."""

import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from ssrl_ros.core.jit import HAVE_NUMBA
from ssrl_ros.core.network import Network, Parameters
from ssrl_ros.core.rules import RULE_NAMES, HyperParameters, parse_rule
from ssrl_ros.errors import ParameterError, UnknownRuleError

ROOT = Path(__file__).resolve().parents[2]


class FixedNoise:
    """Stands in for the noise generator: returns the given z arrays in turn."""

    def __init__(self, zs):
        self.zs = list(zs)

    def standard_normal(self, shape=None, *, out=None):  # as numpy's Generator takes them
        z = np.array(self.zs.pop(0), dtype=float).reshape(shape if out is None else out.shape)
        if out is None:
            return z
        out[...] = z
        return out


def f(u, lam=2.0):
    return 1.0 / (1.0 + math.exp(-lam * u))


def hand_trial(x, V, W, S, z, r, r_hat, rule, hp):
    """One trial of the tiny network by hand. V = [v_x, v_b]; W, S, z = [k=hidden, k=bias]."""
    lam, I, K = hp.lam, 2, 2
    u = (x * V[0] + 1.0 * V[1]) / I
    y = [f(u, lam), 1.0]
    eps = [S[0] * z[0], S[1] * z[1]]
    net = (y[0] * (W[0] + eps[0]) + y[1] * (W[1] + eps[1])) / K
    o = f(net, lam)
    a = r - r_hat
    # hidden layer: e = a (1/K) sum_k y_k eps_k; delta = lam y (1 - y) (1/K) w_h e
    e = a * (y[0] * eps[0] + y[1] * eps[1]) / K
    delta = lam * y[0] * (1 - y[0]) * W[0] * e / K
    V_new = [V[0] + hp.eta_hidden * x * delta / I, V[1] + hp.eta_hidden * 1.0 * delta / I]
    spec = parse_rule(rule)
    W_new, S_new = [], []
    for k in range(2):
        dw = a * eps[k] * (y[k] if spec.weight_input else 1.0)  # eq. 5 / eq. 4
        if spec.basis == 0:
            g = abs(eps[k]) - hp.c_sigma * S[k]  # eqs. 8, 10
        else:
            g = (eps[k] ** 2 - S[k] ** 2) / S[k]  # eqs. 7, 9 (the paper's form)
        ds = g * (y[k] if spec.sigma_input else 1.0)
        W_new.append(W[k] + hp.eta_w * dw)  # eq. 6
        S_new.append(max(0.0, S[k] + hp.eta_sigma * a * ds))  # eq. 11
    r_hat_new = hp.discount * r + (1 - hp.discount) * r_hat
    return o, V_new, W_new, S_new, r_hat_new


@pytest.mark.parametrize("rule", RULE_NAMES)
def test_one_and_two_trials_match_hand_computation(rule):
    hp = HyperParameters(lam=2.0, eta_w=0.5, eta_sigma=0.4, eta_hidden=0.3, discount=0.5,
                         c_sigma=0.8)
    V, W, S = [0.3, -0.2], [0.4, 0.1], [0.5, 0.2]
    trials = [(0.5, [1.2, -0.7], 0.8), (0.9, [-0.3, 1.9], 0.6)]
    params = Parameters(np.array([[V[0]], [V[1]]]), np.array([[W[0]], [W[1]]]),
                        np.array([[S[0]], [S[1]]]))
    net = Network(1, 1, rule=rule, hyper=hp, hidden_units=1, params=params)
    net.noise = FixedNoise([z for _, z, _ in trials])
    r_hat = 0.0
    for x, z, r in trials:
        o, V, W, S, r_hat = hand_trial(x, V, W, S, z, r, r_hat, rule, hp)
        out = net.act(np.array([x]))
        assert out[0] == pytest.approx(o, rel=1e-13)
        net.learn(r)
        np.testing.assert_allclose(net.params.V[:, 0], V, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(net.params.W[:, 0], W, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(net.params.S[:, 0], S, rtol=1e-12, atol=1e-15)
        assert net.r_hat == pytest.approx(r_hat, rel=1e-14)
    assert net.trials == 2
    # the second trial's advantage is 0.6 - 0.4: r_hat after one trial is d * 0.8
    assert r_hat == pytest.approx(0.5 * 0.6 + 0.5 * 0.4)


def test_rules_differ_from_each_other():
    """The eight rules give eight different updates on the same trial (no two are wired alike)."""
    finals = set()
    for rule in RULE_NAMES:
        params = Parameters(np.array([[0.3], [-0.2]]), np.array([[0.4], [0.1]]),
                            np.array([[0.5], [0.2]]))
        net = Network(1, 1, rule=rule, hidden_units=1, params=params)
        net.noise = FixedNoise([[1.2, -0.7]])
        net.act(np.array([0.5]))
        net.learn(0.8)
        finals.add((tuple(net.params.W.ravel().round(12)), tuple(net.params.S.ravel().round(12))))
    assert len(finals) == 8


@pytest.mark.parametrize("rule", RULE_NAMES)
def test_zero_sigma_stays_zero(rule):
    net = Network(6, 6, rule=rule, seed=3)
    net.params.S[:] = 0.0
    net.params.S[0, 0] = 0.7  # one live synapse: the rest must stay exactly 0
    rng = np.random.default_rng(0)
    for _ in range(300):
        net.act(rng.uniform(0, 1, 6))
        net.learn(rng.uniform(0, 1))
    live = net.params.S.copy()
    live[0, 0] = 0.0
    assert np.all(live == 0.0)
    assert net.params.S[0, 0] >= 0.0


def test_rule_names_and_errors():
    assert parse_rule("SSin").basis == 0 and parse_rule("SSin").sigma_input
    assert not parse_rule("SSin").weight_input
    assert parse_rule("RSni").basis == 1 and not parse_rule("RSni").sigma_input
    with pytest.raises(UnknownRuleError, match="valid: SSii, SSin"):
        parse_rule("SSxx")


@pytest.mark.parametrize("bad", [{"eta_w": -0.1}, {"eta_sigma": -1}, {"discount": 1.5},
                                 {"lam": 0.0}, {"c_sigma": float("nan")}, {"eta_hidden": -2}])
def test_bad_hyper_parameters_are_rejected(bad):
    with pytest.raises(ParameterError):
        HyperParameters(**bad)


# -- the logistic's exp (rules.exp): IEEE arithmetic, the same bits everywhere ---------------

def _exp_values() -> np.ndarray:
    rng = np.random.default_rng(12)
    return np.concatenate([rng.uniform(-40.0, 40.0, 3000),  # where the logistic lives
                           rng.uniform(-745.0, 709.7, 1000), rng.uniform(-1e-3, 1e-3, 200),
                           [0.0, -0.0, 1.0, -1.0, 0.5 * math.log(2.0), -0.5 * math.log(2.0),
                            709.78, -708.39, 700.0, -700.0]])


def _correctly_rounded_exp(x: float) -> float:
    import decimal
    with decimal.localcontext() as ctx:
        ctx.prec = 40
        return float(decimal.Decimal(x).exp())  # float() of a Decimal rounds correctly


def test_exp_is_within_one_ulp_of_the_correctly_rounded_value():
    from ssrl_ros.core.rules import exp
    xs = _exp_values()
    ours = np.array([exp(float(x)) for x in xs])
    exact = np.array([_correctly_rounded_exp(float(x)) for x in xs])
    assert np.all(np.isfinite(ours)) and np.all(ours > 0)
    ulps = np.abs(ours - exact) / np.spacing(exact)
    assert ulps.max() <= 1.0
    assert np.mean(ours == exact) > 0.85  # most are the correctly rounded value itself
    assert exp(0.0) == 1.0 and exp(-0.0) == 1.0


def test_exp_out_of_range_and_special_values():
    from ssrl_ros.core.rules import exp, logistic
    assert exp(709.78) == pytest.approx(math.exp(709.78), rel=3e-16)  # the largest results
    assert exp(710.0) == math.inf and exp(1e300) == math.inf and exp(math.inf) == math.inf
    assert exp(-746.0) == 0.0 and exp(-1e300) == 0.0 and exp(-math.inf) == 0.0
    assert math.isnan(exp(math.nan))
    smallest = 5e-324  # the subnormals: rounded once, to within one step of 5e-324
    for x in (-708.5, -720.0, -740.0, -745.0):
        assert abs(exp(x) - math.exp(x)) <= smallest
    assert exp(-745.1) == smallest
    # the logistic at the far ends: 0 and 1, never NaN
    assert logistic(-400.0, 2.0) == 0.0 and logistic(400.0, 2.0) == 1.0
    assert logistic(0.0, 2.0) == 0.5


def test_logistic_is_eq_3_with_this_exp():
    from ssrl_ros.core.rules import exp, logistic
    for u in np.linspace(-20.0, 20.0, 401):
        u = float(u)
        assert logistic(u, 2.0) == 1.0 / (1.0 + exp(-2.0 * u))
        assert logistic(u, 2.0) == pytest.approx(f(u), rel=4e-16)


@pytest.mark.skipif(not HAVE_NUMBA or os.environ.get("NUMBA_DISABLE_JIT") == "1",
                    reason="compares the compiled exp with the pure-Python one")
def test_compiled_and_pure_python_exp_agree_bit_for_bit():
    """The kernels without numba (SSRL_DISABLE_JIT=1) compute the same bits, so a result does
    not depend on whether numba is installed."""
    code = ("import sys, numpy as np\n"
            "from ssrl_ros.core.rules import exp, logistic\n"
            "xs = np.load(sys.argv[1])\n"
            "out = [exp(float(x)) for x in xs] + [logistic(float(x), 2.0) for x in xs]\n"
            "np.save(sys.argv[2], np.array(out))\n")
    with tempfile.TemporaryDirectory() as tmp:
        xs = np.concatenate([_exp_values(), [math.nan, math.inf, -math.inf, 710.0, -746.0,
                                             -745.1, 1e300, -1e300]])
        np.save(Path(tmp) / "x.npy", xs)
        results = []
        for disable in ("0", "1"):
            env = dict(os.environ, SSRL_DISABLE_JIT=disable, PYTHONPATH=str(ROOT))
            out = Path(tmp) / f"out{disable}.npy"
            subprocess.run([sys.executable, "-c", code, str(Path(tmp) / "x.npy"), str(out)],
                           env=env, check=True, timeout=300)
            results.append(np.load(out))
    compiled, python = results
    assert compiled.view(np.int64).tolist() == python.view(np.int64).tolist()
