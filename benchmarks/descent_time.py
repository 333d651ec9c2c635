"""Runtime of ``descent``: the previous code path and the current one, side by side.

Run ``python -m benchmarks.descent_time [--repeat 3] [--families 60]``
or ``python -m benchmarks.descent_time --gradients 20``, ``--target 40`` or
``--limits 60``.

- Paper example: the median wall time of a whole ``design(problem,
  "descent")`` (its starting designs, the BFGS runs, the a-posteriori
  certificate) as now, and of the previous version's path in the same run:
  starts from ``certified``, ``lmi-free``, ``riccati`` and ``lmi``, each
  start run alone with the Kronecker ``J`` + gradient
  (:func:`h2lmi.evaluate.kron.cost_and_gradient`) and the halving line
  search (``line_search="halve", evaluation="kron"`` reproduce the
  previous version's iterates). Also the probe schedule (``probe=60,
  keep=3``) and J / lower bound of each.
- One evaluation of ``J`` and its gradient at the design: the Kronecker
  solve, the eigen-decomposition cascade
  (:class:`h2lmi.evaluate.cascade.CascadeModes`) for one gain pair, and per
  pair in a batch of eight (how ``descent`` advances its starts).
- ``--families N``: the first ``N`` instances of
  ``benchmarks/specs/families.toml``, each designed both ways in one
  process: time per instance and the ratio of exact J (now / previous).
  The landscape has many local minima, and a different line search ends
  some starts in different ones: the ratio is reported both ways.
- ``--target N`` (instead): the descent stopping once a run is within
  ``LB_RTOL`` of the lower bound (the code) against running every start to
  the end (``lb_rtol=0``, before), from the same starts, on the paper's
  example and the first ``N`` families instances.
- ``--gradients N`` (instead): the lockstep descent with gradients on
  request (the code) against computing the gradient of every evaluated
  point (before; a test double), from the same starts, on the paper's
  example and the first ``N`` families instances; the designs must be the
  same to the bit.
- ``--limits N`` (instead): what bounds descent's speed and its
  reproducibility, on the paper's example and the first ``N`` families
  instances. (1) Sensitivity: the same descent from starts moved by a
  relative ``1e-12`` (a random direction, fixed seed), and with ``J`` and
  its gradient from the Kronecker solve instead of the cascade (two
  evaluations of the same function that differ by rounding and the
  eigenvectors' conditioning): how often J ends more than ``1e-4`` away.
  (2) Oracle: the time of descent's starting designs, of its BFGS stage
  from every start, and of the winning start's run alone (which start wins
  is known only afterwards; alone, its run can end elsewhere: a gain pair
  evaluated in a batch with others can differ in the last bit from its
  evaluation alone, and that rounding is enough to move some runs).
"""

from __future__ import annotations

import argparse
import statistics
import time
from contextlib import nullcontext
from pathlib import Path
from unittest.mock import patch

import numpy as np

from h2lmi import builtin_problem, design, h2_cost
from h2lmi.evaluate.cascade import CascadeModes
from h2lmi.evaluate.kron import cost_and_gradient
from h2lmi.evaluate.optimal import lower_bound
from h2lmi.methods import descent
from h2lmi.methods.descent import descent_homogeneous
from h2lmi.methods.descent_starts import riccati_starts
from h2lmi.methods.registry import START_METHODS, _descent_starts

from .record import Recorder

SPEC = Path(__file__).parent / "specs" / "families.toml"


def _median_time(f, repeat):
    walls, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), out


def previous(problem):
    """The previous version's descent (same starts, same iterates)."""
    starts = _descent_starts(problem, START_METHODS, None) + riccati_starts(problem)
    return descent_homogeneous(problem, starts, line_search="halve", evaluation="kron")


def _summary(design_or_result):
    d = design_or_result
    data = d.design.data if hasattr(d, "design") else d.data
    return {"iterations": sum(x["iterations"] for x in data["starts"]),
            "starts": len(data["starts"]), "best_start": data["best_start"]}


