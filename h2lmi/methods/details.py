"""Typed records of how each method made its design (``Design.data``).

Every record is an immutable dataclass: read its fields as attributes
(``design.data.stop_reason``), or as a read-only mapping
(``design.data["stop_reason"]``, ``dict(design.data)``, :meth:`to_dict`),
which also holds the method-specific values in ``extra``. The same key has
the same type in every record: ``stop_reason`` is always a string (the
per-follower reasons of heterogeneous designs are in ``stop_reasons``),
``solver_statuses`` a tuple of strings.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields

import numpy as np

from .._validation import frozen_tree

__all__ = ["Details", "RiccatiDetails", "DirectedRiccatiDetails",
           "RiccatiFollowersDetails", "AlternationDetails", "FollowersLMIDetails",
           "DescentDetails",
           "OptimalFollowersDetails", "CertifiedDetails", "Li2017Details",
           "Qin2018Details", "summarise_reasons"]


def summarise_reasons(reasons):
    """One string for several stop reasons: the reason when all agree,
    else ``"reason:count,..."`` in order of first appearance."""
    counts = {}
    for r in reasons:
        counts[str(r)] = counts.get(str(r), 0) + 1
    if len(counts) <= 1:
        return next(iter(counts), "")
    return ",".join(f"{k}:{n}" for k, n in counts.items())


@dataclass(frozen=True, eq=False)
class Details(Mapping):
    """Base of the records: fields, plus ``extra`` (method-specific values),
    readable as one mapping."""

    extra: Mapping = field(default_factory=dict, kw_only=True)

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "extra":
                value = dict(value)
            object.__setattr__(self, f.name, frozen_tree(value))

    def _names(self):
        return [f.name for f in fields(self) if f.name != "extra"]

    def to_dict(self):
        """Fields and ``extra`` as one plain dict."""
        out = {k: getattr(self, k) for k in self._names()}
        out.update(self.extra)
        return out

    def __getitem__(self, key):
        if key != "extra" and key in self._names():
            return getattr(self, key)
        return self.extra[key]

    def __iter__(self):
        return iter(self.to_dict())

    def __len__(self):
        return len(self.to_dict())

    def __repr__(self):
        return f"{type(self).__name__}({', '.join(self.to_dict())})"


@dataclass(frozen=True, eq=False)
class RiccatiDetails(Details):
    """``riccati`` (homogeneous): Theorem 8's Riccati solutions and
    parameters (``case`` 1 or 2 of the paper's ``c_p`` rule)."""

    P: np.ndarray
    Q: np.ndarray
    c_p: float
    c_p_star: float
    r_p: float
    case: int
    delta: float
    eta: float
    lambda_min: float
    lambda_max: float


@dataclass(frozen=True, eq=False)
class DirectedRiccatiDetails(Details):
    """``riccati`` on a directed follower graph: the Riccati solutions, the
    coupling gain ``c = 1 / (2 min Re lambda_i)`` and the full-system
    a-posteriori certificate's gap."""

    P: np.ndarray
    Q: np.ndarray
    c: float
    min_re_lambda: float
    delta: float
    eta: float
    rel_gap: float


@dataclass(frozen=True, eq=False)
class RiccatiFollowersDetails(Details):
    """``riccati`` (heterogeneous): each follower's Riccati solutions and
    Lemma 1 trace ``S_i``."""

    P: tuple
    Q: tuple
    S: np.ndarray
    delta: float
    eta: float
    lambda_max: float


@dataclass(frozen=True, eq=False)
class AlternationDetails(Details):
    """An LMI alternation (``lmi``, ``lmi-free``, the common-``P`` bound):
    the best verified ``P``, ``Q`` and the alternation's record
    (:meth:`h2lmi.methods.formulation.AlternationResult.info`)."""

    P: np.ndarray
    Q: np.ndarray
    iterations: int
    history: tuple
    decrease: float
    stop_reason: str
    solver_statuses: tuple
    margins: Mapping
    lmi_seconds: float
    solve_seconds: tuple
    lmi_steps: int
    ladder_log: tuple
    steps: tuple
    lambda_min: float
    lambda_max: float

    @classmethod
    def from_result(cls, res, graph, **extra):
        """From an :class:`~h2lmi.methods.formulation.AlternationResult`."""
        info = res.info()
        return cls(res.P, res.Q, info["iterations"], tuple(info["history"]),
                   info["decrease"], info["stop_reason"],
                   tuple(info["solver_statuses"]), info["margins"],
                   info["lmi_seconds"], tuple(info["solve_seconds"]),
                   info["lmi_steps"], tuple(info["ladder_log"]), res.steps,
                   graph.lambda_min, graph.lambda_max,
                   extra={**res.extra, **extra})


@dataclass(frozen=True, eq=False)
class FollowersLMIDetails(Details):
    """Heterogeneous LMI designs: one Lemma 1 LMI design per follower."""

    P: tuple
    Q: tuple
    S: np.ndarray
    lambda_max: float
    iterations: tuple
    stop_reasons: tuple
    stop_reason: str
    solver_statuses: tuple


@dataclass(frozen=True, eq=False)
class DescentDetails(Details):
    """``descent`` (homogeneous): the best certified BFGS run and every
    start's record."""

    iterations: int
    history: tuple
    stop_reason: str
    best_start: str
    starts: tuple
    cap_active: bool
    gain_cap: float
    gradient_norm: float
    lower_bound: float
    certificate_rel_gap: float
    uncertified_runs: tuple
    descent_seconds: float


@dataclass(frozen=True, eq=False)
class OptimalFollowersDetails(Details):
    """``descent`` (heterogeneous): the per-follower optimum, no iterations."""

    optimal: bool
    iterations: int
    note: str
    lower_bound: float
    certificate_rel_gap: float


@dataclass(frozen=True, eq=False)
class CertifiedDetails(Details):
    """``certified`` (homogeneous): the winning a-priori certificate, which
    route produced it (``source``) and what was tried."""

    a_priori: Mapping
    degree: int
    source: str
    form: str
    P: object
    Q: np.ndarray
    optimisation: Mapping
    lambda_min: float
    lambda_max: float
    moments: tuple
    graphs: int
    tried: tuple
    design_seconds: float
    #: The Kalman route's gains ``(F, G)`` before certification or
    #: refinement (:func:`h2lmi.methods.reduction.kalman_gains`; ``None`` for
    #: graph families or when none exist): ``descent`` starts from them.
    kalman_gains: tuple | None = None


@dataclass(frozen=True, eq=False)
class Li2017Details(Details):
    """``li2017``: Li & Duan's gains ``K``, ``L``, coupling ``c``, weights,
    and the paper's protocol's exact cost with these gains."""

    K: np.ndarray
    L: np.ndarray
    c: float
    Q_K: np.ndarray
    R_K: np.ndarray
    Q_L: np.ndarray
    R_L: np.ndarray
    paper_protocol_J: Mapping


@dataclass(frozen=True, eq=False)
class Qin2018Details(Details):
    """``qin2018``: the weights used (``"callable"`` for per-follower ones)."""

    weights: Mapping
