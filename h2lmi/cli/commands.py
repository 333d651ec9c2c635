"""The ``h2lmi`` subcommands: each ``cmd_NAME(args, out)`` returns the exit
code."""

from __future__ import annotations

import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from .._json import dumps, jsonable
from ..batch.report import load_report, report_figures, summarise, summary_table
from ..batch.spec import HETEROGENEOUS_KEYS, HOMOGENEOUS_KEYS, load_spec, spec_from_dict
from ..batch.sweep import run_sweep
from ..errors import H2LMIError, ParameterError, ProblemFileError, os_error_text
from ..evaluate.apriori import DEFAULT_DEGREE, a_priori_certificate
from ..evaluate.h2 import h2_cost
from ..evaluate.optimal import lower_bound
from ..methods.registry import design
from ..methods.result import load_gains
from ..model.graph import DENSE_EIG_LIMIT
from ..model.io import load_problem, save_problem
from ..protocols import get_protocol
from ..studies.compare import compare
from ..studies.figures import paper_figures, save, trajectory_figure
from ..studies.paper import reproduce
from ..studies.simulate import CONTAINMENT_TOLERANCE, simulate
from .format import describe, exactness, label, print_json, print_result

__all__ = ["DEFAULT_PROBLEM", "cmd_paper", "cmd_tune", "cmd_compare", "cmd_simulate",
           "cmd_certify", "cmd_check", "cmd_generate", "cmd_sweep", "cmd_report"]


DEFAULT_PROBLEM = "paper-homogeneous"


def cmd_paper(args, out):
    """Reproduce Section 5."""

    if args.figures:
        try:
            paths = paper_figures(
                # the bar on a terminal; a log gets the progress lines only
                args.figures, samples=args.samples, bar=sys.stderr.isatty(),
                progress=lambda line: print(f"  {line}", file=sys.stderr),
                workers=args.workers or os.cpu_count() or 1)
        except OSError as exc:
            raise ProblemFileError(f"cannot write figures to {args.figures}: "
                                   f"{os_error_text(exc)}") from None
        print(f"wrote {len(paths)} files to {args.figures}", file=sys.stderr)
    rep = reproduce()
    if args.json:
        print_json(rep.to_dict(), out)
    else:
        print("Section 5 of Gao, Jiao, Li, Hirche, 'H2 suboptimal containment "
              "control', recomputed (delta = eta = 1e-3)\n", file=out)
        print(rep.table(), file=out)
        ho, he = rep.homogeneous, rep.heterogeneous
        print(f"\nNot printed by the paper: exact J = {ho.J:.6g} (homogeneous, "
              f"bound {ho.status}), J = {he.J:.6g} (heterogeneous, bound "
              f"{he.status}).", file=out)
        print("All printed numbers reproduced." if rep.all_agree else
              "SOME PRINTED NUMBERS WERE NOT REPRODUCED.", file=out)
    return 0 if rep.all_agree else 1


def _check_output(path, suffixes):
    """Refuse an output file type before any work is done."""
    if path is not None and Path(path).suffix.lower() not in suffixes:
        raise ParameterError(f"-o {path}: write {' or '.join(suffixes)}")


def _descent_options(args):
    return {"maxiter": args.maxiter, "gain_cap": args.gain_cap,
            "lb_rtol": args.lb_rtol, "random_starts": args.random_starts,
            "seed": args.seed}


def _solver_options(args):
    return {"solver": args.solver, "tol_feas": args.tol, "tol_gap_abs": args.tol,
            "tol_gap_rel": args.tol, "rel_margin": args.rel_margin,
            "max_alternations": args.max_alternations, "fallback": args.fallback,
            "solver_threads": args.solver_threads}


def cmd_tune(args, out):
    """One design."""
    source = args.file or DEFAULT_PROBLEM
    problem = load_problem(source)
    opts = {"delta": args.delta, "eta": args.eta, "c_p": args.c_p}
    if args.method != "riccati":
        opts.update(_solver_options(args))
    elif any(v is not None for v in _solver_options(args).values()):
        raise ParameterError("solver options apply to the LMI methods, not to "
                             "--method riccati")
    opts.update(_descent_options(args))
    _check_output(args.output, (".json", ".mat"))
    res = design(problem, args.method, **opts)
    note = ""
    if res.lower_bound is None:

        try:
            res = replace(res, lower_bound=lower_bound(problem))
        except H2LMIError as exc:
            note = f"no lower bound: {exc}"
    doc = res.to_dict(checks=args.checks, details=args.details)
    if args.output:
        res.save(args.output)
    if args.json:
        print_json(doc, out)
    else:
        print_result(res, describe(problem, label(source)), out, note)
    return 0


