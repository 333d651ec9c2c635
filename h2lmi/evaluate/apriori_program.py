"""The control part of a mode-dependent certificate: the semidefinite program
in ``P_0..P_d`` and the Gram matrices of the Lukacs forms, solved in balanced
coordinates, and its re-verification in floating point (the filter part in
``Qt``: :mod:`h2lmi.evaluate.apriori_filter`)."""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ..errors import CertificateError, SolverError
from ..linalg.checks import (
    Check,
    sym,
)
from ..linalg.conic import (
    ConicProblem,
    lyapunov_map,
    psd_scaling,
    solve_conic,
    sym_from_triu,
    triu_count,
    triu_vector,
)
from .lukacs import (
    gram_coefficient_rows,
    grid_minimum,
    project_grams,
    prove_positive,
)
from .mode_family import GRID_POINTS, _pi_polynomial, mode_polynomial

_EPS = np.finfo(float).eps

__all__ = ["certificate_program", "STAGNATION", "FLOOR_ATTEMPTS", "FIRST_FLOOR",
           "FIRST_FLOOR_SCS", "BALANCE_POINTS"]


#: A floor raise that leaves the proof's residual / eigenvalue ratio above
#: this fraction of the previous one ends the attempts at that degree.
STAGNATION = 0.8


#: Solves per certificate: the Gram matrices' floor starts at ``FIRST_FLOOR``
#: times ``rel_margin`` times the scale of the mode inequality and grows ten
#: times after a solver failure or, after a failed proof, to four times what
#: the proof lacked (a larger floor leaves room for the
#: rounding and change-of-coordinates margins at a small cost in the bound).
FLOOR_ATTEMPTS = 4


#: The first floor, in units of ``rel_margin`` times that scale (1e-10 of
#: the scale with the default ``rel_margin``). The floor is what the bound
#: pays for: the mode polynomial is ``t^k`` times the inequality, so a floor
#: uniform on ``[a, 1]`` asks ``a^-k`` times more slack at ``l_1`` than at
#: ``l_M``, so a small first floor gives much tighter bounds without more
#: failed proofs (benchmarks/apriori_scaling.py; the proof's own margins are
#: separate: :func:`~h2lmi.evaluate.lukacs.prove_positive`).
FIRST_FLOOR = 1e-3


#: The first floor for SCS, a first-order solver whose solutions are not
#: accurate enough for the interior-point floor (benchmarks/lmi_scaling.py's
#: solver comparison).
FIRST_FLOOR_SCS = 1.0


#: Modes whose Gramians define the balanced coordinates of the certificate's
#: program (:func:`_balance`). The mode at ``l_M`` alone left the Gramians
#: at ``l_1`` badly conditioned on spread spectra with high gains, where
#: solves failed or verified nothing (benchmarks/apriori_scaling.py).
BALANCE_POINTS = 9


def _balance(fam, lam_min, lam_max, points=BALANCE_POINTS):
    """A state transformation ``T`` making the certificate's matrices well
    scaled on the whole interval: the Lyapunov solutions of the modes at
    ``points`` geometrically spaced ``l`` in ``[l_1, l_M]`` (``points = 1``:
    ``l_M`` only) for the output weight and for ``Min`` (dual), each
    normalised to norm 1 and summed, then balanced as in
    :meth:`h2lmi.methods.formulation.AgentView.balanced`. Identity when that
    fails."""
    n = fam.n
    modes = np.geomspace(lam_min, lam_max, points) if points > 1 else [lam_max]
    try:
        P1, X1 = np.zeros((n, n)), np.zeros((n, n))
        for lam in modes:
            Ac = fam.A0 + lam * fam.A1
            W = fam.W0 + fam.Wm2 / lam**2
            Pl = sym(sla.solve_continuous_lyapunov(
                Ac.T, -(W + 1e-12 * max(np.trace(W), 1e-300) * np.eye(n))))
            Xl = sym(sla.solve_continuous_lyapunov(
                Ac, -(fam.Min + 1e-12 * max(np.trace(fam.Min), 1e-300) * np.eye(n))))
            P1 += Pl / np.linalg.norm(Pl, 2)
            X1 += Xl / np.linalg.norm(Xl, 2)
        L = np.linalg.cholesky(X1)
        mu, V = np.linalg.eigh(sym(L.T @ P1 @ L))
        if mu[0] <= 0 or not np.all(np.isfinite(mu)):
            raise np.linalg.LinAlgError
        T = L @ V * mu ** -0.25
        Ti = np.linalg.inv(T)
        if not np.all(np.isfinite(Ti)) or np.linalg.cond(T) > 1e10:
            raise np.linalg.LinAlgError
        return T, Ti
    except (np.linalg.LinAlgError, ValueError):
        return np.eye(n), np.eye(n)


