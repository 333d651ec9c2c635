"""Shared fixtures and the hypothesis profile.

The default profile is derandomized so CI runs are reproducible; set
``HYPOTHESIS_PROFILE=explore`` to search with fresh random examples.
"""

import os

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "default", derandomize=True, deadline=None, max_examples=25,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
settings.register_profile(
    "explore", deadline=None, max_examples=300,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

#: Test modules whose numbers depend on floating-point rounding (designs,
#: certificates, exact costs, solver paths): marked ``numerical``, the set
#: benchmarks/kernel_check.py runs once per OpenBLAS kernel.
NUMERICAL_MODULES = frozenset({
    "test_affine", "test_apriori", "test_benchmarks", "test_conic",
    "test_descent", "test_directed", "test_exact", "test_h2", "test_lmi",
    "test_mathnotes", "test_methods", "test_paper", "test_peers",
    "test_riccati", "test_spectrum", "test_wrong_numbers"})


def pytest_collection_modifyitems(config, items):
    for item in items:
        module = getattr(item, "module", None)
        name = module.__name__.rsplit(".", 1)[-1] if module is not None else ""
        if name in NUMERICAL_MODULES:
            item.add_marker(pytest.mark.numerical)


@pytest.fixture(scope="session")
def hom():
    """The paper's homogeneous example."""
    from h2lmi import builtin_problem
    return builtin_problem("paper-homogeneous")


@pytest.fixture(scope="session")
def het():
    """The paper's heterogeneous example."""
    from h2lmi import builtin_problem
    return builtin_problem("paper-heterogeneous")
