"""One sweep instance in a worker: draw it, run each method, evaluate and
certify the designs, and return its rows (a failure is an error row, never
an exception)."""

from __future__ import annotations

import json
import math
import time

from .._environment import environment_key
from .._version import __version__
from ..errors import (
    H2LMIError,
)
from ..evaluate.optimal import lower_bound
from ..methods.details import summarise_reasons
from ..methods.registry import METHODS, design
from ..methods.result import ratio_to_lower_bound
from ..studies.certificates import side_certificates
from .results import normalise
from .spec import spec_from_dict

__all__ = ["run_instance", "error_text"]


# ------------------------------------------------------------------ workers
def _nan_if_none(x):
    return math.nan if x is None else x


def _base_row(spec, inst):
    p = dict(inst.params)
    if spec.kind == "homogeneous":
        n = int(p.get("n", -1))
    else:
        n = max((d[0] for d in p.get("dims", [])), default=-1)
    return {"spec": spec.fingerprint, "h2lmi_version": __version__,
            "environment": environment_key(), "instance": inst.index, "kind": spec.kind,
            "family": p.get("family", ""), "followers": p.get("followers", -1),
            "leaders": p.get("leaders", -1), "n": n,
            "params": json.dumps(p, sort_keys=True)}


def error_text(exc):
    text = " ".join(str(exc).split())
    if isinstance(exc, H2LMIError):
        return f"{type(exc).__name__}: {text}"
    return f"internal error {type(exc).__name__}: {text}"


def run_instance(spec_data, index, methods):
    """Rows of instance ``index`` for ``methods`` (what a worker runs).

    Parameters
    ----------
    spec_data : dict
        :meth:`SweepSpec.to_dict` (plain data travels to workers).
    index : int
    methods : sequence of str

    Returns
    -------
    list of dict
        One row per method, never raising for a failing design.
    """

    spec = spec_from_dict(spec_data)
    inst = spec.instance_at(index)
    base = _base_row(spec, inst)
    if inst.problem is None:
        return [normalise({**base, "method": m, "status": "error",
                           "error": inst.error}) for m in methods]
    try:
        lb = float(lower_bound(inst.problem))
    except H2LMIError:
        lb = math.nan
    rows, done = [], []
    for m in methods:
        row = {**base, "method": m, "lower_bound": lb}
        t0 = time.perf_counter()
        # a method that takes starting gains starts from the designs this
        # instance already has (as compare does)
        opts = METHODS[m].with_starts(spec.kind, spec.options.get(m, {}), done)
        try:
            res = design(inst.problem, m, **opts)
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException as exc:  # a failing design is a row, not a crash
            row.update(status="error", error=error_text(exc),
                       seconds=time.perf_counter() - t0)
            rows.append(normalise(row))
            continue
        done.append(res)
        data = res.design.data
        J = res.J
        row.update(status=res.status, gamma=res.gamma, J=J, h2_norm=res.h2_norm,
                   J_rel_error=res.cost.rel_error, stable=res.stable,
                   seconds=res.seconds,
                   eval_seconds=res.eval_seconds,
                   J_over_lower_bound=_nan_if_none(ratio_to_lower_bound(J, lb)),
                   gamma_over_J=(res.gamma / J if 0 < J < math.inf else math.nan),
                   solver_status=summarise_reasons(data.get("solver_statuses") or ()),
                   stop_reason=str(data.get("stop_reason") or ""))
        if spec.certificates:
            try:
                extra = side_certificates(inst.problem, res)
            except (KeyboardInterrupt, SystemExit):
                raise
            except BaseException:   # the design row stands without them
                extra = {}
            row.update(a_priori_gamma=extra.get("a_priori_gamma"),
                       a_posteriori_gamma=extra.get("a_posteriori_gamma"))
        rows.append(normalise(row))
    return rows
