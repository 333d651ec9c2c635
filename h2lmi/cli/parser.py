"""The ``h2lmi`` argument parser: one function per subcommand."""

from __future__ import annotations

import argparse
import textwrap

from .. import __version__
from .._environment import environment_text
from ..methods.registry import METHODS
from ..model.io import BUILTIN_PROBLEMS
from .commands import (
    DEFAULT_PROBLEM,
    cmd_certify,
    cmd_check,
    cmd_compare,
    cmd_generate,
    cmd_paper,
    cmd_report,
    cmd_simulate,
    cmd_sweep,
    cmd_tune,
)

__all__ = ["build_parser", "EXIT_CODES"]


EXIT_CODES = ("exit codes: 0 success; 2 bad input (malformed file, violated "
              "assumption, bad option); 3 numerical failure (no stabilizing "
              "solution, solver failure, failed certificate); 130 interrupted. "
              "Errors are one line on stderr.")


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit code 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class _EnvironmentAction(argparse.Action):
    """``h2lmi --environment``: what results record of where they were
    computed, then exit."""

    def __init__(self, option_strings, dest, **kwargs):
        kwargs.update(nargs=0, default=argparse.SUPPRESS)
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(environment_text())
        parser.exit(0)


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


def _paper_command(sub):
    """The ``paper`` subcommand."""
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


def _simulate_command(sub):
    """The ``simulate`` subcommand."""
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


def _tune_command(sub):
    """The ``tune`` subcommand."""
    methods = "; ".join(f"{k}: {m.summary}" for k, m in METHODS.items())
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


def _compare_command(sub):
    """The ``compare`` subcommand."""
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


def _certify_command(sub):
    """The ``certify`` subcommand."""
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


def _check_command(sub):
    """The ``check`` subcommand."""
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


def _generate_command(sub):
    """The ``generate`` subcommand."""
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


def _sweep_command(sub):
    """The ``sweep`` subcommand."""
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


def _report_command(sub):
    """The ``report`` subcommand."""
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
    _paper_command(sub)
    _simulate_command(sub)
    _tune_command(sub)
    _compare_command(sub)
    _certify_command(sub)
    _check_command(sub)
    _generate_command(sub)
    _sweep_command(sub)
    _report_command(sub)
    return parser
