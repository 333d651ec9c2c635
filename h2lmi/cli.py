"""Command-line interface: ``h2lmi paper | tune | compare | certify | simulate |
check | generate | sweep | report``.

Exit codes: 0 success; 2 bad input (malformed file, violated assumption,
bad option); 3 numerical failure (no stabilizing Riccati solution, solver
failure, failed certificate). Errors are one line on stderr, never a
traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
import textwrap
from pathlib import Path

import numpy as np

from . import __version__
from ._environment import environment, environment_text
from ._json import dumps, jsonable
from .errors import H2LMIError, ParameterError, ProblemFileError, os_error_text
from .methods.registry import METHODS, design
from .model.io import BUILTIN_PROBLEMS, load_problem

__all__ = ["main"]

DEFAULT_PROBLEM = "paper-homogeneous"


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit code 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _fmt_matrix(X, indent):
    """Rows of ``X`` with 6 significant digits, decimal points aligned in
    each column."""
    X = np.atleast_2d(np.asarray(X, float))
    cells = [[f"{v:.6g}" for v in r] for r in X]
    split = [[c.partition(".") if "." in c else (c, "", "") for c in r]
             for r in cells]
    cols = range(X.shape[1])
    wl = [max(len(r[j][0]) for r in split) for j in cols]
    wr = [max(len(r[j][1] + r[j][2]) for r in split) for j in cols]
    rows = ["[" + "  ".join((a.rjust(wl[j]) + b + c).ljust(wl[j] + wr[j])
                            for j, (a, b, c) in enumerate(r)) + "]"
            for r in split]
    return ("\n" + " " * indent).join(rows)


def _describe(problem, label):
    if problem.kind == "homogeneous":
        a = problem.agent
        return (f"{label} (homogeneous, M = {problem.n_followers} followers, "
                f"n = {a.n}, m = {a.m}, r = {a.r}, p = {a.p})")
    dims = sorted({f.n for f in problem.followers})
    n_i = (f"n_i = {dims[0]}" if len(dims) == 1 else
           f"n_i in {{{', '.join(map(str, dims))}}}")
    return (f"{label} (heterogeneous, M = {problem.n_followers} followers, "
            f"{n_i}, leader dimension {problem.leader.dim})")


_STATUS_TEXT = {
    "certified": "certified: a valid theorem, re-verified in floating point",
    "claimed": "claimed: the paper's Theorem 7/8 reduction, not valid in "
               "general (docs/theory.md s. 3); holds here",
    "violated": "VIOLATED: the exact J exceeds the paper's claimed bound",
}


def _exactness(cost):
    """How exact a J is, in words (:attr:`h2lmi.H2Cost.rel_error`)."""
    if cost.exact:
        return f"exact: estimated relative error {cost.rel_error:.0e}"
    return "python-control's full-system value; its accuracy is not estimated"


def _print_result(res, label, out, lower_bound_note=""):
    p = lambda k, v: print(f"{k:<10}{v}", file=out)  # noqa: E731
    p("problem", label)
    p("method", res.method)
    p("gamma", f"{res.gamma:.6g}   ({_STATUS_TEXT[res.status]})")
    for name, val in res.design.bounds.items():
        if val != res.gamma:
            p("", f"{name} bound: {val:.6g}")
    if res.stable:
        p("J", f"{res.J:.6g}   ({_exactness(res.cost)}; ||T||_H2 = "
               f"{res.h2_norm:.6g})")
    else:
        p("J", f"inf   (closed loop not internally stable: {res.cost.detail})")
    if res.kind == "homogeneous":
        p("F", _fmt_matrix(res.F, 10))
        p("G", _fmt_matrix(res.G, 10))
    else:
        for i, (F, G) in enumerate(zip(res.F, res.G)):
            p(f"F_{i + 1}", _fmt_matrix(F, 10))
            p(f"G_{i + 1}", _fmt_matrix(G, 10))
    data = res.design.data
    if "lmi_steps" in data:
        p("lmi", f"{data['lmi_steps']} verified LMI steps in "
                 f"{data['iterations']} alternations; {data['stop_reason']}")
    if res.lower_bound is not None:
        p("", f"J / lower bound = {res.ratio_to_lower_bound:.6g}   (lower bound "
              f"{res.lower_bound:.6g}: no protocol of this form does better)")
    else:
        p("", f"J / lower bound: - ({lower_bound_note or 'not computed'})")
    ncheck = len(res.design.certificate.checks)
    p("checks", f"{ncheck} floating-point checks passed")
    p("seconds", f"{res.seconds:.4f} design + {res.eval_seconds:.4f} exact "
                 f"evaluation")


def _label(source):
    return source if source in BUILTIN_PROBLEMS else str(source)


def cmd_paper(args, out):
    """Reproduce Section 5."""
    from .studies.paper import reproduce

    if args.figures:
        from .studies.figures import paper_figures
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
        _print_json(rep.to_dict(), out)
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
        from dataclasses import replace

        from .evaluate.optimal import lower_bound
        try:
            res = replace(res, lower_bound=lower_bound(problem))
        except H2LMIError as exc:
            note = f"no lower bound: {exc}"
    doc = res.to_dict(checks=args.checks, details=args.details)
    if args.output:
        res.save(args.output)
    if args.json:
        _print_json(doc, out)
    else:
        _print_result(res, _describe(problem, _label(source)), out, note)
    return 0


def cmd_compare(args, out):
    """Every method on one problem."""
    from .studies.compare import compare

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
        _print_json(comp.to_dict(), out)
    else:
        print(_describe(problem, _label(source)) + "\n", file=out)
        print(comp.table(), file=out)
    return 0


def cmd_simulate(args, out):
    """Simulate a design; containment check without noise."""
    from .studies.simulate import CONTAINMENT_TOLERANCE, simulate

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
        from .studies.figures import save, trajectory_figure
        stem = Path(args.figures) / f"{problem.name or 'problem'}_{method}"
        try:
            for tr, tag in ((quiet, "containment"), (noisy, "noise")):
                if tr is None:
                    continue
                head = (f"{problem.name or _label(source)}: {method} design, "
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
        _print_json(jsonable(doc), out)
        return 0
    c_ = doc["containment"]
    print(f"{_describe(problem, _label(source))}", file=out)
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
    from .evaluate.h2 import h2_cost
    from .methods.result import load_gains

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
    from .methods.result import load_gains
    from .protocols import get_protocol

    g = load_gains(path, problem)
    if not get_protocol(g.protocol).observer_form:
        raise ParameterError(f"gains file {path} holds {g.protocol} gains; "
                             f"certify handles the paper's protocol")
    return g.F, g.G


def cmd_certify(args, out):
    """The a-priori certificate of given gains."""
    import time

    from .evaluate.apriori import DEFAULT_DEGREE, a_priori_certificate
    from .model.graph import DENSE_EIG_LIMIT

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
        from .evaluate.h2 import h2_cost
        cost = h2_cost(problem, F, G)
        doc["J"], doc["J_rel_error"] = cost.J, cost.rel_error
    if args.json:
        _print_json(jsonable(doc), out)
    else:
        p = lambda k, v: print(f"{k:<16}{v}", file=out)  # noqa: E731
        p("problem", _describe(problem, _label(source)))
        p("gains", args.gains)
        if cert.certified:
            p("a-priori gamma", f"{cert.gamma:.6g}   (certified, degree "
                                f"{cert.degree}, {cert.terms['form']} form)")
        else:
            p("a-priori gamma", f"none ({cert.status}: {cert.reason})")
        if "J" in doc:
            p("J", f"{doc['J']:.6g}   ({_exactness(cost)})"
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
    print(f"{_describe(problem, _label(args.file))}: valid", file=out)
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
    from .batch.spec import (
        HETEROGENEOUS_KEYS,
        HOMOGENEOUS_KEYS,
        load_spec,
        spec_from_dict,
    )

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
    from .model.io import save_problem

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
    from .batch.report import summary_table
    from .batch.spec import load_spec
    from .batch.sweep import run_sweep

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
    from .batch.report import load_report, report_figures, summarise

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


EXIT_CODES = ("exit codes: 0 success; 2 bad input (malformed file, violated "
              "assumption, bad option); 3 numerical failure (no stabilizing "
              "solution, solver failure, failed certificate); 130 interrupted. "
              "Errors are one line on stderr.")


def _add_solver_arguments(p):
    g = p.add_argument_group("LMI solver (methods lmi, lmi-free, certified)")
    g.add_argument("--solver", help="cvxpy solver (default: CLARABEL; SCS as a "
                   "cross-check)")
    g.add_argument("--tol", type=float, help="solver feasibility and gap "
                   "tolerances (default: 1e-8)")
    g.add_argument("--rel-margin", dest="rel_margin", type=float,
                   help="LMI strictness relative to the LMI's scale (default: 1e-7)")
    g.add_argument("--max-alternations", dest="max_alternations", type=int,
                   help="limit on P/Q alternations (default: 50)")
    g.add_argument("--fallback", choices=("start", "raise"),
                   help="when no LMI step can be verified: return the verified "
                   "starting point (default: start) or fail with exit code 3")
    g.add_argument("--solver-threads", dest="solver_threads", type=int,
                   metavar="N", help="Clarabel's threads (default: 1, fastest on "
                   "these small programs; 0: Clarabel's choice, every core)")


def _add_descent_arguments(p):
    g = p.add_argument_group("descent (homogeneous problems)")
    g.add_argument("--maxiter", type=int, help="BFGS iterations per start "
                   "(default: 1000)")
    g.add_argument("--gain-cap", dest="gain_cap", type=float, help="largest "
                   "Frobenius norm of F or G a step may reach (default: 1e4; "
                   "data['cap_active'] says when it bound)")
    g.add_argument("--lb-rtol", dest="lb_rtol", type=float, help="stop every "
                   "start once one is within this of the lower bound, which no "
                   "gains beat (default: 5e-5; 0: run every start to the end)")
    g.add_argument("--random-starts", dest="random_starts", type=int, metavar="N",
                   help="N more starts from LQG gains of random weights, for a "
                   "wider (slower) search (default: 0)")
    g.add_argument("--seed", type=int, help="seed of --random-starts (default: 0)")


def _subparser(sub, name, summary, description, examples, exit_codes=EXIT_CODES):
    """A subcommand whose --help has a description, examples and the exit
    codes."""
    epilog = ("examples:\n" + "\n".join(f"  {e}" for e in examples) + "\n\n"
              + textwrap.fill(exit_codes, 79))
    return sub.add_parser(name, help=summary,
                          description=textwrap.fill(description, 79),
                          epilog=epilog,
                          formatter_class=argparse.RawDescriptionHelpFormatter)


def _problem_argument(p, nargs="?"):
    p.add_argument("file", nargs=nargs, help="problem file (.json, .toml or .mat) "
                   f"or a built-in name ({', '.join(BUILTIN_PROBLEMS)}); "
                   + (f"default: {DEFAULT_PROBLEM}" if nargs == "?" else "required"))


def _print_json(doc, out):
    """A ``--json`` document with the numerical environment it was computed
    in."""
    print(dumps({**doc, "environment": environment()}), file=out)


class _EnvironmentAction(argparse.Action):
    """``h2lmi --environment``: what results record of where they were
    computed, then exit."""

    def __init__(self, option_strings, dest, **kwargs):
        kwargs.update(nargs=0, default=argparse.SUPPRESS)
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(environment_text())
        parser.exit(0)


def build_parser():
    """The argument parser (exposed for documentation and tests)."""
    parser = _Parser(prog="h2lmi", description="H2-suboptimal containment "
                     "protocols: design, certified bounds, exact H2 costs.",
                     epilog=EXIT_CODES)
    parser.add_argument("--version", action="version", version=__version__)
    parser.add_argument("--environment", action=_EnvironmentAction,
                        help="print the numerical environment (package versions, "
                             "BLAS library and core type) and exit")
    sub = parser.add_subparsers(dest="command", required=True,
                                parser_class=_Parser)
    methods = "; ".join(f"{k}: {m.summary}" for k, m in METHODS.items())

    p = _subparser(
        sub, "paper", "recompute every number of the paper's Section 5 next to "
        "the printed value",
        "Recompute the paper's Section 5 (both examples, delta = eta = 1e-3) and "
        "print each number next to the printed one; exit 1 if any differs. "
        "--figures also writes the trajectory, Monte Carlo and bound-ladder "
        "figures (PNG and PDF).",
        ["h2lmi paper", "h2lmi paper --json > section5.json",
         "h2lmi paper --figures figs --samples 20 --workers 2"],
        "exit codes: 0 every printed number reproduced; 1 some number differs; "
        "2 bad option; 3 numerical failure. Errors are one line on stderr.")
    p.add_argument("--json", action="store_true", help="print JSON instead of "
                   "the table")
    p.add_argument("--figures", metavar="DIR", help="also write the figures "
                   "(trajectories, Monte Carlo, bound ladders) as PNG and PDF")
    p.add_argument("--samples", type=int, default=100,
                   help="Monte Carlo samples for --figures (default: 100, as in "
                        "the paper's figures)")
    p.add_argument("--workers", type=int, default=None,
                   help="processes for the Monte Carlo samples (default: all "
                        "cores; the figures are the same for any number)")
    p.set_defaults(func=cmd_paper)

    p = _subparser(
        sub, "simulate", "simulate a design with and without noise; "
        "containment check",
        "Design the gains (or read them with --gains) and simulate the closed "
        "loop exactly (zero-order-hold noise), once without noise and once "
        "with. Initial states, the disturbance matrix, the noise amplitude and "
        "the horizon come from the problem's [simulation] table; without one "
        "the initial states are drawn uniformly (followers and leaders in "
        "[-10, 10] homogeneous, [-3, 3] heterogeneous; protocol states zero) "
        "from --seed. 'containment reached' means: without noise, the largest "
        "distance of a follower's state (homogeneous) or output "
        "(heterogeneous) to the leaders' convex hull at t_final is at most 1% "
        "of its value at t = 0.",
        ["h2lmi simulate", "h2lmi simulate my.json --method descent --figures figs",
         "h2lmi tune my.json --method descent -o gains.json && "
         "h2lmi simulate my.json --gains gains.json --t-final 100"])
    _problem_argument(p)
    p.add_argument("--method", choices=list(METHODS), help="design method "
                   "(default: riccati)")
    p.add_argument("--gains", metavar="FILE", help="simulate these gains (a "
                   "design written by tune -o, .json or .mat) instead of "
                   "designing")
    p.add_argument("--t-final", dest="t_final", type=float, help="simulated "
                   "time (default: the [simulation] table's, else 10 time "
                   "constants of the slowest closed-loop mode, rounded up to "
                   "1, 2 or 5 x 10^k)")
    p.add_argument("--sample-time", dest="sample_time", type=float,
                   help="zero-order-hold sample time of the noise (default: "
                   "the table's, else 0.01)")
    p.add_argument("--noise-amplitude", dest="noise_amplitude", type=float,
                   help="noise uniform in [-a, a] on every disturbance input, "
                   "held over each sample (default: the table's, else 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random "
                   "initial states and of the noise (default: 0)")
    p.add_argument("--no-noise", action="store_true", help="skip the noisy run")
    p.add_argument("--figures", metavar="DIR", help="write trajectory and eps "
                   "figures (PNG and PDF)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=cmd_simulate)

    p = _subparser(
        sub, "tune", "design a protocol for a problem",
        "Design the gains (F, G) of a protocol with one method, evaluate the "
        "exact H2 cost J and report the method's bound gamma with its status "
        "(certified / claimed / violated). -o writes the design (gains, bound, "
        "J, every check and the method's record: P, Q, c_p ...) as .json or "
        ".mat; certify and simulate --gains read it back. Methods: "
        + methods + ".",
        ["h2lmi tune", "h2lmi tune my.toml --method certified -o gains.mat",
         "h2lmi tune paper-heterogeneous --method lmi --json",
         "h2lmi tune --method descent --maxiter 200 --gain-cap 1e3",
         "h2lmi tune --method descent --lb-rtol 0 --json --details",
         "h2lmi tune my.toml --method descent --random-starts 50 --seed 1"])
    _problem_argument(p)
    p.add_argument("--method", default="riccati", choices=list(METHODS),
                   help="design method (default: riccati)")
    p.add_argument("--delta", type=float, help="Riccati regularisation of P "
                   "(default: 1e-3)")
    p.add_argument("--eta", type=float, help="Riccati regularisation of Q "
                   "(default: 1e-3)")
    p.add_argument("--c-p", dest="c_p", type=float, help="coupling gain c_p "
                   "(homogeneous riccati; default: c_p* of Remark 4)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--checks", action="store_true", help="include every "
                   "floating-point check in the printed JSON")
    p.add_argument("--details", action="store_true", help="include the "
                   "method's record in the printed JSON (P, Q, c_p, histories, "
                   "starts, stop reasons: what -o writes)")
    p.add_argument("-o", "--output", metavar="FILE", help="also write the "
                   "design here (.json or .mat)")
    _add_solver_arguments(p)
    _add_descent_arguments(p)
    p.set_defaults(func=cmd_tune)

    p = _subparser(
        sub, "compare", "every method on one problem: gamma, status, exact J, "
        "J / lower bound",
        "Run every design method (or --methods) on one problem and tabulate "
        "its bound gamma, status, exact J, J / lower bound and the a-priori "
        "and a-posteriori certificates of its gains. The lower bound is one no "
        "protocol of the paper's form can beat. A method that fails "
        "numerically is a row with its error.",
        ["h2lmi compare", "h2lmi compare paper-heterogeneous --json",
         "h2lmi compare my.json --methods riccati,certified,descent -o table.mat",
         "h2lmi compare my.json -o table.csv"])
    _problem_argument(p)
    p.add_argument("--methods", help="comma-separated subset of "
                   f"{','.join(METHODS)} (default: every method for the "
                   "problem's kind)")
    p.add_argument("--delta", type=float, help="Riccati regularisation of P "
                   "(default: 1e-3)")
    p.add_argument("--eta", type=float, help="Riccati regularisation of Q "
                   "(default: 1e-3)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("-o", "--output", metavar="FILE", help="also write the "
                   "table here: .json (with the gains), .csv or .mat")
    _add_solver_arguments(p)
    _add_descent_arguments(p)
    p.set_defaults(func=cmd_compare)

    p = _subparser(
        sub, "certify", "a-priori H2 certificate of given gains from M, l_1, "
        "l_M and tr(L1^k), k <= 4",
        "Certify J(F, G) < gamma for the gains in GAINS with a "
        "mode-dependent Lyapunov matrix P(l) = sum_j P_j l^-j (docs/theory.md). "
        "The bound uses only M, l_1, l_M and the moments tr(L1^k), k <= 4, so it "
        "holds for every graph with those numbers; no eigenvalue beyond l_1 and "
        "l_M is computed.",
        ["h2lmi tune --method riccati -o gains.json",
         "h2lmi certify --gains gains.json --exact",
         "h2lmi certify big.json --gains gains.mat --degree 4 --json",
         "h2lmi certify a.json --gains g.json --graphs b.json c.json"],
        "exit codes: 0 certified; 2 bad input (file, shapes, gains that do not "
        "stabilize the network); 3 no certificate verified. Errors are one line "
        "on stderr.")
    _problem_argument(p)
    p.add_argument("--gains", required=True, metavar="FILE", help="the design "
                   "written by h2lmi tune -o (.json or .mat)")
    p.add_argument("--degree", type=int, default=None,
                   help="degree d of P(l) in 1/l, 0..4 (default: 3)")
    p.add_argument("--form", choices=("auto", "reduction", "full"), default="auto",
                   help="reduction (n x n; G must be -Qt C1^T R1^-1), full (2n "
                   "mode system, any gains) or auto: the better verified "
                   "(default: auto)")
    p.add_argument("--graphs", nargs="+", metavar="FILE", help="certify the worst "
                   "case over this problem's graph and these problems' graphs")
    p.add_argument("--exact", action="store_true", help="also compute the exact J "
                   "(graphs up to 2000 followers)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=cmd_certify)

    p = _subparser(
        sub, "check", "validate a problem file",
        "Load a problem file and check every standing assumption of the paper "
        "(shapes, D1 E^T = 0, D2^T C2 = 0, regularity, stabilizability, "
        "detectability, the leader model, Assumption 1 on the graph); print "
        "its dimensions and l_1, l_M.",
        ["h2lmi check my.json", "h2lmi check paper-heterogeneous",
         "h2lmi check problem.mat"])
    _problem_argument(p, nargs=None)
    p.set_defaults(func=cmd_check)

    p = _subparser(
        sub, "generate", "write seeded random instances (problem files) from a "
        "spec and/or options",
        "Draw seeded random instances (the sweep generator) and write them as "
        "problem files NAME-0000.json ...; options override the spec's "
        "[sweep] / [instance] values. Instance i is drawn from "
        "SeedSequence([seed, i]): the same files for the same seed.",
        ["h2lmi generate --out inst --count 5 --n 3 --followers 8 --family ring",
         "h2lmi generate benchmarks/specs/families.toml --out inst --count 3",
         "h2lmi generate --kind heterogeneous --out het --seed 7"])
    p.add_argument("spec", nargs="?", help="sweep spec (.toml/.json) whose "
                   "[instance] table to use (default: built-in defaults)")
    p.add_argument("--out", required=True, metavar="DIR", help="directory for "
                   "the problem files (created)")
    p.add_argument("--count", type=int, help="number of instances (default: "
                   "the spec's, else 1)")
    p.add_argument("--seed", type=int, help="generator seed (default: the "
                   "spec's, else 0)")
    p.add_argument("--kind", choices=("homogeneous", "heterogeneous"),
                   help="problem kind (default: the spec's, else homogeneous)")
    p.add_argument("--n", type=int, help="state dimension")
    p.add_argument("--followers", type=int, help="number of followers M")
    p.add_argument("--leaders", type=int, help="number of leaders K")
    p.add_argument("--family", help="graph family: tree, ring, grid, "
                   "erdos-renyi or star")
    p.set_defaults(func=cmd_generate)

    p = _subparser(
        sub, "sweep", "run every (instance, method) of a spec into a "
        "CSV/Parquet table; resumes an existing table",
        "Run every method of a sweep spec on every instance it draws and append "
        "one row per (instance, method) to OUT. Rerunning resumes: finished "
        "rows are kept exactly once, so a sweep survives Ctrl-C, killed "
        "workers and a second writer (an OS lock on OUT.lock refuses a second "
        "run on the same table, exit 2).",
        ["h2lmi sweep benchmarks/specs/families.toml --out results.csv",
         "h2lmi sweep spec.toml --out results.parquet --workers 2 --limit 20",
         "h2lmi sweep spec.toml --out r.csv --executor dask "
         "--scheduler tcp://host:8786"])
    p.add_argument("spec", help="sweep spec (.toml or .json)")
    p.add_argument("--out", required=True, help="results.csv or results.parquet")
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local processes or Dask (default: local)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask "
                   "scheduler (default: start a LocalCluster)")
    p.add_argument("--workers", type=int, help="processes / Dask workers "
                   "(default: the number of cores)")
    p.add_argument("--limit", type=int, help="run at most this many instances "
                   "now (resume later)")
    p.add_argument("--retry-errors", dest="retry_errors", action="store_true",
                   help="recompute the error rows of earlier runs")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress (a bar "
                   "on a terminal, else a line every 30 s) and no summary table")
    p.set_defaults(func=cmd_sweep)

    p = _subparser(
        sub, "report", "summary tables and figures of a sweep's results table",
        "Summarise a results table per method: gamma / J, J / lower bound, "
        "status counts and times; --figures writes the distributions.",
        ["h2lmi report results.csv", "h2lmi report results.parquet --json",
         "h2lmi report results.csv --figures figs"])
    p.add_argument("results", help="results.csv or results.parquet")
    p.add_argument("--figures", metavar="DIR", help="write the figures here")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=cmd_report)
    return parser


def main(argv=None, out=None):
    """Entry point of the ``h2lmi`` console script; returns the exit code."""
    out = out or sys.stdout
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args, out)
    except H2LMIError as exc:
        msg = " ".join(str(exc).split())
        print(f"h2lmi: error: {msg}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:  # pragma: no cover
        print("h2lmi: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # pragma: no cover  (output piped into head)
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except RecursionError:
        print("h2lmi: error: input nested too deeply", file=sys.stderr)
        return 2
    except MemoryError:
        print("h2lmi: error: out of memory (the problem or option is too large "
              "for this machine)", file=sys.stderr)
        return 3
    except Exception as exc:   # a bug: still one line, never a traceback
        msg = " ".join(str(exc).split())[:300]
        print(f"h2lmi: internal error: {type(exc).__name__}: {msg} (please "
              f"report it with the input that caused it)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
