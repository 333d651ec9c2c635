"""Time-domain simulation of leaders, followers and protocol states.

The closed loop of each protocol is assembled in the original coordinates
(follower states, protocol states, leader states) and integrated exactly
for piecewise-constant noise: with sample time ``h`` the zero-order-hold
discretisation ``[Phi, Gam] = expm([[A, E], [0, 0]] h)`` gives
``s_{k+1} = Phi s_k + Gam d_k`` with no integration error. Without noise
the same recursion gives the containment transient, and the distance of
every follower's state (homogeneous) or output (heterogeneous) to the
leaders' convex hull is computed exactly by projecting onto every face of
the hull (:func:`hull_distance`).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
import scipy.linalg as sla

from .._validation import gains, positive_scalar, problem_kind, random_generator
from ..errors import NumericalError, ParameterError, ShapeError
from ..linalg.checks import decided_unstable
from ..model.scenario import Scenario
from ..protocols import get_protocol

__all__ = ["Scenario", "Trajectory", "closed_loop", "simulate", "hull_distance",
           "default_t_final", "CONTAINMENT_TOLERANCE"]

#: Containment is "reached" when the largest distance of a follower to the
#: leaders' convex hull at the final time is at most this fraction of the
#: largest distance at t = 0 (noise-free run).
CONTAINMENT_TOLERANCE = 1e-2
#: The default horizon is this many time constants of the slowest
#: closed-loop mode (e^-10 = 4.5e-5, well below CONTAINMENT_TOLERANCE).
TIME_CONSTANTS = 10.0


def closed_loop(problem, F, G, *, protocol="paper", E=None):
    """The protocol's closed loop in original coordinates
    (``Protocol.closed_loop``): states
    ``(x_f, w_f, x_l)`` (homogeneous) or ``(x_f, w_f, v_f, x_l)``
    (heterogeneous), outputs ``z_f``, ``z_l`` and ``eps``; ``E`` replaces
    the disturbance matrix."""
    return get_protocol(protocol, problem_kind(problem, "closed_loop")).closed_loop(
        problem, F, G, E)


def default_t_final(loop, sample_time, *, max_steps=10**6):
    """A horizon that fits the slowest closed-loop mode: ``TIME_CONSTANTS /
    sigma`` rounded up to 1, 2 or 5 times a power of ten, where ``-sigma``
    is the largest real part of an eigenvalue of the loop without the
    leaders' block (the containment-error dynamics). At most ``max_steps``
    samples; 20 when the loop is not stable.

    Parameters
    ----------
    loop : ClosedLoop
    sample_time : float
    """
    keep = np.ones(loop.A.shape[0], bool)
    keep[loop.blocks["x_l"]] = False
    A = loop.A[np.ix_(keep, keep)]
    sigma = -float(np.linalg.eigvals(A).real.max()) if A.size else 0.0
    if not sigma > 0:
        return 20.0
    T = TIME_CONSTANTS / sigma
    e = 10.0 ** np.floor(np.log10(T))
    T = next(k * e for k in (1, 2, 5, 10) if k * e >= T * (1 - 1e-12))
    return float(min(T, max_steps * sample_time))


def _zoh(A, E, h):
    n, q = E.shape
    Mx = np.zeros((n + q, n + q))
    Mx[:n, :n] = A * h
    Mx[:n, n:] = E * h
    Phi = sla.expm(Mx)
    return Phi[:n, :n], Phi[:n, n:]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A simulated trajectory.

    Attributes
    ----------
    t : (T,) array
    state : (T, N) array
        The closed-loop state; :meth:`block` extracts named parts.
    outputs : dict
        ``z_f`` (T, M, p), ``z_l`` (T, K, p), ``eps`` (T, M, p).
    hull_distance : (S, M) array
        Distance of each follower's state (homogeneous) or output
        (heterogeneous) to the leaders' convex hull at ``hull_times``.
    hull_times : (S,) array
    noise : (T - 1, q) array or None
        The piecewise-constant disturbance applied.
    kind : str
    noise_amplitude : float
    """

    t: np.ndarray
    state: np.ndarray
    loop: object
    outputs: dict
    hull_distance: np.ndarray
    hull_times: np.ndarray
    noise: np.ndarray | None
    kind: str
    noise_amplitude: float = 0.0

    def block(self, name):
        """State block ``x_f``, ``w_f``, ``v_f`` or ``x_l`` as (T, count, dim)."""
        s = self.state[:, self.loop.blocks[name]]
        count = self.loop.n_leaders if name == "x_l" else self.loop.n_followers
        if self.kind == "heterogeneous" and name in ("x_f", "w_f"):
            return s  # followers have different state dimensions
        return s.reshape(len(self.t), count, -1)

    @property
    def final_hull_distance(self):
        """Largest distance to the convex hull at the final time."""
        return float(self.hull_distance[-1].max())


