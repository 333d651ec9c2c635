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