def _transform_errors(fam, T, Ti):
    """Bounds on how far the computed balanced family ``fam.transformed(T,
    Ti)`` is from the exact transform with ``S = Ti^-1`` (the exact inverse
    of the computed ``Ti``, so ``P = Ti^T Pt Ti`` is the certificate):
    ``Ti A S`` versus ``fl(Ti A T)``, ``(Wf S)^T (Wf S)`` versus the weight
    formed from ``fl(Wf T)``, and the rounding of ``fl(Ti Minf)``.

    With ``e = ||Ti T - I||`` (plus its rounding), ``X S - X T = X S (I - Ti
    T)`` is at most ``||X T|| e / (1 - e)``: relative to the *balanced*
    matrices, which stay small even when ``T`` is ill-conditioned. Returns
    ``(dA0, dA1, dW0, dWm2, dMin)`` (2-norms) or ``None`` when ``e >= 1/2``."""
    n = fam.n
    E = Ti @ T - np.eye(n)
    e = np.linalg.norm(E, 2) + 4 * n * _EPS * np.linalg.norm(np.abs(Ti) @ np.abs(T), 2)
    if not e < 0.5:
        return None
    r = e / (1 - e)
    g = 4 * (n + 2) * _EPS

    def sim(X):       # || Ti X S - fl(Ti X T) ||
        XT = Ti @ X @ T
        return (np.linalg.norm(XT, 2) * r
                + g * np.linalg.norm(np.abs(Ti) @ np.abs(X) @ np.abs(T), 2))

    def weight(Wf):   # || (Wf S)^T (Wf S) - fl(Wf T)^T fl(Wf T) ||
        WT = Wf @ T
        d = np.linalg.norm(WT, 2) * r + g * np.linalg.norm(np.abs(Wf) @ np.abs(T), 2)
        return (2 * np.linalg.norm(WT, 2) + d) * d + g * np.linalg.norm(WT, 2) ** 2

    def dual(Mf):     # rounding of fl(Ti Mf) in Min = (Ti Mf)(Ti Mf)^T
        MT = Ti @ Mf
        d = g * np.linalg.norm(np.abs(Ti) @ np.abs(Mf), 2)
        return (2 * np.linalg.norm(MT, 2) + d) * d + g * np.linalg.norm(MT, 2) ** 2
    return (sim(fam.A0), sim(fam.A1), weight(fam.W0f), weight(fam.Wm2f),
            dual(fam.Minf))