def run(repeat=3, out=print):
    p = builtin_problem("paper-homogeneous")
    design(p, "lmi-free", max_alternations=1)  # warm-up (imports)
    row = {}
    for label, f in (("now", lambda: design(p, "descent")),
                     ("probe", lambda: design(p, "descent", probe=60, keep=3)),
                     ("previous", lambda: previous(p))):
        s, r = _median_time(f, repeat)
        F, G = r.F, r.G
        J = h2_cost(p, F, G).J
        row[label] = dict(_summary(r), design_s=s, J=J)
    lb = lower_bound(p)
    for label in ("now", "probe", "previous"):
        row[label]["ratio"] = row[label]["J"] / lb
    r = design(p, "descent")
    row.update(J=r.J, lower_bound=lb, ratio=r.J / lb)
    F, G = np.asarray(r.F), np.asarray(r.G)
    k = 300
    kron, _ = _median_time(lambda: [cost_and_gradient(p, F, G) for _ in range(k)], 3)

    def cascade(F, G):
        m = CascadeModes(p, F, G)
        return m.cost(), m.gradient()
    one, _ = _median_time(lambda: [cascade(F, G) for _ in range(k)], 3)
    F8, G8 = np.stack([F] * 8), np.stack([G] * 8)
    eight, _ = _median_time(lambda: [cascade(F8, G8) for _ in range(k)], 3)
    row.update(kron_s=kron / k, cascade_s=one / k, batch8_s=eight / k / 8)
    for label in ("now", "probe", "previous"):
        x = row[label]
        out(f"descent ({label}): {x['design_s']:.2f} s per design (median of "
            f"{repeat}), J = {x['J']:.9g}, J / LB = {x['ratio']:.6f}, {x['starts']} "
            f"starts, {x['iterations']} BFGS iterations, best from {x['best_start']}")
    out(f"J + gradient: Kronecker {1e3 * row['kron_s']:.3f} ms, cascade "
        f"{1e3 * row['cascade_s']:.3f} ms, cascade in a batch of 8 "
        f"{1e3 * row['batch8_s']:.3f} ms per gain pair")
    return row


def run_families(count=60, out=print):
    """Descent now and as before on the first ``count`` families instances."""
    from h2lmi.batch.spec import load_spec
    from h2lmi.errors import H2LMIError
    spec = load_spec(SPEC)
    rows = []
    for i in range(count):
        problem = spec.instance_at(i).problem
        if problem is None:
            continue
        try:
            t0 = time.perf_counter()
            now = design(problem, "descent")
            t1 = time.perf_counter()
            before = previous(problem)
            t2 = time.perf_counter()
        except H2LMIError as exc:
            out(f"{i:3d}  {type(exc).__name__}: {exc}")
            continue
        ratio = now.J / h2_cost(problem, before.F, before.G).J
        rows.append({"instance": i, "now_s": t1 - t0, "previous_s": t2 - t1,
                     "J_ratio": ratio})
        out(f"{i:3d}  now {t1 - t0:6.3f} s  previous {t2 - t1:6.3f} s  "
            f"J now / previous {ratio:.7f}")
    ratios = [r["J_ratio"] for r in rows]
    now_s = [r["now_s"] for r in rows]
    prev_s = [r["previous_s"] for r in rows]
    out(f"{len(rows)} instances: median {statistics.median(now_s):.3f} s now, "
        f"{statistics.median(prev_s):.3f} s previous "
        f"({sum(prev_s) / sum(now_s):.2f}x in total); J now / previous: median "
        f"{statistics.median(ratios):.7f}, worse by > 1e-4 on "
        f"{sum(r > 1 + 1e-4 for r in ratios)}, better by > 1e-4 on "
        f"{sum(r < 1 - 1e-4 for r in ratios)}, max {max(ratios):.5f}, "
        f"min {min(ratios):.5f}")
    return rows


def _problems(instances):
    """``(name, problem)`` of the paper's example and the families
    ``instances`` (those that exist)."""
    from h2lmi.batch.spec import load_spec
    spec = load_spec(SPEC)
    yield "paper", builtin_problem("paper-homogeneous")
    for i in instances:
        p = spec.instance_at(i).problem
        if p is not None:
            yield i, p


def _with_starts(instances):
    """``(name, problem, starts)`` of the paper's example and the families
    ``instances`` (those that exist), with descent's default starts."""
    for name, p in _problems(instances):
        yield name, p, (_descent_starts(p, ("certified", "lmi-free", "riccati"),
                                        None) + riccati_starts(p))


