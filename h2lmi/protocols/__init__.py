"""The protocols: the closed-loop systems a pair of gains ``(F, G)`` defines.

Everything that needs a protocol's systems (exact costs, certificates,
simulation, extended-precision references) asks :func:`get_protocol` for
a :class:`Protocol` instead of switching on its name:

- ``"paper"`` (:mod:`h2lmi.protocols.paper`): the paper's observer-based
  protocols, homogeneous and heterogeneous;
- ``"li2017"`` (:mod:`h2lmi.protocols.li2017`): Li & Duan's observer-type
  containment protocol (homogeneous), gains ``F = K``, ``G = c L``.
"""

from __future__ import annotations

from ..errors import ParameterError
from .base import ClosedLoop, Protocol
from .li2017 import LI2017
from .paper import PAPER

__all__ = ["Protocol", "ClosedLoop", "PROTOCOLS", "get_protocol"]

#: Protocol name -> :class:`Protocol`.
PROTOCOLS = {p.name: p for p in (PAPER, LI2017)}


def get_protocol(name, kind=None):
    """The :class:`Protocol` called ``name``.

    Parameters
    ----------
    name : str
        ``"paper"`` or ``"li2017"``.
    kind : {"homogeneous", "heterogeneous"}, optional
        When given, the protocol must apply to problems of this kind.

    Raises
    ------
    ParameterError
        Unknown name, or a protocol that does not apply to ``kind``.
    """
    if isinstance(name, Protocol):
        proto = name
    elif not isinstance(name, str) or name not in PROTOCOLS:
        raise ParameterError(f"unknown protocol {name!r} (use "
                             f"{' or '.join(repr(k) for k in PROTOCOLS)})")
    else:
        proto = PROTOCOLS[name]
    if kind is not None and kind not in proto.kinds:
        raise ParameterError(f"the {proto.name} protocol applies to "
                             f"{' and '.join(proto.kinds)} problems, not {kind} ones")
    return proto