def certificate_program(family, lam_max, low, degree, moments, filter_terms,
                        objective_scale, gram_floor):
    """The conic program of the control part for one Gram floor.

    Variables: ``Pt_0..Pt_d`` (multiplying ``t^-j``, ``t = l / l_M``), the
    Gram matrices of the mode inequality's Lukacs form (degree ``D = max(d,
    2) + 1`` on ``[low, 1]``) and of ``t^d P(t)``'s (degree ``d``), and the
    objective ``tau``. Equalities: the upper triangles of every coefficient
    of :func:`mode_polynomial` and of ``t^d P(t)`` equal their Lukacs forms;
    inequalities ``tau >= (sum_j mu_{4-j} tr(Min Pt_j) + q / l_M^4) / s``
    per graph; cones ``Z - gram_floor I >= 0`` for every Gram matrix.

    Parameters
    ----------
    family : ModeFamily
        The mode systems (in the program's balanced coordinates).
    lam_max : float
        ``l_M``, the upper end of the spectrum enclosure (``t = l / l_M``).
    low : float
        ``l_1 / l_M``: the interval is ``[low, 1]`` in ``t``.
    degree : int
        ``d``, the degree of ``P`` in ``1 / t``.
    moments : sequence of (5,) arrays
        Per graph, the moments ``mu_k = tr(L1^k) / l_M^k``, ``k = 0..4``.
    filter_terms : sequence of float
        Per graph, ``q = tr(L1^2) tr(C2 Qt C2^T)`` (the filter part's share).
    objective_scale : float
        ``s``, dividing the objective (the reduction's value at the start).
    gram_floor : float
        The Gram matrices' floor.

    Returns
    -------
    problem : ConicProblem
    unpack : callable
        ``(x, s) -> (Pts, grams, grams_pi)`` as symmetric matrices, from the
        solver's point ``x`` and cone point ``s``.
    """
    n, nt = family.n, triu_count(family.n)
    k = max(degree, 2)
    sizes, rows = gram_coefficient_rows(n, k + 1, low, 1.0)
    sizes2, rows2 = gram_coefficient_rows(n, degree, low, 1.0)
    offP = [j * nt for j in range(degree + 1)]
    offZ = list((degree + 1) * nt + np.cumsum([0] + [triu_count(m) for m in
                                                sizes + sizes2])[:-1])
    ntau = (degree + 1) * nt + sum(triu_count(m) for m in sizes + sizes2)
    b = _Rows(n, offZ)
    _polynomial_identities(b, family, lam_max, degree, k, offP, rows, rows2,
                           len(sizes))
    n_zero = b.row
    _objective_rows(b, family, degree, moments, filter_terms, objective_scale,
                    lam_max, offP, ntau)
    _gram_floors(b, offZ, sizes + sizes2, gram_floor)
    A = sp.csc_matrix((np.concatenate(b.vv), (np.concatenate(b.rr),
                                              np.concatenate(b.cc))),
                      shape=(b.row, ntau + 1))
    q = np.zeros(ntau + 1)
    q[ntau] = 1.0
    problem = ConicProblem(q, A, np.concatenate(b.rhs), n_zero, len(moments),
                           tuple(sizes + sizes2))

    def unpack(x, s):
        """``(Pts, grams, grams_pi)`` from the solver's point: the Gram
        matrices from the cone point ``s`` (positive semidefinite up to
        rounding; the equations' residual is what the proof bounds)."""
        Ps = [sym_from_triu(x[o:o + nt], n) for o in offP]
        Zs, r = [], n_zero + len(moments)
        for m in sizes + sizes2:
            t = triu_count(m)
            Zs.append(gram_floor * np.eye(m)
                      + sym_from_triu(s[r:r + t] / psd_scaling(m), m))
            r += t
        return Ps, Zs[:len(sizes)], Zs[len(sizes):]
    return problem, unpack


class _Rows:
    """The sparse triplets and right-hand side of a conic program, filled
    row block by row block (:func:`certificate_program`)."""

    def __init__(self, n, offZ):
        self.rr, self.cc, self.vv, self.rhs = [], [], [], []
        self.row, self.nt, self.offZ = 0, triu_count(n), offZ
        # equations between symmetric matrices, off-diagonal rows times
        # sqrt 2 (the residual's Frobenius norm, as Clarabel's cones measure it)
        self.w = psd_scaling(n)

    def identity(self, lin, grams, goff, b):
        """One matrix equation ``sum lin = sum grams + b`` on upper triangles:
        ``lin`` are ``(column offset, map)`` pairs, ``grams`` the Lukacs
        coefficient rows of Gram matrices ``goff + g``."""
        w, row = self.w, self.row
        for off, Mx in lin:
            i, j = np.nonzero(Mx)
            self.rr.append(row + i)
            self.cc.append(off + j)
            self.vv.append(w[i] * Mx[i, j])
        for g, r, c, factor in grams:
            self.rr.append(row + r)
            self.cc.append(self.offZ[goff + g] + c)
            self.vv.append(-factor * w[r])
        self.rhs.append(w * b)
        self.row += self.nt


def _polynomial_identities(b, fam, lam_max, d, k, offP, rows, rows2, n_mode_grams):
    """The equalities: each coefficient ``p`` of the mode polynomial (the
    Lyapunov terms of ``Pt_{d-q}``, ``p = q + k - d`` with ``A0`` and ``p + 1``
    with ``l_M A1``, minus the constant weights) equals its Lukacs form, and
    so does each coefficient of ``t^d P(t) = sum_p Pt_{d-p} t^p``."""
    nt = b.nt
    LA, LK = -lyapunov_map(fam.A0), -lyapunov_map(lam_max * fam.A1)
    lin = [[] for _ in range(k + 2)]
    for q in range(d + 1):
        lin[q + k - d].append((offP[d - q], LA))
        lin[q + k - d + 1].append((offP[d - q], LK))
    const = [np.zeros(nt) for _ in range(k + 2)]
    const[k - 2] = const[k - 2] + triu_vector(fam.Wm2) / lam_max**2
    const[k] = const[k] + triu_vector(fam.W0)
    for p in range(k + 2):
        if lin[p] or rows[p] or np.any(const[p]):
            b.identity(lin[p], rows[p], 0, const[p])
    eye = np.eye(nt)
    for p in range(d + 1):
        b.identity([(offP[d - p], eye)], rows2[p], n_mode_grams, np.zeros(nt))