def hull_distance(points, x):
    """Euclidean distance of each row of ``x`` to the convex hull of the rows
    of ``points``, exactly: the minimum over every face (subset of points)
    of the projection onto its affine hull, kept when the barycentric
    coordinates are non-negative.

    Parameters
    ----------
    points : (K, d) array
    x : (M, d) array

    Returns
    -------
    (M,) array
    """
    V = np.asarray(points, float)
    X = np.atleast_2d(np.asarray(x, float))
    K = V.shape[0]
    if K > 12:
        raise ParameterError("hull_distance enumerates faces; use at most 12 leaders")
    best = np.full(X.shape[0], np.inf)
    for k in range(1, K + 1):
        for S in combinations(range(K), k):
            v0 = V[S[0]]
            if k == 1:
                best = np.minimum(best, np.linalg.norm(X - v0, axis=1))
                continue
            D = (V[list(S[1:])] - v0).T  # d x (k-1)
            beta, *_ = np.linalg.lstsq(D, (X - v0).T, rcond=None)
            alpha0 = 1 - beta.sum(axis=0)
            ok = (beta >= -1e-12).all(axis=0) & (alpha0 >= -1e-12)
            proj = v0[:, None] + D @ beta
            dist = np.linalg.norm(X.T - proj, axis=0)
            best = np.where(ok, np.minimum(best, dist), best)
    return best


def _initial_state(problem, loop, scenario, rng):
    M, K = loop.n_followers, loop.n_leaders
    N = loop.A.shape[0]
    s0 = np.zeros(N)
    if problem.kind == "homogeneous":
        n = problem.agent.n
        xf = (np.concatenate(scenario.followers) if scenario.followers is not None
              else rng.uniform(-10, 10, M * n))
        xl = (np.asarray(scenario.leaders, float).ravel()
              if scenario.leaders is not None else rng.uniform(-10, 10, K * n))
        w = (np.concatenate(scenario.observer) if scenario.observer is not None
             else np.zeros(M * n))
        parts = {"x_f": xf, "w_f": w, "x_l": xl}
    else:
        nx = sum(f.n for f in problem.followers)
        nl = problem.leader.dim
        xf = (np.concatenate(scenario.followers) if scenario.followers is not None
              else rng.uniform(-3, 3, nx))
        xl = (np.asarray(scenario.leaders, float).ravel()
              if scenario.leaders is not None else rng.uniform(-3, 3, K * nl))
        w = (np.concatenate(scenario.observer) if scenario.observer is not None
             else np.zeros(nx))
        v = (np.asarray(scenario.reference, float).ravel()
             if scenario.reference is not None else np.zeros(M * nl))
        parts = {"x_f": xf, "w_f": w, "v_f": v, "x_l": xl}
    for name, val in parts.items():
        sl = loop.blocks[name]
        if val.size != sl.stop - sl.start:
            raise ShapeError(f"simulation: initial {name} has {val.size} entries, "
                             f"the closed loop needs {sl.stop - sl.start}")
        s0[sl] = val
    return s0


