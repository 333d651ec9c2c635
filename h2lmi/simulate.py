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

from ._validation import as_matrix, positive_scalar, random_generator
from .errors import GraphError, ParameterError, ShapeError

__all__ = ["Scenario", "Trajectory", "closed_loop", "simulate", "hull_distance"]


@dataclass(frozen=True, eq=False)
class Scenario:
    """Initial states and noise for a simulation (all optional).

    Attributes
    ----------
    followers : list of arrays
        ``x_i(0)`` per follower (default: random with the simulation's seed).
    leaders : (K, n_l) array
        ``x_l(0)`` per leader (default: random).
    observer : list of arrays
        ``w_i(0)`` (default zero).
    reference : (M, n_l) array
        ``v_i(0)`` of the heterogeneous protocol (default zero).
    E : array or list of arrays, optional
        Disturbance matrix of the scenario, replacing the problem's (the
        paper's simulations use their own ``E``).
    noise_amplitude : float
        White noise uniform in ``[-a, a]``, piecewise constant per sample.
    t_final, sample_time : float
    """

    followers: tuple = None
    leaders: np.ndarray = None
    observer: tuple = None
    reference: np.ndarray = None
    E: object = None
    noise_amplitude: float = 1.0
    t_final: float = 20.0
    sample_time: float = 0.01

    @classmethod
    def from_dict(cls, d):
        """From the ``"simulation"`` table of a problem file."""
        from .errors import ProblemFileError
        allowed = {"followers", "leaders", "observer", "reference", "E",
                   "noise_amplitude", "t_final", "sample_time"}
        unknown = sorted(set(d) - allowed)
        if unknown:
            raise ProblemFileError(f"simulation: unknown key(s) {', '.join(unknown)} "
                                   f"(allowed: {', '.join(sorted(allowed))})")
        kw = {}
        for k in ("followers", "observer"):
            if k in d:
                kw[k] = tuple(np.asarray(as_matrix(f"simulation: {k}", [row]))[0]
                              for row in d[k])
        for k in ("leaders", "reference"):
            if k in d:
                kw[k] = as_matrix(f"simulation: {k}", d[k])
        if "E" in d:
            E = d["E"]
            nested = (isinstance(E, list) and E and isinstance(E[0], list) and E[0]
                      and isinstance(E[0][0], list))
            kw["E"] = (tuple(as_matrix(f"simulation: E[{i}]", e)
                             for i, e in enumerate(E))
                       if nested else as_matrix("simulation: E", E))
        for k in ("noise_amplitude", "t_final", "sample_time"):
            if k in d:
                kw[k] = positive_scalar(f"simulation: {k}", d[k],
                                        allow_zero=k == "noise_amplitude")
        return cls(**kw)

    def to_dict(self):
        """Schema representation."""
        out = {}
        for k in ("followers", "observer"):
            if getattr(self, k) is not None:
                out[k] = [np.asarray(x).tolist() for x in getattr(self, k)]
        for k in ("leaders", "reference"):
            if getattr(self, k) is not None:
                out[k] = np.asarray(getattr(self, k)).tolist()
        if self.E is not None:
            out["E"] = ([np.asarray(e).tolist() for e in self.E]
                        if isinstance(self.E, tuple) else np.asarray(self.E).tolist())
        out.update(noise_amplitude=self.noise_amplitude, t_final=self.t_final,
                   sample_time=self.sample_time)
        return out


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """``s' = A s + E d`` with named slices of ``s`` and output maps."""

    A: np.ndarray
    E: np.ndarray
    blocks: dict        # name -> slice of the state
    outputs: dict       # name -> matrix acting on s (no feedthrough from d)
    n_followers: int
    n_leaders: int


def _require_leaders(problem):
    if problem.graph.L2 is None:
        raise GraphError("simulation needs the leader block L2 of the Laplacian "
                         "(give the graph as a Laplacian, adjacency or edge list)")