def _objective_rows(b, fam, d, mus, qterm, onorm, lam_max, offP, ntau):
    """``tau >= (sum_j mu_{4-j} tr(Min Pt_j) + qterm / l_M^4) / onorm``, one
    row per graph."""
    nt = b.nt
    wmin = triu_vector(fam.Min * (2 - np.eye(fam.n)))   # tr(Min P) on triangles
    for mu, qt in zip(mus, qterm):
        for j in range(d + 1):
            b.rr.append(np.full(nt, b.row))
            b.cc.append(offP[j] + np.arange(nt))
            b.vv.append(mu[4 - j] * wmin / onorm)
        b.rr.append([b.row])
        b.cc.append([ntau])
        b.vv.append([-1.0])
        b.rhs.append([-qt / lam_max**4 / onorm])
        b.row += 1


def _gram_floors(b, offZ, sizes, floor):
    """The cones ``Z - floor I >= 0`` of every Gram matrix."""
    for off, m in zip(offZ, sizes):
        scale = psd_scaling(m)
        t = triu_count(m)
        b.rr.append(b.row + np.arange(t))
        b.cc.append(off + np.arange(t))
        b.vv.append(-scale)
        b.rhs.append(-floor * scale * triu_vector(np.eye(m)))
        b.row += t


def _control_part(fam, spectra, degree, q_filter, settings):
    """Solve for ``P_0..P_d`` of the family ``fam`` and verify; returns
    ``(Ps (original coordinates, powers of 1/l), gamma, per_graph, checks)``.

    The SDP is solved, and its solution verified, in balanced coordinates
    ``x = T xt`` (where the matrices are well scaled); the verification adds
    the error of the change of coordinates to its margins, so the
    certificate ``P_j = Ti^T Pt_j Ti`` holds for the original system."""
    l1 = min(s.lambda_min for s in spectra)
    lM = max(s.lambda_max for s in spectra)
    a = l1 / lM
    Ti, ft, errs = _balanced(fam, l1, lM)
    mus = [np.array(s.moments) / lM ** np.arange(5) for s in spectra]
    qterm = [s.moments[2] * q_filter for s in spectra]
    d = degree
    D = max(d, 2) + 1
    # normalise the objective by the reduction's value at the start scale
    scale = max(np.linalg.norm(ft.Wm2, 2) / lM**2 + np.linalg.norm(ft.W0, 2), 1e-300)
    onorm = max(float(np.trace(ft.Min)) * scale, 1e-300)
    last = None
    # how the certified eigenvalue bound mu follows the floor (odd degree:
    # (b - a) floor; even: floor)
    gain = {D: (1 - a) if D % 2 else 1.0, d: (1 - a) if d % 2 else 1.0}
    first = FIRST_FLOOR_SCS if settings.solver == "SCS" else FIRST_FLOOR
    value = first * settings.rel_margin * scale
    failures = 0
    ratio = np.inf      # residual / certified eigenvalue of the last proof
    for _ in range(FLOOR_ATTEMPTS):
        if failures > 2:
            break
        prob, unpack = certificate_program(ft, lM, a, d, mus, qterm, onorm, value)
        try:
            Pb, grams, grams2 = unpack(*solve_conic(
                prob, settings, f"a-priori certificate, degree {d}",
                max_iter=settings.certificate_max_iter))
        except SolverError as exc:
            # interior-point methods struggle when the floor leaves the
            # optimum nearly degenerate: retry with a larger floor
            last = str(exc)
            failures += 1
            value *= 10
            continue
        chk, gam, per = _verify_control(ft, Pb, grams, grams2, spectra, qterm,
                                        l1, lM, errs)
        if all(c.passed for c in chk):
            # the certificate in the original coordinates, powers of 1 / l
            Porig = [sym(Ti.T @ P @ Ti) * lM**j for j, P in enumerate(Pb)]
            return Porig, gam, per, chk
        last = ", ".join(f"{c.name} ({c.value:.3g} !< {c.threshold:.3g})"
                         for c in chk if not c.passed)
        c = chk[0]
        now = c.value / c.threshold if c.threshold > 0 else np.inf
        if np.isfinite(now) and now > STAGNATION * ratio:
            # a larger floor made the residual grow as much: the program is
            # feasible only with a vanishing floor (on the families spec no
            # such run ever verified at a later floor)
            break
        ratio = now
        # the floor the failed proofs needed, with room to spare
        need = max([value + (c.value - c.threshold) / gain[D if i == 0 else d]
                    for i, c in enumerate(chk[:2]) if not c.passed] + [0.0])
        value = max(8 * value, 4 * need) if np.isfinite(need) else 10 * value
    raise CertificateError(f"no verified P(l) of degree {d} ({last})")