def _counting(counts):
    """The code's ``fg_lazy``, counting the points evaluated and the
    gradients asked for (``counts["points"]``, ``counts["gradients"]``), as
    a context manager."""
    lazy = descent._GainVector.fg_lazy

    def counted(self, xs):
        fs, gradients = lazy(self, xs)
        counts["points"] += len(xs)

        def asked(index):
            index = list(index)
            counts["gradients"] += len(index)
            return gradients(index)
        return fs, asked

    return patch.object(descent._GainVector, "fg_lazy", counted)


def _eager_gradients():
    """Descent as before its gradients on request: every point a lockstep
    round evaluates gets its gradient (a test double of
    ``_GainVector.fg_lazy``, as a context manager)."""
    lazy = descent._GainVector.fg_lazy

    def eager(self, xs):
        fs, gradients = lazy(self, xs)
        return fs, gradients(range(len(xs)))

    return patch.object(descent._GainVector, "fg_lazy", eager)


def run_gradients(count=20, repeat=3, out=print):
    """Descent with gradients on request (the code) and with every
    gradient computed (before), alternately: the paper's example
    (median of ``repeat``) and the first ``count`` families instances,
    from the same starts; the designs must be the same to the bit."""
    rows = []
    for name, p, starts in _with_starts(range(count)):
        got = {}
        for label in ("eager", "lazy"):
            with (_eager_gradients() if label == "eager" else nullcontext()):
                got[label] = _median_time(
                    lambda p=p, starts=starts: descent_homogeneous(p, starts),
                    repeat if name == "paper" else 1)
        (te, de), (tl, dl) = got["eager"], got["lazy"]
        same = (np.array_equal(de.F, dl.F) and np.array_equal(de.G, dl.G)
                and de.gamma == dl.gamma)
        counts = {"points": 0, "gradients": 0}
        with _counting(counts):
            descent_homogeneous(p, starts)
        share = 1 - counts["gradients"] / counts["points"]
        rows.append({"instance": name, "eager_s": te, "lazy_s": tl, "same": same,
                     "gradients_saved": share})
        out(f"{name!s:>5}  every gradient {te:6.3f} s  on request {tl:6.3f} s  "
            f"same design: {same}  gradients not computed {share:.0%}")
    fam = [r for r in rows if r["instance"] != "paper"]
    te, tl = sum(r["eager_s"] for r in fam), sum(r["lazy_s"] for r in fam)
    saved = [r["gradients_saved"] for r in rows]
    out(f"{len(fam)} families instances: {te:.1f} s -> {tl:.1f} s ({te / tl:.2f}x); "
        f"the same design on {sum(r['same'] for r in rows)} of {len(rows)}; "
        f"gradients not computed {min(saved):.0%}-{max(saved):.0%} of the points "
        f"(median {statistics.median(saved):.0%})")
    return rows


def run_target(count=20, repeat=3, out=print, first=0):
    """Descent stopping at the lower bound's tolerance (the code:
    ``lb_rtol=LB_RTOL``) and running every start to the end (before:
    ``lb_rtol=0``), alternately from the same starts: the paper's example
    (median of ``repeat``, also the whole ``design`` with its starting
    designs) and ``count`` families instances from ``first``. Only designs that
    reach ``(1 + LB_RTOL) LB`` can differ, and those are then within
    ``LB_RTOL`` of the optimum."""
    rows = []
    for name, p, starts in _with_starts(range(first, first + count)):
        got = {}
        for label, tol in (("before", 0), ("now", descent.LB_RTOL)):
            got[label] = _median_time(
                lambda p=p, starts=starts, tol=tol: descent_homogeneous(
                    p, starts, lb_rtol=tol), repeat if name == "paper" else 1)
        (tb, db), (tn, dn) = got["before"], got["now"]
        lb = db.data["lower_bound"]
        Jb, Jn = h2_cost(p, db.F, db.G).J, h2_cost(p, dn.F, dn.G).J
        rows.append({"instance": name, "before_s": tb, "now_s": tn, "J_ratio": Jn / Jb,
                     "before_J_over_LB": Jb / lb, "now_J_over_LB": Jn / lb,
                     "stop_reason": dn.data["stop_reason"]})
        out(f"{name!s:>5}  to the end {tb:6.3f} s  J/LB {Jb / lb:.7f}   at the target "
            f"{tn:6.3f} s  J/LB {Jn / lb:.7f}  ({dn.data['stop_reason']})")
    p = builtin_problem("paper-homogeneous")
    for label, opts in (("before", {"lb_rtol": 0}), ("now", {})):
        t, r = _median_time(lambda opts=opts: design(p, "descent", **opts), repeat)
        rows[0][f"{label}_design_s"] = t
    out(f"paper, whole design (median of {repeat}): {rows[0]['before_design_s']:.3f} s "
        f"-> {rows[0]['now_design_s']:.3f} s")
    fam = [r for r in rows if r["instance"] != "paper"]
    tb, tn = sum(r["before_s"] for r in fam), sum(r["now_s"] for r in fam)
    moved = [r for r in fam if r["J_ratio"] != 1]
    stopped = sum("target" in r["stop_reason"] for r in fam)
    out(f"{len(fam)} families instances: {tb:.1f} s -> {tn:.1f} s ({tb / tn:.2f}x); "
        f"stopped at the target on {stopped}, "
        f"J changed on {len(moved)} (largest J now / before "
        f"{max([r['J_ratio'] for r in moved], default=1):.7f})")
    return rows


