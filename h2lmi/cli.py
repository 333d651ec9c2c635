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
from pathlib import Path

import numpy as np

from . import __version__
from ._json import dumps, jsonable
from .errors import H2LMIError, ParameterError, ProblemFileError
from .methods.registry import METHODS, design
from .model.io import BUILTIN_PROBLEMS, load_problem

__all__ = ["main"]

DEFAULT_PROBLEM = "paper-homogeneous"


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit code 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _fmt_matrix(X, indent):
    X = np.atleast_2d(np.asarray(X, float))
    rows = ["[" + " ".join(f"{v: .6g}" for v in r) + "]" for r in X]
    return ("\n" + " " * indent).join(rows)


def _describe(problem, label):
    if problem.kind == "homogeneous":
        a = problem.agent
        return (f"{label} (homogeneous, M = {problem.n_followers} followers, "
                f"n = {a.n}, m = {a.m}, r = {a.r}, p = {a.p})")
    dims = sorted({f.n for f in problem.followers})
    return (f"{label} (heterogeneous, M = {problem.n_followers} followers, "
            f"n_i in {dims}, leader dimension {problem.leader.dim})")


_STATUS_TEXT = {
    "certified": "certified: a valid theorem, re-verified in floating point",
    "claimed": "claimed: the paper's Theorem 7/8 reduction, not valid in "
               "general (docs/theory.md s. 3); holds here",
    "violated": "VIOLATED: the exact J exceeds the paper's claimed bound",
}


def _print_result(res, label, out):
    p = lambda k, v: print(f"{k:<10}{v}", file=out)  # noqa: E731
    p("problem", label)
    p("method", res.method)
    p("gamma", f"{res.gamma:.6g}   ({_STATUS_TEXT[res.status]})")
    for name, val in res.design.bounds.items():
        if val != res.gamma:
            p("", f"{name} bound: {val:.6g}")
    if res.stable:
        p("J", f"{res.J:.6g}   (exact; ||T||_H2 = {res.h2_norm:.6g})")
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
        p("", f"J / lower bound = {res.ratio_to_lower_bound:.6g}")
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
        progress = (lambda msg: print(f"  {msg} ...", file=sys.stderr)  # noqa: E731
                    if sys.stderr.isatty() else None)
        try:
            paths = paper_figures(args.figures, samples=args.samples,
                                  progress=progress,
                                  workers=args.workers or os.cpu_count() or 1)
        except OSError as exc:
            raise ProblemFileError(f"cannot write figures to {args.figures}: "
                                   f"{exc.strerror}") from None
        print(f"wrote {len(paths)} files to {args.figures}", file=sys.stderr)
    rep = reproduce()
    if args.json:
        print(dumps(rep.to_dict()), file=out)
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


def _solver_options(args):
    return {"solver": args.solver, "tol_feas": args.tol, "tol_gap_abs": args.tol,
            "tol_gap_rel": args.tol, "rel_margin": args.rel_margin,
            "max_alternations": args.max_alternations, "fallback": args.fallback}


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
    res = design(problem, args.method, **opts)
    doc = res.to_dict(checks=args.checks)
    if args.output:
        try:
            Path(args.output).write_text(dumps(doc) + "\n")
        except OSError as exc:
            raise ProblemFileError(f"cannot write {args.output}: "
                                   f"{exc.strerror}") from None
    if args.json:
        print(dumps(doc), file=out)
    else:
        _print_result(res, _describe(problem, _label(source)), out)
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
    comp = compare(problem, methods, progress=progress, delta=args.delta,
                   eta=args.eta, **_solver_options(args))
    if args.json:
        print(dumps(comp.to_dict()), file=out)
    else:
        print(_describe(problem, _label(source)) + "\n", file=out)
        print(comp.table(), file=out)
    return 0


