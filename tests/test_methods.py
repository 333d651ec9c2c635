"""The Python API: design(), the registry, results and bound statuses."""

import json

import numpy as np
import pytest

import h2lmi
from h2lmi.errors import CertificateError, ParameterError
from h2lmi.evaluate.h2cost import H2Cost
from h2lmi.linalg.checks import Certificate, Check
from h2lmi.methods.result import Design, Result, bound_status


def test_public_api(hom):
    assert "riccati" in h2lmi.available_methods("homogeneous")
    assert "riccati" in h2lmi.available_methods("heterogeneous")
    r = h2lmi.design(hom)  # default method
    assert isinstance(r, h2lmi.Result) and r.method == "riccati"
    assert repr(r).startswith("Result(method='riccati', gamma=288.262")
    assert r.ratio_to_lower_bound is None


def test_design_errors(hom):
    with pytest.raises(ParameterError, match="unknown method 'lmi2'"):
        h2lmi.design(hom, "lmi2")
    with pytest.raises(ParameterError, match="does not take option.*gamma"):
        h2lmi.design(hom, "riccati", gamma=3)
    # None options are dropped, so callers can pass optional settings through
    assert h2lmi.design(hom, delta=None).gamma == h2lmi.design(hom).gamma


def test_to_dict_is_strict_json(hom, het):
    for p in (hom, het):
        d = h2lmi.design(p).to_dict(checks=True)
        text = json.dumps(d, allow_nan=False)
        assert json.loads(text)["checks"][0]["passed"] is True


def fake_design(bound, gamma, passed=True):
    cert = Certificate((Check("x", -1.0 if passed else 1.0, 0.0, passed),))
    return Design("fake", "homogeneous", np.zeros((1, 1)), np.zeros((1, 1)),
                  gamma, bound, cert)


def test_bound_status_rules():
    assert bound_status("claimed", 2.0, 1.0) == "claimed"
    assert bound_status("claimed", 1.0, 2.0) == "violated"
    assert bound_status("claimed", 1.0, np.inf) == "violated"
    assert bound_status("certified", 2.0, 1.0) == "certified"
    with pytest.raises(CertificateError, match="not above the exact cost"):
        bound_status("certified", 1.0, 2.0)
    # a certified design needs a passing certificate
    with pytest.raises(CertificateError, match="failed re-verification"):
        fake_design("certified", 1.0, passed=False)
    with pytest.raises(ValueError):
        fake_design("proven", 1.0)
    # an unstable loop never gets a finite J nor a certified status
    with pytest.raises(CertificateError):
        Result(fake_design("certified", 5.0), H2Cost(np.inf, False, "modes"), 0.0)
    res = Result(fake_design("claimed", 5.0), H2Cost(np.inf, False, "modes"), 0.0)
    assert res.status == "violated" and res.to_dict()["J"] is None


def test_results_are_immutable(hom, het):
    r = h2lmi.design(hom)
    with pytest.raises(AttributeError):
        r.cost = None
    with pytest.raises(TypeError):
        r.design.bounds["paper"] = 0.0
    for arr in (r.F, r.G, r.design.data["P"], r.design.data["Q"]):
        with pytest.raises(ValueError, match="read-only"):
            arr[0, 0] = 1.0
    rh = h2lmi.design(het)
    assert isinstance(rh.F, tuple)
    with pytest.raises(ValueError, match="read-only"):
        rh.F[0][0, 0] = 1.0


def test_every_method_returns_a_typed_record(hom, het):
    """Design.data of every built-in method is a Details record: fields as
    attributes and keys alike, immutable, and one type per key across
    methods (stop_reason a string, solver_statuses a tuple)."""
    import dataclasses

    from h2lmi.methods.details import Details
    for p in (hom, het):
        for name in h2lmi.available_methods(p.kind):
            d = h2lmi.design(p, name).design.data
            assert isinstance(d, Details), name
            for key in d:
                assert d[key] is getattr(d, key, d.extra.get(key)), (name, key)
            assert isinstance(d.get("stop_reason", ""), str), name
            assert isinstance(d.get("solver_statuses", ()), tuple), name
            with pytest.raises(dataclasses.FrozenInstanceError):
                d.extra = {}
            arrays = [v for v in d.values() if isinstance(v, np.ndarray)]
            assert all(not a.flags.writeable for a in arrays), name
