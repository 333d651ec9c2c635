"""Simulation: exact zero-order hold, exact hull distances, containment."""

import json

import numpy as np
import pytest
import scipy.integrate as si
from hypothesis import given
from hypothesis import strategies as st

import h2lmi
from h2lmi import design
from h2lmi.errors import GraphError, NumericalError, ParameterError, ProblemFileError
from h2lmi.model.scenario import Scenario
from h2lmi.studies.simulate import closed_loop, hull_distance, simulate


def test_scenarios_ship_with_the_paper_examples(hom, het):
    s = hom.scenario
    assert s.noise_amplitude == 15 and len(s.followers) == 6
    np.testing.assert_array_equal(s.followers[0], [-7.09, -0.11, -14.33])
    np.testing.assert_array_equal(s.leaders[2], [0.47, 9.06, 7.68])
    np.testing.assert_array_equal(s.E, [[0.25, 0, -0.21], [0.19, 0, 0.07],
                                        [-0.01, 0, 0.04]])
    s = het.scenario
    assert s.noise_amplitude == 2 and s.reference.shape == (6, 2)
    np.testing.assert_array_equal(s.reference[1], [2.28, -1.64])
    from importlib import resources
    toml = h2lmi.load_problem(str(resources.files("h2lmi.data") /
                                  "paper_heterogeneous.toml"))
    np.testing.assert_array_equal(toml.scenario.reference, s.reference)


def test_zero_order_hold_is_exact_for_piecewise_constant_noise(hom):
    """Against an adaptive ODE solver driven by the same held noise."""
    r = design(hom, "riccati")
    tr = simulate(hom, r.F, r.G, t_final=0.5, sample_time=0.05, seed=3)
    loop = tr.loop
    h = 0.05

    def rhs(t, s):
        k = min(int(t / h + 1e-12), len(tr.noise) - 1)
        return loop.A @ s + loop.E @ tr.noise[k]
    sol = si.solve_ivp(rhs, (0, 0.5), tr.state[0], t_eval=tr.t, rtol=1e-11,
                       atol=1e-11, max_step=h / 4)
    np.testing.assert_allclose(sol.y.T, tr.state, rtol=1e-6, atol=1e-7)


def test_closed_loop_matches_the_error_system(hom):
    """xi_x = (L1 (x) I) x_f + (L2 (x) I) x_l and xi_w = (L1 (x) I) w_f evolve
    with the paper's (compact_containment_dynamic)."""
    r = design(hom, "riccati")
    loop = closed_loop(hom, r.F, r.G)
    from h2lmi.protocols.paper import homogeneous_error_system
    Ao, Eo, Co = homogeneous_error_system(hom, r.F, r.G)
    L1, L2 = hom.graph.L1_dense(), hom.graph.L2.toarray()
    n = 3
    T = np.zeros((2 * 6 * n, loop.A.shape[0]))
    T[:6 * n, :6 * n] = np.kron(L1, np.eye(n))
    T[:6 * n, 12 * n:] = np.kron(L2, np.eye(n))
    T[6 * n:, 6 * n:12 * n] = np.kron(L1, np.eye(n))
    np.testing.assert_allclose(T @ loop.A, Ao @ T, atol=1e-10)
    np.testing.assert_allclose(T @ loop.E, Eo, atol=1e-12)
    np.testing.assert_allclose(loop.outputs["eps"], Co @ T, atol=1e-12)


def test_hull_distance_exact_cases():
    tri = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    pts = np.array([[0.2, 0.2], [2.0, 0.0], [-1.0, -1.0], [1.0, 1.0], [0.5, -2.0]])
    d = hull_distance(tri, pts)
    np.testing.assert_allclose(d, [0, 1, np.sqrt(2), np.sqrt(0.5), 2], atol=1e-12)
    # a segment in 3-D, and a repeated point
    seg = np.array([[0.0, 0, 0], [0, 0, 2], [0, 0, 2]])
    np.testing.assert_allclose(hull_distance(seg, [[1, 0, 1], [0, 3, 3]]),
                               [1, np.sqrt(10)], atol=1e-12)


@given(st.integers(2, 5), st.integers(1, 4), st.integers(0, 2**31))
def test_hull_distance_matches_a_qp(K, d, seed):
    import cvxpy as cp
    rng = np.random.default_rng(seed)
    V = rng.standard_normal((K, d))
    x = 2 * rng.standard_normal(d)
    a = cp.Variable(K)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(V.T @ a - x)),
                      [a >= 0, cp.sum(a) == 1])
    prob.solve(solver="CLARABEL")
    assert hull_distance(V, x)[0] == pytest.approx(np.sqrt(max(prob.value, 0)),
                                                   abs=1e-5)


