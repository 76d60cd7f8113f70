import numpy as np
import pytest

from ssrl_ros.core.hyper import HyperParameters
from ssrl_ros.core.network import Network
from ssrl_ros.errors import DataFileError, UnknownRuleError


def _drive(net, xs, rs):
    outs = []
    for x, r in zip(xs, rs, strict=True):
        outs.append(net.act(x))
        net.learn(r)
    return np.array(outs)


def test_outputs_in_unit_interval_and_sizes():
    net = Network(21, 3, rule="SSin", seed=1)
    assert net.params.V.shape == (22, 22) and net.params.W.shape == (23, 3)
    o = net.act(np.zeros(21))
    assert o.shape == (3,) and np.all((o >= 0) & (o <= 1))


def test_same_seed_same_network_other_seed_other():
    a, b, c = Network(6, 6, seed=5), Network(6, 6, seed=5), Network(6, 6, seed=6)
    assert np.array_equal(a.params.V, b.params.V) and not np.array_equal(a.params.V, c.params.V)
    x = np.full(6, 0.3)
    assert np.array_equal(a.act(x), b.act(x))


def test_checkpoint_round_trip_continues_identically(tmp_path):
    rng = np.random.default_rng(0)
    xs, rs = rng.uniform(size=(60, 6)), rng.uniform(size=60)
    ref = Network(6, 6, rule="RSin", seed=2, hyper=HyperParameters(c_sigma=0.7))
    _drive(ref, xs[:30], rs[:30])
    ref.save(tmp_path / "ck.npz")
    ref_out = _drive(ref, xs[30:], rs[30:])
    back = Network.load(tmp_path / "ck.npz")
    assert back.rule == "RSin" and back.trials == 30 and back.hyper.c_sigma == 0.7
    assert np.array_equal(_drive(back, xs[30:], rs[30:]), ref_out)
    assert np.array_equal(back.params.S, ref.params.S) and back.r_hat == ref.r_hat


def test_checkpoint_keeps_a_pending_sample(tmp_path):
    net = Network(3, 3, seed=0)
    o = net.act(np.full(3, 0.5))
    net.save(tmp_path / "p.npz")
    back = Network.load(tmp_path / "p.npz")
    assert back.pending and np.array_equal(back.pending_output, o)
    back.learn(0.9)
    net.learn(0.9)
    assert np.array_equal(back.params.W, net.params.W)


def test_rule_switch_keeps_state():
    net = Network(6, 3, rule="SSin", seed=0)
    _drive(net, np.full((10, 6), 0.4), np.full(10, 0.7))
    before = (net.params.V.copy(), net.params.W.copy(), net.params.S.copy(), net.r_hat)
    net.rule = "RSnn"
    assert net.rule == "RSnn"
    assert np.array_equal(before[0], net.params.V) and before[3] == net.r_hat
    with pytest.raises(UnknownRuleError):
        net.rule = "bogus"
    assert net.rule == "RSnn"


def test_bad_checkpoint_is_one_clear_error(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(DataFileError, match="bad.npz"):
        Network.load(bad)
    with pytest.raises(DataFileError, match="no such"):
        Network.load(tmp_path / "missing.npz")


def test_learn_needs_a_pending_action_and_finite_values():
    net = Network(3, 3)
    with pytest.raises(RuntimeError):
        net.learn(0.5)
    with pytest.raises(ValueError):
        net.act(np.array([0.1, np.nan, 0.2]))
    net.act(np.full(3, 0.2))
    with pytest.raises(ValueError):
        net.learn(float("inf"))
    assert net.pending  # the rejected reward left the sample pending


def test_extra_state_is_saved_with_the_network(tmp_path):
    net = Network(6, 6, seed=1)
    net.extra = {"last": {"key": 12345678901234, "position": [0.1, -2.5]}, "pending": None}
    net.save(tmp_path / "ck.npz")
    back = Network.load(tmp_path / "ck.npz")
    assert back.extra == net.extra
    assert Network(6, 6).extra == {}


def test_a_kill_during_a_checkpoint_write_leaves_the_previous_checkpoint(tmp_path):
    """A process that does nothing but write checkpoints, SIGKILLed at random moments: the
    checkpoint always loads, whole, as one that process had written (it is written to a
    temporary file and renamed); at least one kill landed in a write (a temporary left)."""
    import random
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    path = tmp_path / "ck.npz"
    writer = (  # a large network: each write takes milliseconds; trials counts the writes
        "import sys\nfrom ssrl_ros.core.network import Network\n"
        "net = Network(30, 3, hidden_units=3000)\n"
        "while True:\n    net.trials += 1\n    net.save(sys.argv[1])\n")
    rng = random.Random(5)
    cut = 0
    for _ in range(12):
        proc = subprocess.Popen([sys.executable, "-c", writer, str(path)],
                                env={"PYTHONPATH": str(Path(__file__).resolve().parents[2])})
        deadline = time.monotonic() + 60
        while not path.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        before = Network.load(path).trials
        time.sleep(rng.uniform(0.05, 0.3))
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        cut += path.with_name(path.name + ".tmp").exists()
        after = Network.load(path)  # never a torn file
        assert after.trials >= before and after.params.V.shape == (31, 3000)
        path.unlink()
    assert cut >= 1
