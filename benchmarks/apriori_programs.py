"""The a-priori certificate programs: cvxpy's formulation and the direct one.

Run ``python -m benchmarks.apriori_programs [--instances 30] [--save STEM]``.

Collects every control-part program
(:func:`h2lmi.evaluate.apriori_program._control_part`
calls) that ``certified`` and the side certificates of ``riccati``,
``lmi-free`` and ``descent`` solve on the first ``--instances`` instances of
``benchmarks/specs/families.toml``, then solves each, with its floor
attempts and re-verification unchanged, by

- ``cvxpy``: the previous formulation, kept here: symmetric cvxpy variables,
  ``Z >> floor I`` on PSD-typed Gram variables, the coefficient identities
  as full ``n x n`` equalities, compiled by cvxpy for Clarabel;
- ``direct / 200``: :func:`h2lmi.evaluate.apriori_program.certificate_program`
  (upper-triangle equalities, off-diagonal rows times ``sqrt 2``, one PSD
  cone per Gram matrix) passed to Clarabel directly, at most 200
  iterations (``SolverSettings.max_iter``);
- ``direct / 100``: as h2lmi runs it, at most 100 iterations
  (``SolverSettings.certificate_max_iter``).

All variants share the floor attempts, including the stop when a raised
floor leaves the proof's residual / eigenvalue ratio nearly unchanged
(:data:`h2lmi.evaluate.apriori.STAGNATION`).

Per variant: programs that verified, total time, and the certified bound
against the cvxpy formulation's where both verified.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

SPEC = Path(__file__).parent / "specs" / "families.toml"

VARIANTS = (("cvxpy", None), ("direct / 200", 200), ("direct / 100", 100))


def collect(instances, first=0):
    """The control-part inputs of families instances ``first, ...,
    first + instances - 1``: ``(fam, spectra, degree, q_filter, settings)``
    tuples."""
    import h2lmi.evaluate.apriori as ap
    from h2lmi import design
    from h2lmi.batch.spec import load_spec
    from h2lmi.errors import H2LMIError
    from h2lmi.studies.certificates import side_certificates

    cases = []
    orig = ap._control_part

    def record(fam, spectra, degree, q, settings):
        cases.append((fam, spectra, degree, q, settings))
        return orig(fam, spectra, degree, q, settings)

    spec = load_spec(SPEC)
    ap._control_part = record
    try:
        for i in range(first, first + instances):
            problem = spec.instance_at(i).problem
            if problem is None:
                continue
            for method in ("certified", "riccati", "lmi-free", "descent"):
                try:
                    r = design(problem, method)
                    if method != "certified":
                        side_certificates(problem, r)
                except H2LMIError:
                    pass
    finally:
        ap._control_part = orig
    return cases


def previous_program(ft, lM, a, d, mus, qterm, onorm, floor):
    """The previous cvxpy formulation: ``(problem, unpack)``."""
    import cvxpy as cp

    from h2lmi.evaluate.lukacs import gram_sizes, lukacs_coefficients
    from h2lmi.evaluate.mode_family import _pi_polynomial, mode_polynomial

    n = ft.n
    D = max(d, 2) + 1
    Ps = [cp.Variable((n, n), symmetric=True) for _ in range(d + 1)]
    coeffs = mode_polynomial(ft, Ps, lM)
    grams = [cp.Variable((n * (s + 1), n * (s + 1)), PSD=True) for s in gram_sizes(D)]
    rep = lukacs_coefficients(grams, D, n, a, 1.0)
    cons = [Z >> floor * np.eye(Z.shape[0]) for Z in grams]
    cons += [coeffs[p] == rep[p] for p in range(D + 1)
             if not (np.isscalar(coeffs[p]) and np.isscalar(rep[p]))]
    pi = _pi_polynomial(Ps)
    grams2 = [cp.Variable((n * (s + 1), n * (s + 1)), PSD=True) for s in gram_sizes(d)]
    rep2 = lukacs_coefficients(grams2, d, n, a, 1.0)
    cons += [Z >> floor * np.eye(Z.shape[0]) for Z in grams2]
    cons += [pi[p] == rep2[p] for p in range(d + 1)]
    ctrl = [sum(mu[4 - j] * cp.trace(ft.Min @ Ps[j]) for j in range(d + 1))
            for mu in mus]
    tau = cp.Variable()
    cons += [tau >= (c + qt / lM**4) / onorm for c, qt in zip(ctrl, qterm)]
    problem = cp.Problem(cp.Minimize(tau), cons)

    def unpack(x, s):
        return ([(P.value + P.value.T) / 2 for P in Ps], [Z.value for Z in grams],
                [Z.value for Z in grams2])
    return problem, unpack


def _solve_with(variant, monkey):
    """Patch the control part's program and solver for one variant."""
    import h2lmi.evaluate.apriori_program as ap
    from h2lmi.errors import SolverError
    from h2lmi.linalg.conic import solve_conic
    from h2lmi.linalg.sdp import solve

    name, iters = variant
    if iters is None:
        def program(*args):
            prob, unpack = previous_program(*args)
            return ("cvxpy", prob), unpack

        def solver(prob, settings, what, **_):
            solve(prob[1], settings, what)
            if any(v.value is None for v in prob[1].variables()):
                raise SolverError("the solver returned no values")
            return None, None
        monkey(ap, "certificate_program", program)
        monkey(ap, "solve_conic", solver)
    else:
        monkey(ap, "solve_conic",
               lambda prob, settings, what, **kw: solve_conic(
                   prob, settings, what, max_iter=iters))


