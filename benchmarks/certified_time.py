"""Method ``certified``: its refinement's descent on the Kronecker evaluation
(the code) against the batched cascade, side by side.

Run ``python -m benchmarks.certified_time [--first 0] [--count 30]
[--variants kron,cascade]``.

``certified`` refines its Kalman-route (and recipe) gains by a descent on
the exact J with the halving line search, then certifies them. That descent
evaluates J and its gradient with the ``2n x 2n`` Kronecker solve of every
mode (:func:`h2lmi.evaluate.kron.cost_and_gradient`); the "cascade"
variant (a test double of ``descent_homogeneous`` that drops
``evaluation="kron"`` where the refinement asks for it) uses the batched
eigen-decomposition cascade (:class:`h2lmi.evaluate.cascade.CascadeModes`)
as method ``descent`` does. The two evaluations agree to about 1e-13
relative, but after hundreds of iterations the iterates part, so the
refined gains, and with them gamma, can end elsewhere: this compares the
whole design, instance by instance, on the families spec (both variants in
one process, alternately). The cascade is faster; it stays out of
``certified`` because on the whole families spec more of its bounds rose
than fell, one of them to the common-``P`` fallback (benchmarks/README.md).

``--variants one-by-one,kron``: the Kronecker evaluation one gain pair per
call (the code before :class:`h2lmi.evaluate.kron.KronModes` batched the
pairs a lockstep round evaluates; a test double) against the code.
``--variants eager,kron``: every evaluated pair's gradient solved with its
``J`` (the code before the adjoint solves were made lazy; a test double)
against the code, which solves them only for the pairs whose gradient the
line search asks for. ``--variants full-eig,kron``: the stability of every
mode decided from the eigenvalues of its ``2n x 2n`` matrix (the code
before :func:`h2lmi.protocols.paper.modes_hurwitz` used the triangular
blocks; a test double) against the code. ``--variants full-grid,kron``: the
interval grid of :func:`h2lmi.evaluate.mode_family.stable_on_interval` tested
whole (the code before :func:`h2lmi.linalg.checks.all_hurwitz` stopped at
the first unstable chunk; a test double) against the code. These doubles
give the same numbers to the bit, so gamma must not move.
``--variants kron,refine-1.05``: the code against
``certified(refine_above=1.05)`` (descent's schedule as a candidate
whenever the best bound is above 1.05 times the lower bound, instead of
2): more search, lower bounds, more time.
"""

from __future__ import annotations

import argparse
import statistics
import time
from contextlib import nullcontext
from pathlib import Path
from unittest.mock import patch

import numpy as np

from h2lmi import design
from h2lmi.evaluate import gradient
from h2lmi.evaluate.optimal import lower_bound
from h2lmi.linalg.checks import hurwitz
from h2lmi.methods import descent

from .record import Recorder

SPEC = Path(__file__).parent / "specs" / "families.toml"
VARIANTS = ("kron", "cascade", "one-by-one", "eager", "full-eig", "full-grid",
            "refine-1.05")
#: Variants that are the code with other options of ``certified``.
OPTIONS = {"refine-1.05": {"refine_above": 1.05}}


def _variant(name):
    """``certified`` as ``name`` says ("kron": the code; "cascade": the
    refinement's descent on the cascade evaluation; "one-by-one": the
    Kronecker evaluation one gain pair per call; "eager": every pair's
    gradient solved with its J), as a context manager."""
    if name == "kron" or name in OPTIONS:
        return nullcontext()
    if name == "one-by-one":
        return patch.object(gradient, "KronModes", _OneByOne)
    if name == "eager":
        return patch.object(gradient, "KronModes", _Eager)
    if name == "full-eig":
        from h2lmi.evaluate import kron
        return patch.object(kron, "modes_hurwitz", _full_eig)
    if name == "full-grid":
        from h2lmi.evaluate import mode_family
        return patch.object(mode_family, "all_hurwitz", _whole_grid)
    current = descent.descent_homogeneous

    def cascade(problem, initial, **options):
        if options.get("line_search") == "halve":   # the refinement's descent
            options = {k: v for k, v in options.items() if k != "evaluation"}
        return current(problem, initial, **options)

    from h2lmi.methods import refinement
    return patch.object(refinement, "descent_homogeneous", cascade)


#: The code's evaluation (the doubles below wrap it while it is patched).
_KRON_MODES = gradient.KronModes


