"""Parameter validation on a running learner: rejected with a reason, nothing changed."""

import pytest


@pytest.fixture
def learner(launch, probe):
    p = launch("learner", "6x6")
    probe.spin_until(lambda: probe.get("learner", "rule") is not None, 30, "learner up")
    return p


@pytest.mark.parametrize("name,value,reason", [
    ("rule", "bogus", "unknown rule 'bogus' (valid: SSii, SSin"),
    ("eta_w", -1.0, ""),
    ("discount", 1.5, ""),
    ("kind", "3x3", "read-only"),
    ("c_sigma", "high", ""),
])
def test_bad_parameter_rejected_with_reason(learner, probe, name, value, reason):
    before = probe.get_parameters("learner", "rule", "eta_w", "discount", "kind", "c_sigma")
    (res,) = probe.set_parameters("learner", **{name: value})
    assert not res.successful
    assert res.reason and reason in res.reason
    assert probe.get_parameters("learner", "rule", "eta_w", "discount", "kind",
                                "c_sigma") == before


def test_good_parameters_accepted(learner, probe):
    results = probe.set_parameters("learner", rule="RSnn", eta_w=0.25, discount=0.9)
    assert all(r.successful for r in results)
    assert probe.get_parameters("learner", "rule", "eta_w", "discount") == ["RSnn", 0.25, 0.9]