def closed_loop(problem, F, G, *, protocol="paper", E=None):
    """The closed loop in original coordinates.

    Homogeneous, ``protocol="paper"``: states ``(x_f, w_f, x_l)`` of
    (containment_followersdynamic), (containment_dynamicprotocol_compact)
    and the leaders; ``protocol="li2017"``: ``(x_f, v_f, x_l)`` with
    ``F = K``, ``G = c L``. Heterogeneous: ``(x_f, w_f, v_f, x_l)`` of
    (hcompact_systems) and (heter_dynamicprotocol_compact). Outputs
    ``z_f``, ``z_l`` and ``eps``; ``E`` replaces the disturbance matrix.
    """
    _require_leaders(problem)
    g = problem.graph
    L1, L2 = g.L1_dense(), g.L2.toarray()
    M, K = g.n_followers, g.n_leaders
    kron = np.kron
    if problem.kind == "homogeneous":
        a = problem.agent
        A, B, C1, D1, C2, D2 = a.A, a.B, a.C1, a.D1, a.C2, a.D2
        Ed = a.E if E is None else as_matrix("E", E, rows=a.n, cols=a.q)
        n = a.n
        F, G = np.asarray(F, float), np.asarray(G, float)
        IM, IK = np.eye(M), np.eye(K)
        Z = np.zeros
        if protocol == "paper":
            Aw = kron(IM, A + G @ C1) + kron(L1, B @ F)
            Acl = np.block([
                [kron(IM, A), kron(IM, B @ F), Z((M * n, K * n))],
                [-kron(L1, G @ C1), Aw, -kron(L2, G @ C1)],
                [Z((K * n, 2 * M * n)), kron(IK, A)]])
            Ecl = np.vstack([kron(IM, Ed), -kron(L1, G @ D1),
                             Z((K * n, M * Ed.shape[1]))])
            Dz = kron(IM, D2 @ F)
        elif protocol == "li2017":
            Kg, cL = F, G
            Av = kron(IM, A + B @ Kg) + kron(L1, cL @ C1)
            Acl = np.block([
                [kron(IM, A), kron(IM, B @ Kg), Z((M * n, K * n))],
                [-kron(L1, cL @ C1), Av, -kron(L2, cL @ C1)],
                [Z((K * n, 2 * M * n)), kron(IK, A)]])
            Ecl = np.vstack([kron(IM, Ed), -kron(L1, cL @ D1),
                             Z((K * n, M * Ed.shape[1]))])
            Dz = kron(IM, D2 @ Kg)
        else:
            raise ValueError(f"unknown protocol {protocol!r}")
        N = 2 * M * n + K * n
        zf = np.zeros((M * a.p, N))
        zf[:, :M * n] = kron(IM, C2)
        zf[:, M * n:2 * M * n] = Dz
        zl = np.zeros((K * a.p, N))
        zl[:, 2 * M * n:] = kron(IK, C2)
        blocks = {"x_f": slice(0, M * n), "w_f": slice(M * n, 2 * M * n),
                  "x_l": slice(2 * M * n, N)}
        p = a.p
    else:
        if protocol != "paper":
            raise ValueError("heterogeneous problems use the paper's protocol")
        fol = problem.followers
        S, R = problem.leader.S, problem.leader.R
        nl, p = S.shape[0], R.shape[0]
        bd = lambda mats: sla.block_diag(*mats)  # noqa: E731
        st = problem.stacked()
        A, B, C1, D1, C2, D2, Pi, Gam = (st[k] for k in (
            "A", "B", "C1", "D1", "C2", "D2", "Pi", "Gamma"))
        if E is None:
            Ed = st["E"]
        else:
            Es = E if isinstance(E, (tuple, list)) else (E,) * M
            Ed = bd([as_matrix(f"E[{i}]", e, rows=f.n, cols=f.q) for i, (e, f) in
                     enumerate(zip(Es, fol))])
        Fb = bd([np.asarray(f, float) for f in F])
        Gb = bd([np.asarray(x, float) for x in G])
        nx, nv = A.shape[0], M * nl
        IM, IK = np.eye(M), np.eye(K)
        Z = np.zeros
        # u = F w + (Gamma - F Pi) v
        Bu_w, Bu_v = B @ Fb, B @ (Gam - Fb @ Pi)
        Acl = np.block([
            [A, Bu_w, Bu_v, Z((nx, K * nl))],
            [-Gb @ C1, A + Bu_w + Gb @ C1, Bu_v, Z((nx, K * nl))],
            [Z((nv, 2 * nx)), kron(IM, S) - kron(L1, np.eye(nl)),
             -kron(L2, np.eye(nl))],
            [Z((K * nl, 2 * nx + nv)), kron(IK, S)]])
        Ecl = np.vstack([Ed, -Gb @ D1, Z((nv + K * nl, Ed.shape[1]))])
        N = Acl.shape[0]
        zf = np.hstack([C2, D2 @ Fb, D2 @ (Gam - Fb @ Pi), Z((M * p, K * nl))])
        zl = np.hstack([Z((K * p, 2 * nx + nv)), kron(IK, R)])
        blocks = {"x_f": slice(0, nx), "w_f": slice(nx, 2 * nx),
                  "v_f": slice(2 * nx, 2 * nx + nv), "x_l": slice(2 * nx + nv, N)}
    eps = np.kron(L1, np.eye(p)) @ zf + np.kron(L2, np.eye(p)) @ zl
    return ClosedLoop(Acl, Ecl, blocks, {"z_f": zf, "z_l": zl, "eps": eps}, M, K)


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
             hull_samples=201):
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
        Override the scenario's values.
    seed : int
        Seed of the initial states (when not given) and of the noise.
    hull_samples : int
        Number of time samples at which the hull distance is computed.

    Returns
    -------
    Trajectory
    """
    scenario = scenario or getattr(problem, "scenario", None) or Scenario()
    def pick(value, default):
        return default if value is None else value
    T = positive_scalar("t_final", pick(t_final, scenario.t_final))
    h = positive_scalar("sample_time", pick(sample_time, scenario.sample_time))
    amp = pick(noise_amplitude, scenario.noise_amplitude)
    amp = positive_scalar("noise_amplitude", amp, allow_zero=True)
    steps = int(round(T / h))
    if steps < 1 or steps > 10_000_000:
        raise ParameterError(f"t_final / sample_time = {T / h:.3g} samples is out "
                             f"of range")
    loop = closed_loop(problem, F, G, protocol=protocol, E=scenario.E)
    rng = random_generator(seed)
    s = _initial_state(problem, loop, scenario, rng)
    Phi, Gam = _zoh(loop.A, loop.E, h)
    q = loop.E.shape[1]
    d = (rng.uniform(-amp, amp, (steps, q)) if noise and amp > 0
         else np.zeros((steps, q)))
    traj = np.empty((steps + 1, s.size))
    traj[0] = s
    for k in range(steps):
        s = Phi @ s + Gam @ d[k]
        traj[k + 1] = s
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
