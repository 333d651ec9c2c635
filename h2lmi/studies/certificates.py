"""The two certificates of any design's gains, beside the design's own bound:
the columns ``a_priori_gamma`` and ``a_posteriori_gamma`` of comparisons and
sweep tables."""

from __future__ import annotations

from ..errors import H2LMIError
from ..evaluate.apriori import DEFAULT_DEGREE, a_priori_certificate
from ..evaluate.posteriori import a_posteriori_certificate
from ..model.graph import DENSE_EIG_LIMIT
from ..protocols import get_protocol

__all__ = ["side_certificates"]


def side_certificates(problem, result, *, degree=DEFAULT_DEGREE, settings=None):
    """The a-priori and a-posteriori bounds of a design's gains, beside its
    own ``gamma`` (the ``a_priori_gamma`` / ``a_posteriori_gamma`` of
    ``compare`` rows and sweep tables).

    Parameters
    ----------
    problem : HomogeneousProblem or HeterogeneousProblem
    result : h2lmi.Result

    Returns
    -------
    dict
        ``a_priori_gamma`` (float or None), ``a_priori_form``,
        ``a_priori_reason`` (why there is none) and ``a_posteriori_gamma``
        (None when the graph is too large for all eigenvalues or the
        certificate fails).
    """
    des = result.design
    out = {"a_priori_gamma": None, "a_priori_form": "", "a_priori_reason": "",
           "a_posteriori_gamma": None}
    if not result.stable:
        out["a_priori_reason"] = "unstable closed loop"
        return out
    if "a_posteriori" in des.bounds:
        out["a_posteriori_gamma"] = float(des.bounds["a_posteriori"])
    elif problem.graph.n_followers <= DENSE_EIG_LIMIT:
        try:
            out["a_posteriori_gamma"] = a_posteriori_certificate(
                problem, des.F, des.G, protocol=des.protocol).gamma
        except H2LMIError:
            pass
    if problem.kind != "homogeneous":
        out["a_priori_reason"] = "heterogeneous: the bounds are exact per follower"
        return out
    if not get_protocol(des.protocol).observer_form:
        out["a_priori_reason"] = (f"{des.protocol}: the a-priori certificate needs "
                                  f"the paper's observer form")
        return out
    if des.method == "certified" and des.data.get("source") != "common-P":
        out.update(a_priori_gamma=float(des.gamma),
                   a_priori_form=str(des.data.get("form") or ""))
        return out
    try:
        c = a_priori_certificate(problem, des.F, des.G, degree=degree,
                                 settings=settings)
    except H2LMIError as exc:
        out["a_priori_reason"] = str(exc)
        return out
    if c.certified:
        out.update(a_priori_gamma=float(c.gamma), a_priori_form=c.terms["form"])
    else:
        out["a_priori_reason"] = f"{c.status}: {c.reason}"
    return out
