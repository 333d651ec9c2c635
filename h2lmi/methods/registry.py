"""Named design methods sharing one signature, and :func:`design`.

Each method is a function ``f(problem, **options) -> Design`` registered
under a name with the problem kinds it supports. Later methods are added by
registering them here; the command line and :func:`design` pick them up.
"""

from __future__ import annotations

import inspect
import textwrap
import time
from dataclasses import dataclass, fields

from .._validation import problem_kind
from ..errors import H2LMIError, ParameterError
from ..evaluate.h2 import h2_cost
from ..linalg.sdp import SolverSettings
from ..model.problem import Problem
from . import (
    certified,
    descent,
    descent_starts,
    lmi_designs,
    lmi_followers,
    peers,
    reduction,
)
from .descent_directed import descent_directed
from .result import Result
from .riccati import (
    directed_homogeneous_design,
    paper_heterogeneous_design,
    paper_homogeneous_design,
)

__all__ = ["Method", "METHODS", "available_methods", "directed_methods",
           "get_method", "design", "evaluate", "methods_table"]


@dataclass(frozen=True)
class Method:
    """A registered design method."""

    name: str
    kinds: tuple
    summary: str
    homogeneous: object = None
    heterogeneous: object = None
    #: The protocol whose gains the method designs (:mod:`h2lmi.protocols`).
    protocol: str = "paper"
    #: The method takes ``initial=[(name, F, G), ...]`` starting gains
    #: (homogeneous problems), so a comparison can hand it the designs it has.
    accepts_starts: bool = False

    #: Design function for homogeneous problems on a directed follower
    #: graph (``None``: the method needs an undirected one).
    directed: object = None

    def function(self, kind, directed=False):
        """The design function for a problem kind (and graph direction)."""
        if directed:
            if kind != "homogeneous" or self.directed is None:
                raise ParameterError(
                    f"method {self.name!r} needs an undirected follower graph; "
                    f"on a directed one use: {', '.join(directed_methods())}")
            return self.directed
        return getattr(self, kind)

    #: ``start(problem) -> (F, G)``: the gains this method contributes as a
    #: starting point of ``descent`` when cheaper than its whole design
    #: (``None``: its design's gains).
    start: object = None

    def starts_from(self, results):
        """``initial=`` starting gains from earlier results (those of this
        method's protocol; ``None`` entries skipped), and the Kalman-route
        gains a ``certified`` design records (``"kalman"``: ``descent``
        then does not compute them again)."""
        out = []
        for r in results:
            if r is None or r.design.protocol != self.protocol:
                continue
            out.append((r.method, r.F, r.G))
            kalman = r.design.data.get("kalman_gains")
            if kalman is not None:
                out.append(("kalman", *kalman))
        return out

    def with_starts(self, kind, options, results):
        """``options`` plus ``initial=`` from ``results`` when this method
        takes starting gains for ``kind`` problems and there are results
        (an explicit ``initial`` is kept)."""
        options = dict(options)
        if self.accepts_starts and kind == "homogeneous" and any(
                r is not None for r in results):
            options.setdefault("initial", self.starts_from(results))
        return options

    def options(self, kind, directed=False):
        """Keyword options accepted for ``kind`` (solver settings included
        for the LMI methods)."""
        params = list(inspect.signature(
            self.function(kind, directed)).parameters.values())[1:]
        names = [p.name for p in params if p.kind is not p.VAR_KEYWORD]
        if any(p.kind is p.VAR_KEYWORD for p in params):

            names += [f.name for f in fields(SolverSettings)]
        return tuple(names)


#: Methods whose designs may seed ``descent``.
START_METHODS = ("certified", "lmi-free", "riccati", "lmi")
#: Those it starts from by default (plus the Riccati-based scalings of
#: :func:`h2lmi.methods.descent_starts.riccati_starts`); ``lmi`` is left out: on 60
#: families instances the best J from the other starts was within 7e-6 of
#: the best from all (measured while developing the lockstep descent;
#: ``benchmarks/descent_time.py --families`` compares the whole change with
#: the previous path, ``lmi`` start included).
DEFAULT_STARTS = ("certified", "lmi-free", "riccati")


def _descent_starts(problem, methods, settings):
    """``(name, F, G)`` of ``methods`` (failures skipped): each method's
    :attr:`Method.start` gains, or its design's (``certified``'s are its
    Kalman-route gains, :func:`h2lmi.methods.reduction.kalman_gains`: the
    certificate is not needed to start from them)."""
    out = []
    for name in methods:
        m = METHODS[name]
        try:
            if m.start is not None:
                out.append((name, *m.start(problem)))
                continue
            opts = {"settings": settings} if settings is not None \
                and name != "riccati" else {}
            des = m.homogeneous(problem, **opts)
        except H2LMIError:
            continue
        out.append((name, des.F, des.G))
    return out