@pytest.mark.parametrize("name,methods", [
    ("paper-homogeneous", ("riccati", "li2017", "certified")),
    ("paper-heterogeneous", ("riccati", "qin2018", "descent")),
])
def test_containment_without_noise(name, methods):
    p = h2lmi.builtin_problem(name)
    for m in methods:
        r = design(p, m)
        tr = simulate(p, r.F, r.G, protocol=r.design.protocol, noise=False,
                      t_final=40)
        d0 = tr.hull_distance[0].max()
        assert d0 > 1
        assert tr.final_hull_distance < 1e-4 * d0, m
        # and the noisy run stays bounded near the hull
        noisy = simulate(p, r.F, r.G, protocol=r.design.protocol, t_final=10)
        assert np.all(np.isfinite(noisy.state))
        assert noisy.noise.shape == (1000, noisy.loop.E.shape[1])
        assert np.abs(noisy.noise).max() <= p.scenario.noise_amplitude


def test_unstable_design_diverges_and_noise_is_seeded(hom):
    r = design(hom, "riccati")
    a = simulate(hom, r.F, r.G, seed=1, t_final=1)
    b = simulate(hom, r.F, r.G, seed=1, t_final=1)
    c = simulate(hom, r.F, r.G, seed=2, t_final=1)
    np.testing.assert_array_equal(a.state, b.state)
    assert np.abs(a.state - c.state).max() > 0
    bad = simulate(hom, -np.array(r.F), r.G, noise=False, t_final=10,
                   allow_unstable=True)
    assert bad.final_hull_distance > 1e3
    with pytest.raises(NumericalError, match="do not stabilize"):
        simulate(hom, -np.array(r.F), r.G, noise=False, t_final=10)
    with pytest.raises(NumericalError, match="overflows"):
        simulate(hom, -10 * np.array(r.F), r.G, noise=False, t_final=1e4,
                 allow_unstable=True)


def test_simulation_errors(hom):
    r = design(hom, "riccati")
    with pytest.raises(ParameterError):
        simulate(hom, r.F, r.G, t_final=-1)
    with pytest.raises(ParameterError):
        simulate(hom, r.F, r.G, sample_time=0)
    only_L1 = h2lmi.HomogeneousProblem(hom.agent, h2lmi.Graph.from_blocks(
        hom.graph.L1_dense()))
    with pytest.raises(GraphError, match="needs the leader block"):
        simulate(only_L1, r.F, r.G)
    with pytest.raises(ProblemFileError, match="unknown key"):
        Scenario.from_dict({"followerz": []})


def test_random_initial_states_without_scenario(hom):
    p = h2lmi.HomogeneousProblem(hom.agent, hom.graph)
    r = design(p, "riccati")
    tr = simulate(p, r.F, r.G, seed=5, t_final=2, noise=False)
    assert tr.state.shape == (201, 45) and np.any(tr.state[0] != 0)


def test_simulate_cli(capsys, tmp_path):
    from h2lmi.cli import main
    assert main(["simulate", "paper-heterogeneous", "--method", "qin2018", "--json",
                 "--t-final", "10", "--figures", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["containment"]["converged"] is True
    assert doc["with_noise"]["noise_amplitude"] == 2
    assert len(list(tmp_path.glob("*.png"))) == 4
    assert len(list(tmp_path.glob("*.pdf"))) == 4
    assert main(["simulate", "--no-noise", "--t-final", "5"]) == 0
    out = capsys.readouterr().out
    assert "without noise" in out and "with noise" not in out
    assert main(["simulate", "--sample-time", "-1"]) == 2


def test_monte_carlo_is_the_same_with_two_workers(hom):
    """Samples are independent: two processes give the same numbers, in
    the same order, as one."""
    from h2lmi.studies.figures import monte_carlo
    one = monte_carlo(hom, samples=3, seed=4, methods=["riccati", "li2017"])
    two = monte_carlo(hom, samples=3, seed=4, methods=["riccati", "li2017"],
                      workers=2)
    np.testing.assert_array_equal(one.lower_bound, two.lower_bound)
    for m in one.norms:
        np.testing.assert_array_equal(one.norms[m], two.norms[m])
    assert len(set(one.norms["riccati"])) == 3     # three different samples