def simulate(problem, F, G, *, protocol="paper", scenario=None, noise=True,
             t_final=None, sample_time=None, noise_amplitude=None, seed=0,
             hull_samples=201, allow_unstable=False):
    """Simulate the closed loop exactly for piecewise-constant noise.

    Parameters
    ----------
    problem : HomogeneousProblem or HeterogeneousProblem
    F, G : gains (``protocol="li2017"``: ``K`` and ``c L``)
    protocol : {"paper", "li2017"}
    scenario : Scenario, optional
        Default: the problem's own scenario (``problem.scenario``), else
        random initial states drawn with ``seed``.
    noise : bool
        Apply white noise (uniform in ``[-a, a]``, held over each sample).
    t_final, sample_time, noise_amplitude : float, optional
        Override the scenario's values. Without ``t_final`` here or in the
        scenario the horizon fits the slowest closed-loop mode
        (:func:`default_t_final`).
    seed : int
        Seed of the initial states (when not given) and of the noise.
    hull_samples : int
        Number of time samples at which the hull distance is computed.
    allow_unstable : bool
        Simulate gains that do not stabilize the error system too (to show
        the divergence; give a ``t_final``). By default they are refused.

    Returns
    -------
    Trajectory

    Raises
    ------
    ShapeError, NonFiniteError
        Gains of the wrong number, shape or type.
    NumericalError
        The gains do not stabilize the error system (its trajectories would
        diverge; unless ``allow_unstable``), its stability cannot be decided
        in double precision, or the trajectory overflows.
    """
    problem_kind(problem, "simulate")
    F, G = gains(problem, F, G)
    Ao = get_protocol(protocol, problem.kind).error_system(problem, F, G)[0]
    if (bad := decided_unstable(Ao, "simulate")) is not None and not allow_unstable:
        raise NumericalError(f"simulate: the gains do not stabilize the error "
                             f"system (spectral abscissa {bad[1]:.3g}): its "
                             f"trajectories diverge; simulate needs stabilizing "
                             f"gains")
    scenario = scenario or getattr(problem, "scenario", None) or Scenario()
    def pick(value, default):
        return default if value is None else value
    h = positive_scalar("sample_time", pick(sample_time, scenario.sample_time))
    loop = closed_loop(problem, F, G, protocol=protocol, E=scenario.E)
    T = pick(t_final, scenario.t_final)
    T = default_t_final(loop, h) if T is None else positive_scalar("t_final", T)
    amp = pick(noise_amplitude, scenario.noise_amplitude)
    amp = positive_scalar("noise_amplitude", amp, allow_zero=True)
    steps = int(round(T / h))
    if steps < 1 or steps > 10_000_000:
        raise ParameterError(f"t_final / sample_time = {T / h:.3g} samples is out "
                             f"of range")
    rng = random_generator(seed)
    s = _initial_state(problem, loop, scenario, rng)
    Phi, Gam = _zoh(loop.A, loop.E, h)
    q = loop.E.shape[1]
    d = (rng.uniform(-amp, amp, (steps, q)) if noise and amp > 0
         else np.zeros((steps, q)))
    traj = np.empty((steps + 1, s.size))
    traj[0] = s
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(steps):
            s = Phi @ s + Gam @ d[k]
            traj[k + 1] = s
    if not np.all(np.isfinite(traj)):
        raise NumericalError(f"simulate: the trajectory overflows before "
                             f"t = {T:.3g} (the closed loop diverges); give a "
                             f"shorter t_final")
    t = np.arange(steps + 1) * h
    M, K = loop.n_followers, loop.n_leaders
    outs = {}
    for name, Cm in loop.outputs.items():
        outs[name] = (traj @ Cm.T).reshape(len(t), K if name == "z_l" else M, -1)
    idx = np.unique(np.linspace(0, steps, min(hull_samples, steps + 1)).astype(int))
    if problem.kind == "homogeneous":
        n = problem.agent.n
        xf = traj[:, loop.blocks["x_f"]].reshape(len(t), M, n)
        xl = traj[:, loop.blocks["x_l"]].reshape(len(t), K, n)
        dist = np.array([hull_distance(xl[k], xf[k]) for k in idx])
    else:
        dist = np.array([hull_distance(outs["z_l"][k], outs["z_f"][k]) for k in idx])
    return Trajectory(t, traj, loop, outs, dist, t[idx], d if noise else None,
                      problem.kind, amp if noise else 0.0)