def _checked_starts(initial):
    """``initial`` as a list of ``(name, F, G)`` triples, or a
    ParameterError saying what is wrong with it."""
    try:
        starts = list(initial)
    except TypeError:
        raise ParameterError(f"descent: initial must be a sequence of (name, F, G) "
                             f"triples, got {type(initial).__name__}") from None
    for k, start in enumerate(starts):
        if not isinstance(start, (tuple, list)) or len(start) != 3:
            raise ParameterError(f"descent: initial[{k}] must be a (name, F, G) "
                                 f"triple, got {start!r:.80}")
    return starts


def descent_method(problem, *, starts=DEFAULT_STARTS, initial=None,
                   max_starts=None, gain_cap=1e4, maxiter=1000, rel_gap=1e-7,
                   probe=descent.PROBE_ITERATIONS, keep=descent.KEEP,
                   lb_rtol=descent.LB_RTOL, random_starts=0, seed=0, precise=False,
                   settings=None):
    """Method ``descent`` for homogeneous problems: BFGS on the exact cost
    (:func:`h2lmi.methods.descent.descent_homogeneous`) from the designs of the
    ``starts`` methods, or from ``initial`` gains ``[(name, F, G), ...]``
    when given (plus the Kalman-route gains of ``certified``), plus
    :func:`h2lmi.methods.descent_starts.riccati_starts`.

    ``settings`` (a :class:`~h2lmi.linalg.sdp.SolverSettings`) goes to the LMI
    starting designs; the other options to the descent itself (``lb_rtol``:
    stop once a run is within this of the lower bound, 0 to run every
    start to the end). ``random_starts``: this many more starts that depend
    on no design, LQG gains of random weights drawn with ``seed``
    (:func:`h2lmi.methods.descent_starts.random_lqg_starts`): a wider, slower
    search for instances whose designs all end far from the lower bound.
    ``precise``: a run whose line search the fast evaluation's rounding
    stops goes on with the refined ``J`` (slower; see
    :func:`h2lmi.methods.descent.descent_homogeneous`).
    """
    if isinstance(starts, str):
        starts = (starts,)
    unknown = set(starts) - set(START_METHODS)
    if unknown:
        raise ParameterError(f"descent: unknown start method(s) "
                             f"{', '.join(sorted(unknown))} (choose from "
                             f"{', '.join(START_METHODS)})")
    # validated (and drawn) before any starting design is computed
    extra = descent_starts.random_lqg_starts(problem, random_starts, seed)
    if initial is None:
        initial = _descent_starts(problem, starts, settings)
    else:
        initial = _checked_starts(initial)
        if not any(name == "kalman" for name, _, _ in initial):
            # given designs (a comparison's, a sweep's): certified's is
            # refined and so a local minimum; its Kalman-route gains often
            # lead lower (a certified design's own record of them, from
            # starts_from, when there is one: the same numbers, without
            # designing again)
            initial += [("kalman", F, G) for _, F, G in
                        _descent_starts(problem, ("certified",), settings)]
    return descent.descent_homogeneous(
        problem, list(initial) + descent_starts.riccati_starts(problem) + extra,
        max_starts=max_starts, gain_cap=gain_cap, maxiter=maxiter, rel_gap=rel_gap,
        probe=probe, keep=keep, lb_rtol=lb_rtol, precise=precise)


#: Registry of design methods (name -> :class:`Method`), in display order.
METHODS = {
    "riccati": Method(
        "riccati", ("homogeneous", "heterogeneous"),
        "the paper's recipe: Theorem 8 + Remark 4 / Theorem 2 + Remark 1",
        homogeneous=paper_homogeneous_design,
        heterogeneous=paper_heterogeneous_design,
        directed=directed_homogeneous_design),
    "lmi": Method(
        "lmi", ("homogeneous", "heterogeneous"),
        "the paper's inequalities as LMIs, bound minimised over P, Q (and c_p)",
        homogeneous=lmi_designs.lmi_homogeneous_design,
        heterogeneous=lmi_followers.lmi_heterogeneous_design),
    "lmi-free": Method(
        "lmi-free", ("homogeneous", "heterogeneous"),
        "the paper's bound with a free gain F = Z X^-1",
        homogeneous=lmi_designs.lmi_free_homogeneous_design,
        heterogeneous=lmi_followers.lmi_free_heterogeneous_design),
    "certified": Method(
        "certified", ("homogeneous", "heterogeneous"),
        "the best a-priori certified bound: mode-dependent P(l), Kalman-type G",
        homogeneous=certified.certified_homogeneous_design,
        heterogeneous=lmi_followers.certified_heterogeneous_design,
        start=reduction.kalman_gains),
    "li2017": Method(
        "li2017", ("homogeneous",),
        "peer: Li & Duan's observer-type protocol (LQR K, Riccati L, c = 1/l_1)",
        homogeneous=peers.li2017_design, protocol="li2017"),
    "qin2018": Method(
        "qin2018", ("heterogeneous",),
        "peer: the heterogeneous protocol with Qin et al.'s identity-weight gains",
        heterogeneous=peers.qin2018_design),
    "descent": Method(
        "descent", ("homogeneous", "heterogeneous"),
        "BFGS on the exact J(F, G) from the other designs; a-posteriori certificate",
        homogeneous=descent_method,
        heterogeneous=descent.descent_heterogeneous, accepts_starts=True,
        directed=descent_directed),
}