def run(instances=30, first=0, out=print):
    """Solve the collected programs by every variant; one summary row per
    variant."""
    import h2lmi.evaluate.apriori as ap
    from h2lmi.errors import H2LMIError

    cases = collect(instances, first)
    out(f"{len(cases)} control-part programs from families instances {first} to "
        f"{first + instances - 1}")
    results = {}
    for variant in VARIANTS:
        saved = []
        _solve_with(variant, lambda mod, attr, value, saved=saved: (
            saved.append((mod, attr, getattr(mod, attr))), setattr(mod, attr, value)))
        try:
            rows = []
            for fam, spectra, degree, q, settings in cases:
                t0 = time.perf_counter()
                try:
                    gamma = ap._control_part(fam, spectra, degree, q, settings)[1]
                except H2LMIError:
                    gamma = None
                rows.append((gamma, time.perf_counter() - t0))
        finally:
            for mod, attr, value in reversed(saved):
                setattr(mod, attr, value)
        results[variant[0]] = rows
    base = results["cvxpy"]
    out(f"{'variant':20s} verified   time s   bound / cvxpy's (both verified): "
        f"max     min   >1e-3  <-1e-3")
    summary = []
    for name, rows in results.items():
        ok = sum(g is not None for g, _ in rows)
        t = sum(s for _, s in rows)
        rat = [g / b[0] for (g, _), b in zip(rows, base)
               if g is not None and b[0] is not None] or [np.nan]
        summary.append({"variant": name, "verified": ok, "programs": len(rows),
                        "seconds": t, "max_ratio": max(rat), "min_ratio": min(rat),
                        "worse": sum(r > 1.001 for r in rat),
                        "better": sum(r < 0.999 for r in rat)})
        out(f"{name:20s} {ok:4d}/{len(rows):<4d} {t:7.1f}   {max(rat):32.4f} "
            f"{min(rat):7.4f} {sum(r > 1.001 for r in rat):6d} "
            f"{sum(r < 0.999 for r in rat):6d}")
    return summary


def main(argv=None):
    from benchmarks.record import Recorder
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--instances", type=int, default=30)
    p.add_argument("--save", metavar="STEM", help="write STEM.txt and STEM.json")
    args = p.parse_args(argv)
    rec = Recorder(args.save) if args.save else print
    rows = run(args.instances, out=rec)
    if args.save:
        rec.save(programs=rows)


if __name__ == "__main__":
    main()