def cmd_simulate(args, out):
    """Simulate a design; containment check without noise."""
    from .studies.simulate import simulate

    source = args.file or DEFAULT_PROBLEM
    problem = load_problem(source)
    res = design(problem, args.method)
    kw = dict(protocol=res.design.protocol, t_final=args.t_final,
              sample_time=args.sample_time, noise_amplitude=args.noise_amplitude,
              seed=args.seed)
    quiet = simulate(problem, res.F, res.G, noise=False, **kw)
    noisy = None if args.no_noise else simulate(problem, res.F, res.G, **kw)
    d0 = float(quiet.hull_distance[0].max())
    doc = {"kind": problem.kind, "method": res.method,
           "protocol": res.design.protocol, "J": res.J, "h2_norm": res.h2_norm,
           "t_final": float(quiet.t[-1]), "sample_time": float(quiet.t[1] - quiet.t[0]),
           "containment": {"initial_hull_distance": d0,
                           "final_hull_distance": quiet.final_hull_distance,
                           "converged": bool(quiet.final_hull_distance
                                             <= 1e-2 * max(d0, 1e-300))}}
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
        stem = Path(args.figures) / f"{problem.name or 'problem'}_{res.method}"
        try:
            for tr, tag in ((quiet, "containment"), (noisy, "noise")):
                if tr is None:
                    continue
                save(trajectory_figure([tr], [f"{res.method} ({tag})"]),
                     f"{stem}_{tag}")
                save(trajectory_figure([tr], [f"{res.method} ({tag})"], what="eps"),
                     f"{stem}_{tag}_eps")
        except OSError as exc:
            raise ProblemFileError(f"cannot write figures to {args.figures}: "
                                   f"{exc.strerror}") from None
        doc["figures"] = str(args.figures)
    if args.json:
        print(dumps(jsonable(doc)), file=out)
        return 0
    c_ = doc["containment"]
    print(f"{_describe(problem, _label(source))}", file=out)
    print(f"method {res.method} ({res.design.protocol} protocol), "
          f"||T||_H2 = {res.h2_norm:.6g}", file=out)
    print(f"without noise: hull distance {c_['initial_hull_distance']:.4g} at t = 0 "
          f"-> {c_['final_hull_distance']:.3g} at t = {doc['t_final']:g} "
          f"({'containment reached' if c_['converged'] else 'NOT converged'})",
          file=out)
    if noisy is not None:
        w = doc["with_noise"]
        print(f"with noise: final hull distance {w['final_hull_distance']:.4g}, "
              f"rms eps over the second half {w['rms_eps_second_half']:.4g}", file=out)
    return 0


def _read_gains(path, problem):
    """``F, G`` from a ``tune -o`` / ``tune --json`` document."""

    from .model.io import parse_document, read_capped

    raw = read_capped(path, "gains file", MAX_GAINS_BYTES)
    doc = parse_document(raw, ".json", f"gains file {path}")
    if not isinstance(doc, dict) or "F" not in doc or "G" not in doc:
        raise ProblemFileError(f"gains file {path} must be a JSON object with "
                               f"'F' and 'G' (as written by h2lmi tune -o)")
    if doc.get("kind", problem.kind) != problem.kind:
        raise ProblemFileError(f"gains file {path} is for a {doc.get('kind')} "
                               f"problem, the problem is {problem.kind}")
    if doc.get("protocol", "paper") != "paper":
        raise ParameterError(f"gains file {path} holds {doc.get('protocol')} "
                             f"gains; certify handles the paper's protocol")
    return doc["F"], doc["G"]


#: Largest gains file ``certify`` reads.
MAX_GAINS_BYTES = 16 * 2**20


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
        doc["J"] = h2_cost(problem, F, G).J
    if args.json:
        print(dumps(jsonable(doc)), file=out)
    else:
        p = lambda k, v: print(f"{k:<14}{v}", file=out)  # noqa: E731
        p("problem", _describe(problem, _label(source)))
        p("gains", args.gains)
        if cert.certified:
            p("a-priori gamma", f"{cert.gamma:.6g}   (certified, degree "
                                f"{cert.degree}, {cert.terms['form']} form)")
        else:
            p("a-priori gamma", f"none ({cert.status}: {cert.reason})")
        if "J" in doc:
            p("J", f"{doc['J']:.6g}   (exact)"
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
    print(f"graph: {g.n_followers} followers, "
          f"{'?' if g.n_leaders is None else g.n_leaders} leaders, "
          f"l_1 = {g.lambda_min:.6g}, l_M = {g.lambda_max:.6g}; "
          f"Assumption 1 holds", file=out)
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
        raise ProblemFileError(f"cannot create {outdir}: {exc.strerror}") from None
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
                                   f"{exc.strerror}") from None
        print(f"wrote {len(paths)} files to {args.figures}", file=sys.stderr)
    return 0