def available_methods(kind=None):
    """Names of the registered methods (supporting ``kind`` if given).

    Parameters
    ----------
    kind : {"homogeneous", "heterogeneous"}, optional
        Only the methods that design for this kind of problem.

    Returns
    -------
    tuple of str
        In display order (the order of :func:`compare`'s rows).

    Raises
    ------
    ParameterError
        An unknown ``kind``.

    Examples
    --------
    >>> import h2lmi
    >>> h2lmi.available_methods("heterogeneous")
    ('riccati', 'lmi', 'lmi-free', 'certified', 'qin2018', 'descent')
    """
    if kind not in (None, "homogeneous", "heterogeneous"):
        raise ParameterError(f"kind must be 'homogeneous' or 'heterogeneous', "
                             f"got {kind!r}")
    return tuple(n for n, m in METHODS.items() if kind is None or kind in m.kinds)


def directed_methods():
    """Names of the methods that design for directed follower graphs."""
    return tuple(n for n, m in METHODS.items() if m.directed is not None)


def get_method(name, kind):
    """Look up a method, raising :class:`ParameterError` with the choices."""
    try:
        m = METHODS[name]
    except KeyError:
        raise ParameterError(f"unknown method {name!r} (available: "
                             f"{', '.join(METHODS)})") from None
    if kind not in m.kinds:
        raise ParameterError(f"method {name!r} does not support {kind} "
                             f"problems (it supports {', '.join(m.kinds)})")
    return m


def evaluate(problem, des, *, seconds=0.0, lower_bound=None):
    """Evaluate a :class:`~h2lmi.methods.result.Design` exactly and wrap it (the
    lower bound defaults to the one the method computed, if any)."""
    t0 = time.perf_counter()
    cost = h2_cost(problem, des.F, des.G, protocol=des.protocol)
    if lower_bound is None:
        lower_bound = des.data.get("lower_bound")
    return Result(des, cost, seconds, time.perf_counter() - t0, lower_bound,
                  problem=problem)


def design(problem: Problem, method: str = "riccati", **options: object) -> Result:
    """Design a protocol with a named method and evaluate it exactly.

    Parameters
    ----------
    problem : HomogeneousProblem or HeterogeneousProblem
    method : str
        One of :func:`available_methods`.
    **options
        Method options (e.g. ``delta``, ``eta``, ``c_p`` for ``"riccati"``);
        ``None`` values are dropped so callers can pass optional settings
        through.

    Returns
    -------
    Result

    Raises
    ------
    ParameterError
        Unknown method or option.
    NumericalError
        The method failed numerically.

    Examples
    --------
    >>> import h2lmi
    >>> problem = h2lmi.builtin_problem("paper-homogeneous")
    >>> r = h2lmi.design(problem, "riccati")        # the paper's recipe
    >>> r.status, round(r.gamma, 4), round(r.h2_norm, 4)
    ('claimed', 288.2621, 3.2966)
    >>> round(h2lmi.design(problem, "certified").gamma, 3)   # re-verified
    2.943
    """
    kind = problem_kind(problem, "design")
    m = get_method(method, kind)
    directed = kind == "homogeneous" and problem.graph.directed
    options = {k: v for k, v in options.items() if v is not None}
    allowed = m.options(problem.kind, directed)
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ParameterError(f"method {method!r} ({problem.kind}) does not take "
                             f"option(s) {', '.join(unknown)} (it takes: "
                             f"{', '.join(allowed) or 'none'})")
    t0 = time.perf_counter()
    des = m.function(problem.kind, directed)(problem, **options)
    return evaluate(problem, des, seconds=time.perf_counter() - t0)


def _option_list(function):
    """``name=default`` of a design function's keyword options (the solver
    settings summarised as one entry)."""
    out = []
    for p in list(inspect.signature(function).parameters.values())[1:]:
        if p.kind is p.VAR_KEYWORD:
            out.append("the solver settings of :class:`~h2lmi.SolverSettings`")
        elif p.default is p.empty:
            out.append(f"``{p.name}``")
        else:
            out.append(f"``{p.name}={p.default!r}``")
    return ", ".join(out) or "none"


def methods_table():
    """The registered methods and their options, as reStructuredText (for
    :func:`design`'s docstring: ``help(h2lmi.design)`` lists them)."""
    lines = []
    for m in METHODS.values():
        lines.append(f"``{m.name}``: {m.summary}.")
        for kind in m.kinds:
            lines.append(f"    *{kind}* options: {_option_list(getattr(m, kind))}.")
        if m.directed is not None:
            lines.append(f"    *directed graphs* options: {_option_list(m.directed)}.")
    return "\n".join(lines)


design.__doc__ = design.__doc__.replace(
    "    Examples\n    --------\n",
    "    Notes\n    -----\n    The methods and their options (from the registry):\n\n"
    + textwrap.indent(methods_table(), "    ") + "\n\n    Examples\n    --------\n", 1)
