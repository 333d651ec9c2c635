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
from pathlib import Path
from types import MappingProxyType

import numpy as np

from .._environment import environment
from .._json import dumps, jsonable
from .._matlab import load_mat, save_mat
from .._validation import as_matrix, frozen_tree
from ..errors import (
    CertificateError,
    InputError,
    ParameterError,
    ProblemFileError,
    os_error_text,
)
from ..evaluate.h2cost import H2Cost
from ..linalg.checks import Certificate
from ..model.documents import parse_document, read_capped
from ..protocols import PROTOCOLS, get_protocol
from .details import Details

__all__ = ["Design", "Result", "SavedGains", "bound_status", "ratio_to_lower_bound",
           "load_gains", "MAX_GAINS_BYTES"]

#: Largest gains file :func:`load_gains` reads.
MAX_GAINS_BYTES = 16 * 2**20
#: Values of a design's record that a ``.mat`` file also holds as top-level
#: variables (MATLAB users reach for ``P``, ``Q``, ``c_p`` directly).
_MAT_TOP = ("P", "Q", "c_p", "c", "S")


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
    problem : HomogeneousProblem or HeterogeneousProblem or None
        The problem the gains were designed for (set by
        :func:`~h2lmi.methods.registry.design`); needed by
        :meth:`controllers` and :meth:`closed_loop`.
    """

    design: Design
    cost: H2Cost
    seconds: float
    eval_seconds: float = 0.0
    lower_bound: float | None = None
    problem: object = field(default=None, repr=False)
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

    def _protocol_and_problem(self, what):
        if self.problem is None:
            raise ParameterError(f"{what} needs the problem; this Result was "
                                 f"built without one (use h2lmi.design)")
        return get_protocol(self.design.protocol, self.kind), self.problem

    def controllers(self):
        """Each follower's protocol as a :class:`control.StateSpace`.

        Follower ``i``'s system maps what it receives to its input ``u_i``:
        for the paper's homogeneous protocol the relative measurements
        ``zeta_i = sum_j a_ij (y_i - y_j)`` and relative protocol states
        ``psi_i = sum_j a_ij (w_i - w_j)`` (inputs ``zeta[k]``, ``psi[k]``);
        for the heterogeneous one its own ``y_i`` and the relative reference
        ``rho_i`` (inputs ``y[k]``, ``rho[k]``). The equations are in
        :func:`h2lmi.protocols.paper.controllers` and
        :func:`h2lmi.protocols.li2017.controllers`.

        Returns
        -------
        tuple of control.StateSpace
            One per follower, named ``controller i`` (1-based).

        Examples
        --------
        >>> import h2lmi
        >>> res = h2lmi.design(h2lmi.load_problem("paper-homogeneous"))
        >>> K = res.controllers()[0]
        >>> K.input_labels, K.output_labels
        (['zeta[1]', 'psi[1]', 'psi[2]', 'psi[3]'], ['u[1]'])
        """
        proto, problem = self._protocol_and_problem("controllers()")
        return proto.controller_statespaces(problem, self.F, self.G)

    def closed_loop(self):
        """The full error system, disturbances ``d`` to containment errors
        ``eps``, as a :class:`control.StateSpace`:
        ``control.norm(res.closed_loop(), 2) ** 2`` equals :attr:`J`.

        Examples
        --------
        >>> import control, h2lmi
        >>> res = h2lmi.design(h2lmi.load_problem("paper-homogeneous"))
        >>> sys = res.closed_loop()
        >>> bool(abs(control.norm(sys, 2) ** 2 / res.J - 1) < 1e-9)
        True
        """
        proto, problem = self._protocol_and_problem("closed_loop()")
        return proto.error_statespace(problem, self.F, self.G)

    def to_dict(self, *, matrices=True, checks=False, details=False):
        """JSON-friendly dict (``inf`` becomes ``None``).

        Parameters
        ----------
        matrices : bool
            Include the gains ``F`` and ``G``.
        checks : bool
            Include every floating-point check of the certificate (name,
            value, limit, passed).
        details : bool
            Include the method's record (:attr:`Design.data`: ``P``, ``Q``,
            ``c_p``, Li & Duan's ``c``, histories, stop reasons...).
        """
        d = {"kind": self.kind, "method": self.method,
             "protocol": self.design.protocol, "gamma": self.gamma,
             "status": self.status, "J": self.J, "J_rel_error": self.cost.rel_error,
             "h2_norm": self.h2_norm, "stable": self.stable}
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
        if details:
            d["details"] = self.design.data
        return jsonable(d)

    def save(self, path):
        """Write the design to ``path``: ``.json`` (what ``h2lmi tune -o``
        writes: :meth:`to_dict` with the checks and the method's record) or
        ``.mat`` (the same tree as MATLAB variables ``F``, ``G``, ``gamma``,
        ``J``, ``status``... plus ``P``, ``Q``, ``c_p`` / ``c`` where the
        method has them; heterogeneous gains are cell arrays).
        :func:`load_gains` reads both.

        Raises
        ------
        ProblemFileError
            Unknown extension, or the file cannot be written.
        """
        path = Path(path)
        doc = {**self.to_dict(checks=True, details=True),
               "environment": environment()}
        suffix = path.suffix.lower()
        if suffix == ".mat":
            top = {k: doc["details"][k] for k in _MAT_TOP
                   if k in (doc.get("details") or {})}
            save_mat(path, {**doc, **top})
            return
        if suffix != ".json":
            raise ProblemFileError(f"{path}: a design is written as .json or .mat")
        try:
            path.write_text(dumps(doc) + "\n")
        except OSError as exc:
            raise ProblemFileError(f"cannot write {path}: "
                                   f"{os_error_text(exc)}") from None

    def __repr__(self):
        return (f"Result(method={self.method!r}, gamma={self.gamma:.6g}, "
                f"status={self.status!r}, J={self.J:.6g}, "
                f"h2_norm={self.h2_norm:.6g})")


@dataclass(frozen=True, eq=False)
class SavedGains:
    """Gains read back from a design file (:func:`load_gains`).

    Attributes
    ----------
    F, G : ndarray or tuple of ndarray
    protocol : str
    method : str
        The method that made them (``"unknown"`` when the file does not say).
    kind : str or None
    """

    F: object
    G: object
    protocol: str = "paper"
    method: str = "unknown"
    kind: str | None = None


def _gain_matrix(path, name, value):
    """One gain matrix of a gains file, validated as the schema says (real
    numbers: no text, no true / false)."""
    if isinstance(value, np.ndarray):       # from a .mat file: already 2-D
        value = np.atleast_2d(value)
    try:
        return np.array(as_matrix(name, value))
    except InputError as exc:
        raise ProblemFileError(f"gains file {path}: {exc}") from None


def _gain_value(path, name, value, kind):
    if kind == "heterogeneous" or (isinstance(value, list) and value
                                   and not np.isscalar(value[0])
                                   and np.ndim(value[0]) == 2):
        if not isinstance(value, (list, tuple)):
            raise ProblemFileError(f"gains file {path}: {name} must be a list of "
                                   f"matrices, one per follower")
        return tuple(_gain_matrix(path, f"{name}[{i + 1}]", v)
                     for i, v in enumerate(value))
    return _gain_matrix(path, name, value)


def load_gains(path, problem=None):
    """Read the gains of a design file written by :meth:`Result.save` /
    ``h2lmi tune -o`` (``.json`` or ``.mat``).

    Parameters
    ----------
    path : str or Path
    problem : HomogeneousProblem or HeterogeneousProblem, optional
        When given, the file must be for a problem of the same kind.

    Returns
    -------
    SavedGains

    Raises
    ------
    ProblemFileError
        Unreadable file, no ``F`` / ``G``, or gains for the other kind.

    Examples
    --------
    >>> import os, tempfile, h2lmi
    >>> p = h2lmi.builtin_problem("paper-homogeneous")
    >>> path = os.path.join(tempfile.mkdtemp(), "gains.json")
    >>> h2lmi.design(p, "riccati").save(path)
    >>> saved = h2lmi.load_gains(path, p)
    >>> saved.method, round(h2lmi.h2_cost(p, saved.F, saved.G).J, 3)
    ('riccati', 10.867)
    """

    path = Path(path)
    raw = read_capped(path, "gains file", MAX_GAINS_BYTES)
    if path.suffix.lower() == ".mat":
        doc = load_mat(path, raw)
    else:
        doc = parse_document(raw, ".json", f"gains file {path}")
    if not isinstance(doc, dict) or "F" not in doc or "G" not in doc:
        raise ProblemFileError(f"gains file {path} must hold 'F' and 'G' (as "
                               f"written by h2lmi tune -o)")
    kind = doc.get("kind")
    if kind is not None and not isinstance(kind, str):
        raise ProblemFileError(f"gains file {path}: 'kind' must be a string")
    if problem is not None and kind is not None and kind != problem.kind:
        raise ProblemFileError(f"gains file {path} is for a {kind} problem, the "
                               f"problem is {problem.kind}")
    kind = kind or (problem.kind if problem is not None else None)
    protocol = doc.get("protocol", "paper")
    method = doc.get("method", "unknown")
    if not isinstance(protocol, str) or protocol not in PROTOCOLS:
        raise ProblemFileError(f"gains file {path}: unknown protocol {protocol!r}")
    return SavedGains(_gain_value(path, "F", doc["F"], kind),
                      _gain_value(path, "G", doc["G"], kind), protocol,
                      method if isinstance(method, str) else "unknown", kind)