def cmd_compare(args, out):
    """Every method on one problem."""

    source = args.file or DEFAULT_PROBLEM
    problem = load_problem(source)
    methods = None if args.methods is None else [
        m.strip() for m in args.methods.split(",")]
    progress = None
    if not args.json and sys.stderr.isatty():
        progress = lambda m: print(f"  running {m} ...", file=sys.stderr)  # noqa: E731
    _check_output(args.output, (".json", ".csv", ".mat"))
    comp = compare(problem, methods, progress=progress, delta=args.delta,
                   eta=args.eta, **_solver_options(args), **_descent_options(args))
    if args.output:
        comp.save(args.output)
    if args.json:
        print_json(comp.to_dict(), out)
    else:
        print(describe(problem, label(source)) + "\n", file=out)
        print(comp.table(), file=out)
    return 0


def cmd_simulate(args, out):
    """Simulate a design; containment check without noise."""

    source = args.file or DEFAULT_PROBLEM
    problem = load_problem(source)
    method, protocol, F, G, cost = _simulated_gains(args, problem)
    kw = dict(protocol=protocol, t_final=args.t_final,
              sample_time=args.sample_time, noise_amplitude=args.noise_amplitude,
              seed=args.seed)
    quiet = simulate(problem, F, G, noise=False, **kw)
    noisy = None if args.no_noise else simulate(problem, F, G, **kw)
    d0 = float(quiet.hull_distance[0].max())
    doc = {"kind": problem.kind, "method": method, "gains": args.gains,
           "protocol": protocol, "J": cost.J, "J_rel_error": cost.rel_error,
           "h2_norm": cost.h2_norm, "t_final": float(quiet.t[-1]),
           "sample_time": float(quiet.t[1] - quiet.t[0]),
           "containment": {"initial_hull_distance": d0,
                           "final_hull_distance": quiet.final_hull_distance,
                           "tolerance": CONTAINMENT_TOLERANCE,
                           "converged": bool(quiet.final_hull_distance
                                             <= CONTAINMENT_TOLERANCE
                                             * max(d0, 1e-300))}}
    if noisy is not None:
        doc["with_noise"] = {
            "noise_amplitude": noisy.noise_amplitude,
            "final_hull_distance": noisy.final_hull_distance,
            "max_abs_eps_second_half": float(np.abs(
                noisy.outputs["eps"][len(noisy.t) // 2:]).max()),
            "rms_eps_second_half": float(np.sqrt(np.mean(
                noisy.outputs["eps"][len(noisy.t) // 2:] ** 2)))}
    if args.figures:
        stem = Path(args.figures) / f"{problem.name or 'problem'}_{method}"
        try:
            for tr, tag in ((quiet, "containment"), (noisy, "noise")):
                if tr is None:
                    continue
                head = (f"{problem.name or label(source)}: {method} design, "
                        + ("without noise" if tr is quiet else "with noise"))
                lab = [f"||T||_H2 = {cost.h2_norm:.4g}"]
                save(trajectory_figure([tr], lab, title=head), f"{stem}_{tag}")
                save(trajectory_figure([tr], lab, what="eps", title=head),
                     f"{stem}_{tag}_eps")
        except OSError as exc:
            raise ProblemFileError(f"cannot write figures to {args.figures}: "
                                   f"{os_error_text(exc)}") from None
        doc["figures"] = str(args.figures)
    if args.json:
        print_json(jsonable(doc), out)
        return 0
    c_ = doc["containment"]
    print(f"{describe(problem, label(source))}", file=out)
    print(f"method {method} ({protocol} protocol"
          + (f", gains from {args.gains}" if args.gains else "")
          + f"), ||T||_H2 = {cost.h2_norm:.6g}", file=out)
    print(f"without noise: hull distance {c_['initial_hull_distance']:.4g} at t = 0 "
          f"-> {c_['final_hull_distance']:.3g} at t = {doc['t_final']:g} "
          f"({'containment reached' if c_['converged'] else 'NOT converged'})",
          file=out)
    if noisy is not None:
        w = doc["with_noise"]
        print(f"with noise: final hull distance {w['final_hull_distance']:.4g}, "
              f"rms eps over the second half {w['rms_eps_second_half']:.4g}", file=out)
    return 0


def _simulated_gains(args, problem):
    """``(method, protocol, F, G, cost)`` of ``simulate``: a new design, or
    the gains of ``--gains``."""

    if args.gains is None:
        res = design(problem, args.method or "riccati")
        return res.method, res.design.protocol, res.F, res.G, res.cost
    if args.method is not None:
        raise ParameterError("give --method or --gains, not both (--gains "
                             "reuses a design instead of making one)")
    g = load_gains(args.gains, problem)
    return (g.method, g.protocol, g.F, g.G,
            h2_cost(problem, g.F, g.G, protocol=g.protocol))


def _read_gains(path, problem):
    """``F, G`` of the paper's protocol from a ``tune -o`` file."""

    g = load_gains(path, problem)
    if not get_protocol(g.protocol).observer_form:
        raise ParameterError(f"gains file {path} holds {g.protocol} gains; "
                             f"certify handles the paper's protocol")
    return g.F, g.G


def cmd_certify(args, out):
    """The a-priori certificate of given gains."""


    source = args.file or DEFAULT_PROBLEM
    problem = load_problem(source)
    if problem.kind != "homogeneous":
        raise ParameterError("certify handles homogeneous problems (the "
                             "heterogeneous bounds are exact per follower)")
    F, G = _read_gains(args.gains, problem)
    graphs = None
    if args.graphs:
        graphs = [problem.graph] + [load_problem(f).graph for f in args.graphs]
    t0 = time.perf_counter()
    degree = DEFAULT_DEGREE if args.degree is None else args.degree
    cert = a_priori_certificate(problem, F, G, degree=degree, form=args.form,
                                graphs=graphs)
    if cert.status == "not-applicable" and "Hurwitz" in cert.reason:
        raise ParameterError(f"the gains do not stabilize the network: "
                             f"{cert.reason}")
    doc = cert.to_dict()
    doc["seconds"] = time.perf_counter() - t0
    if args.exact:
        if problem.n_followers > DENSE_EIG_LIMIT:
            raise ParameterError(f"--exact needs all eigenvalues of L1; the graph "
                                 f"has {problem.n_followers} > {DENSE_EIG_LIMIT} "
                                 f"followers")
        cost = h2_cost(problem, F, G)
        doc["J"], doc["J_rel_error"] = cost.J, cost.rel_error
    if args.json:
        print_json(jsonable(doc), out)
    else:
        p = lambda k, v: print(f"{k:<16}{v}", file=out)  # noqa: E731
        p("problem", describe(problem, label(source)))
        p("gains", args.gains)
        if cert.certified:
            p("a-priori gamma", f"{cert.gamma:.6g}   (certified, degree "
                                f"{cert.degree}, {cert.terms['form']} form)")
        else:
            p("a-priori gamma", f"none ({cert.status}: {cert.reason})")
        if "J" in doc:
            p("J", f"{doc['J']:.6g}   ({exactness(cost)})"
                   + (f"; gamma / J = {cert.gamma / doc['J']:.6g}"
                      if cert.certified and doc["J"] > 0 else ""))
        for s in cert.spectra:
            p("graph", f"M = {s.n_followers}, l_1 >= {s.lambda_min:.6g}, "
                       f"l_M <= {s.lambda_max:.6g} ({s.enclosure}), tr(L1^k) = "
                       + ", ".join(f"{m:.6g}" for m in s.moments))
        p("seconds", f"{doc['seconds']:.3f}")
    return 0 if cert.certified else 3


def cmd_check(args, out):
    """Validate a problem file."""
    problem = load_problem(args.file)
    g = problem.graph
    print(f"{describe(problem, label(args.file))}: valid", file=out)
    if g.directed:
        re = g.complex_eigenvalues.real
        spectrum = (f"directed, eigenvalues of L1 with real parts "
                    f"{re.min():.6g} .. {re.max():.6g}; every follower is "
                    f"reachable from a leader")
    else:
        spectrum = (f"l_1 = {g.lambda_min:.6g}, l_M = {g.lambda_max:.6g}; "
                    f"Assumption 1 holds")
    print(f"graph: {g.n_followers} followers, "
          f"{'?' if g.n_leaders is None else g.n_leaders} leaders, {spectrum}",
          file=out)
    return 0


def _spec_with_overrides(args):
    """The spec of ``h2lmi generate``: a spec file and/or command-line
    options (options win)."""

    data = (load_spec(args.spec).to_dict() if args.spec else
            {"sweep": {"name": "instances", "kind": args.kind or "homogeneous"},
             "instance": {}})
    sw, inst = data["sweep"], data["instance"]
    if args.kind and args.spec and args.kind != sw["kind"]:
        raise ParameterError(f"--kind {args.kind} contradicts the spec's kind "
                             f"{sw['kind']}")
    sw["instances"] = args.count if args.count is not None else sw.get("instances", 1)
    if args.seed is not None:
        sw["seed"] = args.seed
    sw.pop("methods", None)
    for key in ("n", "followers", "leaders", "family"):
        v = getattr(args, key)
        if v is not None:
            inst[key] = v
    if not args.spec:
        keys = (HOMOGENEOUS_KEYS if sw["kind"] == "homogeneous"
                else HETEROGENEOUS_KEYS)
        data["instance"] = {k: v for k, v in inst.items() if k in keys}
    data["options"] = {}
    return spec_from_dict(data, where=args.spec or "options")


def cmd_generate(args, out):
    """Write seeded random instances as problem files."""

    spec = _spec_with_overrides(args)
    outdir = Path(args.out)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ProblemFileError(f"cannot create {outdir}: "
                               f"{os_error_text(exc)}") from None
    written, failed = 0, 0
    for i in range(spec.instances):
        inst = spec.instance_at(i)
        if inst.problem is None:
            failed += 1
            print(f"h2lmi: instance {i}: {inst.error}", file=sys.stderr)
            continue
        save_problem(inst.problem, outdir / f"{spec.name}-{i:04d}.json")
        written += 1
    print(f"wrote {written} {spec.kind} instances to {outdir} (seed {spec.seed}"
          + (f"; {failed} could not be drawn" if failed else "") + ")", file=out)
    return 0 if written else 3


def cmd_sweep(args, out):
    """Every (instance, method) of a spec; resumable."""

    spec = load_spec(args.spec)
    try:
        run = run_sweep(spec, args.out, executor=args.executor,
                        workers=args.workers, scheduler=args.scheduler,
                        limit=args.limit, retry_errors=args.retry_errors,
                        progress=False if args.quiet else None)
    except KeyboardInterrupt:
        print(f"h2lmi: interrupted; the finished rows are in {args.out}; run "
              f"the same command again to resume", file=sys.stderr)
        return 130
    print(f"{args.out}: {len(run.rows)} rows ({run.computed} computed now, "
          f"{run.reused} kept from before) in {run.seconds:.1f} s; "
          f"{len(run.errors)} error rows", file=out)
    if run.outside:
        print(f"h2lmi: note: {run.outside} rows of {args.out} are outside this "
              f"spec ({spec.instances} instances, methods "
              f"{', '.join(spec.methods)}): kept from an earlier, larger run and "
              f"included in the table and the summary", file=sys.stderr)
    if not args.quiet:
        print("\n" + summary_table(list(run.rows)), file=out)
    return 0


def cmd_report(args, out):
    """Summary tables and figures of a results table."""

    rows, text = load_report(args.results)
    if args.json:
        print(dumps(jsonable([s.to_dict() for s in summarise(rows)])), file=out)
    else:
        print(text, file=out)
    if args.figures:
        try:
            paths = report_figures(rows, args.figures)
        except OSError as exc:
            raise ProblemFileError(f"cannot write figures to {args.figures}: "
                                   f"{os_error_text(exc)}") from None
        print(f"wrote {len(paths)} files to {args.figures}", file=sys.stderr)
    return 0