#: Relative size of the start perturbation of :func:`run_limits`.
NUDGE = 1e-12


def _nudged(starts, seed=0):
    """``starts`` with every gain matrix moved by a relative :data:`NUDGE`
    in a random direction (seeded)."""
    rng = np.random.default_rng(seed)
    out = []
    for name, F, G in starts:
        F, G = np.asarray(F, float), np.asarray(G, float)
        dF, dG = rng.standard_normal(F.shape), rng.standard_normal(G.shape)
        out.append((name, F + NUDGE * np.linalg.norm(F) * dF / np.linalg.norm(dF),
                    G + NUDGE * np.linalg.norm(G) * dG / np.linalg.norm(dG)))
    return out


def _batch_bits(problem, starts):
    """``(differ, compared)``: of the starting pairs the cascade evaluates
    (well-conditioned), how many get another ``J``, in any bit, in one batch
    of all starts (as descent's first round evaluates them) than alone."""
    Fs = np.stack([np.asarray(F, float) for _, F, _ in starts])
    Gs = np.stack([np.asarray(G, float) for _, _, G in starts])
    modes = CascadeModes(problem, Fs, Gs)
    good = np.flatnonzero(modes.ok)
    if good.size == 0:
        return 0, 0
    batch = modes.take(good).cost()
    alone = [CascadeModes(problem, Fs[k:k + 1], Gs[k:k + 1]) for k in good]
    pairs = [(b, a.cost()[0]) for b, a in zip(batch, alone) if a.ok[0]]
    return sum(b != a for b, a in pairs), len(pairs)