class _OneByOne:
    """:class:`~h2lmi.evaluate.kron.KronModes` of each pair on its own."""

    def __init__(self, problem, Fs, Gs):
        self._each = [_KRON_MODES(problem, F[None], G[None]) for F, G in zip(Fs, Gs)]
        self.costs = np.array([m.costs[0] for m in self._each])

    def gradients(self, index):
        return [self._each[k].gradients([0])[0] for k in index]


class _Eager(_KRON_MODES):
    """:class:`~h2lmi.evaluate.kron.KronModes` with the gradient of every
    stable pair solved at once with ``J``."""

    def __init__(self, problem, Fs, Gs):
        super().__init__(problem, Fs, Gs)
        stable = np.flatnonzero(np.isfinite(self.costs))
        self._done = dict(zip(stable.tolist(), super().gradients(stable)))

    def gradients(self, index):
        return [self._done[int(k)] for k in index]


def _full_eig(problem, F, G, A_modes):
    """Mode stability from the ``2n x 2n`` eigenvalues (the previous code)."""
    return hurwitz(A_modes)


def _whole_grid(A, *, rtol):
    """The interval grid tested whole (the previous code)."""
    return bool(hurwitz(A, rtol=rtol).all())


def run(first=0, count=30, out=print, variants=("kron", "cascade")):
    """Rows ``{instance, <variant>_s, <variant>_gamma, lower_bound, ratio}``
    (``ratio``: the second variant's gamma over the first's)."""
    if len(variants) != 2 or not set(variants) <= set(VARIANTS):
        raise ValueError(f"two of {VARIANTS}, got {variants!r}")
    a, b = variants
    from h2lmi.batch.spec import load_spec

    spec = load_spec(SPEC)
    design(spec.instance_at(first).problem, "riccati")          # imports
    rows = []
    out(f"{'inst':>4} " + " ".join(f"{v + ' s':>10} {v + ' g/LB':>12}"
                                   for v in variants) + f" {'ratio':>10}")
    for i in range(first, first + count):
        problem = spec.instance_at(i).problem
        if problem is None:
            continue
        row = {"instance": i, "lower_bound": lower_bound(problem)}
        for v in variants:
            with _variant(v):
                t0 = time.perf_counter()
                r = design(problem, "certified", **OPTIONS.get(v, {}))
                row[f"{v}_s"] = time.perf_counter() - t0
            row[f"{v}_gamma"] = r.gamma
        row["ratio"] = row[f"{b}_gamma"] / row[f"{a}_gamma"]
        rows.append(row)
        lb = row["lower_bound"]
        out(f"{i:>4} " + " ".join(f"{row[v + '_s']:>10.3f} "
                                  f"{row[v + '_gamma'] / lb:>12.6f}" for v in variants)
            + f" {row['ratio']:>10.6f}")
    ratios = [r["ratio"] for r in rows]
    ta = sum(r[f"{a}_s"] for r in rows)
    tb = sum(r[f"{b}_s"] for r in rows)
    out(f"{len(rows)} instances: certified {a} {ta:.1f} s -> {b} {tb:.1f} s "
        f"({ta / tb:.2f}x); median {statistics.median(r[a + '_s'] for r in rows):.3f}"
        f" s -> {statistics.median(r[b + '_s'] for r in rows):.3f} s; gamma {b} / "
        f"{a} median {statistics.median(ratios):.7f}, identical on "
        f"{sum(x == 1 for x in ratios)}, higher by > 1e-4 on "
        f"{sum(x > 1 + 1e-4 for x in ratios)}, lower by > 1e-4 on "
        f"{sum(x < 1 - 1e-4 for x in ratios)}, min {min(ratios):.4f}, "
        f"max {max(ratios):.4f}")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--count", type=int, default=30)
    ap.add_argument("--variants", default="kron,cascade",
                    help=f"two of {', '.join(VARIANTS)}, comma-separated "
                         f"(default kron,cascade)")
    args = ap.parse_args(argv)
    variants = tuple(args.variants.split(","))
    if len(variants) != 2 or not set(variants) <= set(VARIANTS):
        ap.error(f"--variants: two of {', '.join(VARIANTS)}")
    name = "certified_time" + ("" if variants == ("kron", "cascade")
                               else "_" + "_".join(variants).replace("-", "")
                               .replace(".", ""))
    rec = Recorder(Path(__file__).parent / "results" / name)
    rec.save(rows=run(args.first, args.count, out=rec, variants=variants))


if __name__ == "__main__":
    main()