def _balanced(fam, l1, lM):
    """``(Ti, family in balanced coordinates, its transform errors)``; the
    original coordinates when the balancing transform is unusable."""
    T, Ti = _balance(fam, l1, lM)
    errs = _transform_errors(fam, T, Ti)
    if errs is None:
        return np.eye(fam.n), fam, (0.0,) * 5
    return Ti, fam.transformed(T, Ti), errs


def _verify_control(fam, Pt, grams, grams_pi, spectra, qterm, l1, lM, errs):
    """Re-verify the control part from the returned ``Pt_j`` (multiplying
    ``t^-j``, ``t = l / l_M``, in the coordinates of ``fam``) and Gram
    matrices, with ``errs`` (:func:`_transform_errors`) the distance of
    ``fam`` from the exact transform of the original family; recompute
    gamma."""
    d = len(Pt) - 1
    k = max(d, 2)
    a = l1 / lM
    coeffs = mode_polynomial(fam, Pt, lM)
    dA0, dA1, dW0, dWm2, dMin = errs
    nA0, nK = np.linalg.norm(fam.A0, 2), lM * np.linalg.norm(fam.A1, 2)
    tsize = np.zeros(len(coeffs))
    pert = np.zeros(len(coeffs))
    for q in range(d + 1):
        nP = np.linalg.norm(Pt[d - q], 2)
        tsize[q + k - d] += 2 * nA0 * nP
        tsize[q + k - d + 1] += 2 * nK * nP
        pert[q + k - d] += 2 * dA0 * nP
        pert[q + k - d + 1] += 2 * lM * dA1 * nP
    pert[k - 2] += dWm2 / lM**2
    pert[k] += dW0
    grams = project_grams(coeffs, grams, a, 1.0)
    ok, mu, res = prove_positive(coeffs, grams, a, 1.0, terms=tsize,
                                 perturbation=pert)
    checks = [Check(f"mode inequality < 0 on [l_1, l_M] (degree {d}, {fam.kind})",
                    res, mu, ok,
                    "Lukacs form in balanced coordinates: value = residual of the "
                    "Gram identity + rounding margin + change-of-coordinates "
                    "error, threshold = certified smallest eigenvalue of the sum "
                    "of squares")]
    grams_pi = project_grams(_pi_polynomial(Pt), grams_pi, a, 1.0)
    ok2, mu2, res2 = prove_positive(_pi_polynomial(Pt), grams_pi, a, 1.0)
    checks.append(Check("P(l) > 0 on [l_1, l_M]", res2, mu2, ok2,
                        "Lukacs form, as above (a congruence keeps it)"))
    extra = []
    for s in spectra:
        if s.eigenvalues is not None:
            extra.extend((np.asarray(s.eigenvalues) / lM).tolist())
    g = grid_minimum(coeffs, a, 1.0, points=GRID_POINTS, extra=extra)
    checks.append(Check(f"mode inequality on a {GRID_POINTS}-point grid"
                        + (f" and at all {len(extra)} eigenvalues" if extra else ""),
                        -g, 0.0, g > -1e-12, "information: -min relative "
                                              "lambda_min (balanced coordinates)"))
    # tr(Min_orig P_orig) = tr(Ti Min Ti^T Pt): the rounding of the balanced Min
    # (dMin) enters each trace with the nuclear norm of Pt
    traces = [float(np.trace(fam.Min @ P)) * lM**j for j, P in enumerate(Pt)]
    tr_err = [dMin * float(np.abs(np.linalg.eigvalsh(P)).sum()) * lM**j
              for j, P in enumerate(Pt)]
    per = []
    for s, qt in zip(spectra, qterm):
        m = s.moments
        val = sum(m[4 - j] * traces[j] for j in range(d + 1)) + qt
        val += (s.moment_error + 8 * (d + 2) * _EPS) * (
            sum(abs(m[4 - j] * traces[j]) for j in range(d + 1)) + abs(qt))
        val += sum(m[4 - j] * tr_err[j] for j in range(d + 1))
        per.append(float(val))
    return checks, max(per), per