def run_limits(count=60, out=print, first=0):
    """Descent's sensitivity to rounding and its oracle time (module
    docstring, ``--limits``) on the paper's example and ``count`` families
    instances from ``first``: one row per instance with the times of the
    starting designs, of the BFGS stage and of the winning start alone, and
    the J ratios nudged / code and Kronecker / code."""
    design(builtin_problem("paper-homogeneous"), "lmi-free")   # warm-up
    rows = []
    for name, p in _problems(range(first, first + count)):
        t0 = time.perf_counter()
        starts = _descent_starts(p, ("certified", "lmi-free", "riccati"), None)
        t1 = time.perf_counter()
        starts += riccati_starts(p)
        t2 = time.perf_counter()
        d = descent_homogeneous(p, starts, lb_rtol=descent.LB_RTOL)
        t3 = time.perf_counter()
        win = [s for s in starts if s[0] == d.data["best_start"]]
        alone = descent_homogeneous(p, win, lb_rtol=descent.LB_RTOL)
        t4 = time.perf_counter()
        differ, compared = _batch_bits(p, starts)
        J = h2_cost(p, d.F, d.G).J
        nudged = descent_homogeneous(p, _nudged(starts), lb_rtol=descent.LB_RTOL)
        kron = descent_homogeneous(p, starts, lb_rtol=descent.LB_RTOL,
                                   evaluation="kron")
        row = {"instance": name, "designs_s": t1 - t0, "bfgs_s": t3 - t2,
               "alone_s": t4 - t3,
               "alone_same": bool(np.array_equal(alone.F, d.F)
                                  and np.array_equal(alone.G, d.G)),
               "alone_J_ratio": h2_cost(p, alone.F, alone.G).J / J,
               "iterations": sum(s["iterations"] for s in d.data["starts"]),
               "stop_reason": d.data["stop_reason"],
               "batch_bits_differ": differ, "batch_bits_compared": compared,
               "nudged_J_ratio": h2_cost(p, nudged.F, nudged.G).J / J,
               "kron_J_ratio": h2_cost(p, kron.F, kron.G).J / J}
        rows.append(row)
        out(f"{name!s:>5}  designs {row['designs_s']:6.3f} s  BFGS "
            f"{row['bfgs_s']:6.3f} s  winner alone {row['alone_s']:6.3f} s "
            f"(same: {row['alone_same']})"
            f"  J nudged / code {row['nudged_J_ratio']:.7f}  Kronecker / code "
            f"{row['kron_J_ratio']:.7f}  ({row['iterations']} iterations, best: "
            f"{row['stop_reason']})")
    fam = [r for r in rows if r["instance"] != "paper"]
    for key, label in (("nudged_J_ratio", f"starts moved by {NUDGE:g}"),
                       ("kron_J_ratio", "the Kronecker evaluation")):
        v = [r[key] for r in fam]
        out(f"{len(fam)} families instances, {label}: J more than 1e-4 higher on "
            f"{sum(x > 1 + 1e-4 for x in v)}, lower on {sum(x < 1 - 1e-4 for x in v)}, "
            f"within 1e-8 on {sum(abs(x - 1) <= 1e-8 for x in v)}")
    out(f"starting pairs whose J in one batch of all starts differs from their J "
        f"alone: {sum(r['batch_bits_differ'] for r in rows)} of "
        f"{sum(r['batch_bits_compared'] for r in rows)}")
    if fam:
        med = {k: statistics.median(r[k] for r in fam)
               for k in ("designs_s", "bfgs_s", "alone_s")}
        both = statistics.median(r["designs_s"] + r["bfgs_s"] for r in fam)
        oracle = statistics.median(r["designs_s"] + r["alone_s"] for r in fam)
        out(f"medians: starting designs {med['designs_s']:.3f} s, BFGS from every "
            f"start {med['bfgs_s']:.3f} s, the winning start alone "
            f"{med['alone_s']:.3f} s; designs + BFGS {both:.3f} s, "
            f"designs + the winner alone {oracle:.3f} s "
            f"(the winner alone repeats the design to the bit on "
            f"{sum(r['alone_same'] for r in fam)} of {len(fam)}, its J within 1e-8 "
            f"on {sum(abs(r['alone_J_ratio'] - 1) <= 1e-8 for r in fam)}, more than "
            f"1e-4 higher on {sum(r['alone_J_ratio'] > 1 + 1e-4 for r in fam)})")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--families", type=int, default=0, metavar="N",
                    help="also compare on the first N families instances")
    ap.add_argument("--gradients", type=int, default=0, metavar="N",
                    help="instead: gradients on request against every "
                         "gradient, on the paper's example and the first N "
                         "families instances")
    ap.add_argument("--target", type=int, default=None, metavar="N",
                    help="instead: stopping at the lower bound's tolerance "
                         "against running to the end, on the paper's example "
                         "and the first N families instances")
    ap.add_argument("--limits", type=int, default=None, metavar="N",
                    help="instead: the rounding sensitivity of descent's "
                         "result and the winning start's time alone, on the "
                         "paper's example and the first N families instances")
    args = ap.parse_args(argv)
    if args.limits is not None:
        rec = Recorder(Path(__file__).parent / "results" / "descent_limits")
        rec.save(rows=run_limits(args.limits, out=rec))
        return
    if args.target is not None:
        rec = Recorder(Path(__file__).parent / "results" / "descent_target")
        rec.save(rows=run_target(args.target, args.repeat, out=rec))
        return
    if args.gradients:
        rec = Recorder(Path(__file__).parent / "results" / "descent_gradients")
        rec.save(rows=run_gradients(args.gradients, args.repeat, out=rec))
        return
    run(args.repeat)
    if args.families:
        run_families(args.families)


if __name__ == "__main__":
    main()
