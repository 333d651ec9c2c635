"""The refinement of method ``certified``: descent from a candidate's gains at a
ladder of gain caps (with an interval-stable fallback), each end point
certified in the full form."""

from __future__ import annotations

import numpy as np

from ..errors import (
    CertificateError,
    NumericalError,
)
from ..evaluate.apriori import MAX_DEGREE, a_priori_certificate
from .descent import INTERVAL_MARGIN, descent_homogeneous
from .descent_starts import riccati_starts

__all__ = ["CAP_LADDER", "FULL_DEGREE_N", "TIGHT_RTOL"]


#: Gain caps of the refinement, relative to ``gain_cap``: a smaller cap
#: gives a slightly higher J but gains whose certificate verifies more often.
CAP_LADDER = (1.0, 0.1)


#: Above this state dimension the full form (``2n x 2n`` blocks, Gram
#: matrices of order ``2n (d/2 + 1)``) is certified at degree <= 2 only:
#: its conic solves grow too slow above (benchmarks/apriori_programs.py).
FULL_DEGREE_N = 4


#: A certificate within this relative distance of the a-posteriori bound
#: (or of the lower bound) is not worth more work.
TIGHT_RTOL = 1e-3


def _top_degree(problem, degree):
    """The highest degree certified in the full form: ``degree``, at most 2
    above :data:`FULL_DEGREE_N` states."""
    return degree if problem.agent.n <= FULL_DEGREE_N else min(degree, 2)


def _with_interval_fallback(descend_and_certify, opts):
    """``descend_and_certify(interval)`` without an interval, and again with
    ``opts.interval`` when its certificate was not applicable: descent sees
    only the eigenvalues of L1, and when its gains leave ``A + l B F``
    unstable between them it descends again keeping the whole interval
    stable; not by default, since the constraint can steer other runs into
    worse minima. When the interval-stable descent's gains do not certify
    either, once more with a stability margin on the interval
    (:data:`h2lmi.methods.descent.INTERVAL_MARGIN`). Each step is measured
    in benchmarks/apriori_certificates.py. ``descend_and_certify(interval,
    margin)``; returns ``(candidate or None, status)``."""

    found, status = descend_and_certify(None, None)
    if status == "not-applicable" and opts.interval is not None:
        found, status = descend_and_certify(opts.interval, None)
        if found is None and status != "descent-failed":
            found, status = descend_and_certify(opts.interval, INTERVAL_MARGIN)
    return found, status


def _descent_label(what, interval, margin):
    """The record's words for a descent with ``interval`` and ``margin``."""
    if interval is None:
        return ""
    return what + ("" if margin is None else f", margin {margin:g}")


def _refined_candidate(problem, F, G, opts):
    """Descent on the exact J from ``(F, G)`` under decreasing gain caps; each
    result is certified in the full form at ``degree`` (or the lower degrees
    :func:`h2lmi.evaluate.apriori.a_priori_certificate` falls back to); a verified
    but loose one gets one try at degree 4. The first cap with a verified
    certificate gives the candidate."""
    degree, gain_cap = opts.degree, opts.gain_cap
    base = 1.01 * float(max(np.linalg.norm(F), np.linalg.norm(G)))
    top = _top_degree(problem, degree)
    for rel in CAP_LADDER:
        cap = max(gain_cap * rel, base)
        found, _ = _with_interval_fallback(
            lambda interval, margin, cap=cap: _refine_at_cap(
                problem, F, G, cap, top, opts, interval, margin), opts)
        if found is not None:
            return found
        if cap == base:
            break
    return None


def _refine_at_cap(problem, F, G, cap, top, opts, interval, margin=None):
    """One refinement: descent from ``(F, G)`` and the Riccati-scaled starts
    under the gain cap ``cap`` (see :func:`_descend_and_certify`)."""

    label = f"refined, cap {cap:.3g}" + _descent_label(", interval-stable descent",
                                                interval, margin)
    # the halving line search and the Kronecker evaluation, not descent's
    # interpolation and cascade: faster, but its refinements ended higher
    # more often than lower, some far higher (benchmarks/certified_time.py)
    return _descend_and_certify(
        problem, [("start", F, G)] + riccati_starts(problem), top, opts, label,
        gain_cap=cap, maxiter=opts.maxiter, line_search="halve", evaluation="kron",
        interval=interval, interval_margin=margin)


def _descend_and_certify(problem, starts, top, opts, label, **options):
    """:func:`~h2lmi.methods.descent.descent_homogeneous` from ``starts``
    with ``options``, and the full-form certificate of its gains, once per
    gains (``opts.refined``: descents from different starts can end at the
    same gains). Returns ``(("refined", cert, F, G), "certified")`` or
    ``(None, status)`` (``"descent-failed"``, or the certificate's status);
    what failed is recorded in ``opts.tried`` under ``label``."""

    try:
        d = descent_homogeneous(problem, starts, **options)
    except (CertificateError, NumericalError) as exc:
        opts.tried.append(f"{label}: {exc}")
        return None, "descent-failed"
    key = (np.asarray(d.F).tobytes(), np.asarray(d.G).tobytes(), top)
    if key in opts.refined:
        opts.tried.append(f"{label}: the gains of an earlier refinement (its "
                          f"result reused)")
        return opts.refined[key]
    opts.refined[key] = out = _certify_refined(problem, d, top, opts, label)
    return out


def _certify_refined(problem, d, top, opts, label):
    """The full-form certificate of the refined design ``d`` (see
    :func:`_descend_and_certify`)."""
    st = opts.settings
    # a_priori_certificate itself falls back to lower degrees
    c = a_priori_certificate(problem, d.F, d.G, degree=top, form="full", settings=st)
    if not c.certified:
        opts.tried.append(f"{label}, degree {top}: {c.status}: {c.reason}")
        return None, c.status
    best = c
    if best.gamma > (1 + TIGHT_RTOL) * d.gamma and top < MAX_DEGREE \
            and problem.agent.n <= FULL_DEGREE_N:
        # degree MAX_DEGREE, without falling back to the degrees just tried
        # (deterministic programs: repeating them gives the same results)
        c = a_priori_certificate(problem, d.F, d.G, degree=MAX_DEGREE, form="full",
                                 settings=st, lowest=top + 1)
        if c.certified and c.gamma < best.gamma:
            best = c
    return ("refined", best, np.asarray(d.F), np.asarray(d.G)), "certified"
