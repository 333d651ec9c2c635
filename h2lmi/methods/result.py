"""Result types shared by every design method.

A method returns a :class:`Design` (gains, a bound ``gamma`` and how that
bound is justified); :func:`h2lmi.methods.registry.design` evaluates it exactly and
wraps both in a :class:`Result`, whose :attr:`Result.status` tells a reader
how far to trust ``gamma``:

``certified``
    A valid theorem whose inequalities were re-verified in floating point
    after the computation (``J < gamma`` is guaranteed).
``claimed``
    The paper's Theorem 7/8 reduction, which is not valid in general
    (docs/theory.md section 3); it happened to hold here (``J <= gamma``).
``violated``
    Claimed, but the exact ``J`` exceeds ``gamma``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from .._json import jsonable
from .._validation import frozen_tree
from ..errors import CertificateError
from ..evaluate.h2cost import H2Cost
from ..linalg.checks import Certificate
from ..protocols import PROTOCOLS
from .details import Details

__all__ = ["Design", "Result", "bound_status", "ratio_to_lower_bound"]


def _ro(mapping):
    return MappingProxyType({k: frozen_tree(v) for k, v in dict(mapping or {}).items()})


@dataclass(frozen=True, eq=False)
class Design:
    """Gains and bound produced by one design method.

    Attributes
    ----------
    method : str
        Registry name (``"riccati"``, ...).
    kind : {"homogeneous", "heterogeneous"}
    F, G : ndarray or tuple of ndarray
        Protocol gains (one per follower for heterogeneous problems).
    gamma : float
        The method's bound on ``J``.
    bound : {"certified", "claimed"}
        How ``gamma`` is justified (before comparing with the exact ``J``).
    certificate : Certificate
        Every floating-point check that was run on the solution.
    bounds : Mapping[str, float]
        All bounds the method computed (``gamma`` is one of them).
    data : Details or Mapping[str, object]
        How the method made the design: a typed record of
        :mod:`h2lmi.methods.details` for the built-in methods (fields read
        as attributes or keys: ``P``, ``Q``, ``c_p``, ``stop_reason``...),
        a read-only mapping for others.
    protocol : {"paper", "li2017"}
        Which protocol the gains belong to (the paper's, or Li & Duan's
        observer-type protocol with ``F = K``, ``G = c L``).
    """

    method: str
    kind: str
    F: np.ndarray | tuple[np.ndarray, ...]
    G: np.ndarray | tuple[np.ndarray, ...]
    gamma: float
    bound: str
    certificate: Certificate
    bounds: Mapping[str, float] = field(default_factory=dict)
    data: Details | Mapping[str, object] = field(default_factory=dict)
    protocol: str = "paper"

    def __post_init__(self):
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"unknown protocol {self.protocol!r}")
        if self.bound not in ("certified", "claimed"):
            raise ValueError(f"bound must be 'certified' or 'claimed', got "
                             f"{self.bound!r}")
        object.__setattr__(self, "F", frozen_tree(self.F))
        object.__setattr__(self, "G", frozen_tree(self.G))
        object.__setattr__(self, "bounds", _ro(self.bounds))
        if not isinstance(self.data, Details):
            object.__setattr__(self, "data", _ro(self.data))
        if self.bound == "certified" and not self.certificate.passed:
            failed = ", ".join(c.name for c in self.certificate.failed())
            raise CertificateError(f"{self.method}: the certificate failed "
                                   f"re-verification ({failed})")


def ratio_to_lower_bound(J, lower_bound):
    """``J / lower_bound``: ``None`` without a lower bound (``None`` or NaN);
    for a zero lower bound 1 when ``J = 0`` too (the bound is attained) and
    ``inf`` otherwise."""
    if lower_bound is None or lower_bound != lower_bound:
        return None
    if lower_bound > 0:
        return J / lower_bound
    return 1.0 if J == 0 else float("inf")


def bound_status(bound, gamma, J):
    """Status of a bound given the exact cost (see module docstring).

    Raises
    ------
    CertificateError
        A certified bound below the exact cost: a numerical failure that
        must never be reported as a number.
    """
    if bound == "certified":
        if not J <= gamma:
            raise CertificateError(f"certified bound {gamma:.6g} is not above "
                                   f"the exact cost {J:.6g}")
        return "certified"
    return "claimed" if J <= gamma else "violated"


@dataclass(frozen=True, eq=False)
class Result:
    """A design together with its exact evaluation.

    Attributes
    ----------
    design : Design
    cost : H2Cost
        Exact ``J`` of the designed gains (structured evaluation).
    seconds : float
        Wall time of the design.
    eval_seconds : float
        Wall time of the exact evaluation.
    lower_bound : float or None
        ``tr(L1^2) J0*`` / ``sum_i (L1^2)_ii J_i*`` when computed.
    """

    design: Design
    cost: H2Cost
    seconds: float
    eval_seconds: float = 0.0
    lower_bound: float | None = None
    _status: str = field(init=False, repr=False)

    def __post_init__(self):
        # raises for a certified bound below J
        object.__setattr__(self, "_status", bound_status(
            self.design.bound, self.design.gamma, self.cost.J))

    @property
    def method(self) -> str:
        """Method name."""
        return self.design.method

    @property
    def kind(self) -> str:
        """Problem kind."""
        return self.design.kind

    @property
    def F(self) -> np.ndarray | tuple[np.ndarray, ...]:
        """Gain ``F`` (one per follower for heterogeneous problems)."""
        return self.design.F

    @property
    def G(self) -> np.ndarray | tuple[np.ndarray, ...]:
        """Gain ``G`` (one per follower for heterogeneous problems)."""
        return self.design.G

    @property
    def gamma(self) -> float:
        """The method's bound on ``J``."""
        return self.design.gamma

    @property
    def J(self) -> float:
        """Exact H2 cost ``||T||_2^2``."""
        return self.cost.J

    @property
    def h2_norm(self) -> float:
        """``sqrt(J)``."""
        return self.cost.h2_norm

    @property
    def stable(self) -> bool:
        """Internal stability of the closed loop."""
        return self.cost.stable

    @property
    def status(self) -> str:
        """``"certified"``, ``"claimed"`` or ``"violated"``."""
        return self._status

    @property
    def ratio_to_lower_bound(self) -> float | None:
        """``J / lower_bound`` (:func:`ratio_to_lower_bound`)."""
        return ratio_to_lower_bound(self.J, self.lower_bound)

    def to_dict(self, *, matrices=True, checks=False):
        """JSON-friendly dict (``inf`` becomes ``None``)."""
        d = {"kind": self.kind, "method": self.method,
             "protocol": self.design.protocol, "gamma": self.gamma,
             "status": self.status, "J": self.J, "h2_norm": self.h2_norm,
             "stable": self.stable}
        if self.lower_bound is not None:
            d["lower_bound"] = self.lower_bound
            d["J_over_lower_bound"] = self.ratio_to_lower_bound
        if matrices:
            d["F"], d["G"] = self.F, self.G
        d["seconds"] = self.seconds
        d["eval_seconds"] = self.eval_seconds
        d["bounds"] = dict(self.design.bounds)
        if checks:
            d["checks"] = self.design.certificate.to_list()
        return jsonable(d)

    def __repr__(self):
        return (f"Result(method={self.method!r}, gamma={self.gamma:.6g}, "
                f"status={self.status!r}, J={self.J:.6g}, "
                f"h2_norm={self.h2_norm:.6g})")