def _add_solver_arguments(p):
    g = p.add_argument_group("LMI solver (methods lmi, lmi-free, certified)")
    g.add_argument("--solver", help="cvxpy solver (default CLARABEL; SCS as a "
                   "cross-check)")
    g.add_argument("--tol", type=float, help="solver feasibility and gap "
                   "tolerances (default 1e-8)")
    g.add_argument("--rel-margin", dest="rel_margin", type=float,
                   help="LMI strictness relative to the LMI's scale (default 1e-7)")
    g.add_argument("--max-alternations", dest="max_alternations", type=int,
                   help="limit on P/Q alternations (default 50)")
    g.add_argument("--fallback", choices=("start", "raise"),
                   help="when no LMI step can be verified: return the verified "
                   "starting point (default) or fail with exit code 3")


def build_parser():
    """The argument parser (exposed for documentation and tests)."""
    parser = _Parser(prog="h2lmi", description="H2-suboptimal containment "
                     "protocols: design, certified bounds, exact H2 costs.")
    parser.add_argument("--version", action="version", version=__version__)
    sub = parser.add_subparsers(dest="command", required=True,
                                parser_class=_Parser)

    p = sub.add_parser("paper", help="recompute every number of the paper's "
                       "Section 5 next to the printed value")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--figures", metavar="DIR", help="also write the figures "
                   "(trajectories, Monte Carlo, bound ladders) as PNG and PDF")
    p.add_argument("--samples", type=int, default=100,
                   help="Monte Carlo samples for --figures (default 100)")
    p.add_argument("--workers", type=int, default=None,
                   help="processes for the Monte Carlo samples (default: all "
                        "cores; the figures are the same for any number)")
    p.set_defaults(func=cmd_paper)

    p = sub.add_parser("simulate", help="simulate a design with and without "
                       "noise; containment check")
    p.add_argument("file", nargs="?", help="problem file or built-in name "
                   f"(default: {DEFAULT_PROBLEM})")
    p.add_argument("--method", default="riccati", choices=list(METHODS))
    p.add_argument("--t-final", dest="t_final", type=float)
    p.add_argument("--sample-time", dest="sample_time", type=float,
                   help="zero-order-hold sample time of the noise (default 0.01)")
    p.add_argument("--noise-amplitude", dest="noise_amplitude", type=float)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-noise", action="store_true")
    p.add_argument("--figures", metavar="DIR", help="write trajectory figures")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("tune", help="design a protocol for a problem")
    p.add_argument("file", nargs="?", help="problem file (.json/.toml) or "
                   f"{' / '.join(BUILTIN_PROBLEMS)} (default: {DEFAULT_PROBLEM})")
    p.add_argument("--method", default="riccati", choices=list(METHODS),
                   help="design method (default: riccati): "
                   + "; ".join(f"{k}: {m.summary}" for k, m in METHODS.items()))
    p.add_argument("--delta", type=float, help="Riccati regularisation of P "
                   "(default 1e-3)")
    p.add_argument("--eta", type=float, help="Riccati regularisation of Q "
                   "(default 1e-3)")
    p.add_argument("--c-p", dest="c_p", type=float, help="coupling gain c_p "
                   "(homogeneous; default c_p* of Remark 4)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--checks", action="store_true", help="include every "
                   "floating-point check in the JSON")
    p.add_argument("-o", "--output", help="also write the JSON result here")
    _add_solver_arguments(p)
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser("compare", help="every method on one problem: gamma, "
                       "status, exact J, J / lower bound")
    p.add_argument("file", nargs="?", help="problem file or built-in name "
                   f"(default: {DEFAULT_PROBLEM})")
    p.add_argument("--methods", help="comma-separated subset of "
                   f"{','.join(METHODS)}")
    p.add_argument("--delta", type=float, help="Riccati regularisation of P")
    p.add_argument("--eta", type=float, help="Riccati regularisation of Q")
    p.add_argument("--json", action="store_true", help="print JSON")
    _add_solver_arguments(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser(
        "certify", help="a-priori H2 certificate of given gains from M, l_1, "
        "l_M and tr(L1^k), k <= 4",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Certify J(F, G) < gamma for the gains in GAINS.json with a "
        "mode-dependent Lyapunov matrix P(l) = sum_j P_j l^-j (docs/theory.md). "
        "The bound uses only M, l_1, l_M and the moments tr(L1^k), k <= 4, so it "
        "holds for every graph with those numbers; no eigenvalue beyond l_1 and "
        "l_M is computed.",
        epilog="examples:\n"
        "  h2lmi tune --method riccati -o gains.json\n"
        "  h2lmi certify --gains gains.json --exact\n"
        "  h2lmi certify big.json --gains gains.json --degree 4 --json\n"
        "  h2lmi certify a.json --gains g.json --graphs b.json c.json\n\n"
        "exit codes: 0 certified; 2 bad input (file, shapes, unstable gains); "
        "3 no certificate verified")
    p.add_argument("file", nargs="?", help="problem file or built-in name "
                   f"(default: {DEFAULT_PROBLEM})")
    p.add_argument("--gains", required=True, help="JSON with F and G (written "
                   "by h2lmi tune -o)")
    p.add_argument("--degree", type=int, default=None,
                   help="degree d of P(l) in 1/l, 0..4 (default 3)")
    p.add_argument("--form", choices=("auto", "reduction", "full"), default="auto",
                   help="reduction (n x n; G must be -Qt C1^T R1^-1), full (2n "
                   "mode system, any gains) or auto: the better verified "
                   "(default)")
    p.add_argument("--graphs", nargs="+", metavar="FILE", help="certify the worst "
                   "case over this problem's graph and these problems' graphs")
    p.add_argument("--exact", action="store_true", help="also compute the exact J "
                   f"(graphs up to {2000} followers)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=cmd_certify)

    p = sub.add_parser("check", help="validate a problem file")
    p.add_argument("file", help="problem file (.json/.toml) or a built-in name")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("generate", help="write seeded random instances "
                       "(problem files) from a spec and/or options")
    p.add_argument("spec", nargs="?", help="sweep spec (.toml/.json) whose "
                   "[instance] table to use")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--count", type=int, help="number of instances (default: "
                   "the spec's, else 1)")
    p.add_argument("--seed", type=int)
    p.add_argument("--kind", choices=("homogeneous", "heterogeneous"))
    p.add_argument("--n", type=int, help="state dimension")
    p.add_argument("--followers", type=int)
    p.add_argument("--leaders", type=int)
    p.add_argument("--family", help="tree, ring, grid, erdos-renyi or star")
    p.set_defaults(func=cmd_generate)

    p = sub.add_parser("sweep", help="run every (instance, method) of a spec "
                       "into a CSV/Parquet table; resumes an existing table")
    p.add_argument("spec", help="sweep spec (.toml or .json)")
    p.add_argument("--out", required=True, help="results.csv or results.parquet")
    p.add_argument("--executor", choices=("local", "dask"), default="local")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask "
                   "scheduler (default: start a LocalCluster)")
    p.add_argument("--workers", type=int, help="processes / Dask workers "
                   "(default: the number of cores)")
    p.add_argument("--limit", type=int, help="run at most this many instances "
                   "now (resume later)")
    p.add_argument("--retry-errors", dest="retry_errors", action="store_true",
                   help="recompute the error rows of earlier runs")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar "
                   "and no summary table")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("report", help="summary tables and figures of a sweep's "
                       "results table")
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
