"""A simulation scenario: initial states, disturbance and noise settings.

The ``"simulation"`` table of a problem file; :func:`h2lmi.studies.simulate.simulate`
runs it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import as_matrix, positive_scalar
from ..errors import ProblemFileError

__all__ = ["Scenario"]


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
    t_final : float or None
        Simulated time; ``None`` (the default) lets the simulation choose
        one that fits the slowest closed-loop mode
        (:func:`h2lmi.studies.simulate.default_t_final`).
    sample_time : float
    """

    followers: tuple = None
    leaders: np.ndarray = None
    observer: tuple = None
    reference: np.ndarray = None
    E: object = None
    noise_amplitude: float = 1.0
    t_final: float | None = None
    sample_time: float = 0.01

    @classmethod
    def from_dict(cls, d):
        """From the ``"simulation"`` table of a problem file."""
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
        out["noise_amplitude"] = self.noise_amplitude
        if self.t_final is not None:
            out["t_final"] = self.t_final
        out["sample_time"] = self.sample_time
        return out
