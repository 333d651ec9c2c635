"""Benchmarks run in a small form so they cannot rot; full size is slow."""

from unittest.mock import patch

import numpy as np
import pytest

from benchmarks import exact_h2, lmi_time
from h2lmi import design

from .reference_values import REFS, approx


def test_exact_h2_benchmark_small():
    rows = exact_h2.run(sizes=(4, 8), structured_only=(20,), repeat=1,
                        out=lambda *a: None)
    assert [r["M"] for r in rows] == [4, 8, 20]
    for r in rows[:2]:
        assert r["rel_diff"] < 1e-9


@pytest.mark.slow
def test_exact_h2_benchmark_full_size():
    rows = exact_h2.run(sizes=(50, 200), structured_only=(2000,), repeat=1)
    assert all(r.get("rel_diff", 0) < 1e-9 for r in rows)


def test_lmi_time_benchmark_small():
    rows = lmi_time.run(repeat=1, todo=[(("builtin", "paper-homogeneous"), "lmi-free")],
                        out=lambda *a: None)
    assert rows[0]["method"] == "lmi-free" and rows[0]["now"]["solves"] >= 1
    assert rows[0]["now"]["gamma"] == approx(REFS["hom.lmi_free.gamma"])


def test_descent_benchmark_small():
    """descent on the paper's example now, with the probe schedule, and the
    previous version's schedule replayed. Where a descent along the
    paper's valley (its infimum is at infinity) stops depends on the last
    bits of the arithmetic: J / LB - 1 was 4.4e-5 (previous) and 4.8e-5
    (now) on the machine the benchmark was recorded on, 5.1e-5 and 5.3e-5
    with OpenBLAS's Haswell kernels on an AMD EPYC, 6.1e-5 and 5.0e-5 with
    its Prescott kernels; so each is held to 1e-4 above the lower bound,
    not to a run's digits or iteration count."""
    from benchmarks import descent_time
    row = descent_time.run(repeat=1, out=lambda *a: None)
    assert row["ratio"] <= 1.0001   # the accuracy target on the paper example
    assert row["probe"]["J"] <= (1 + 1e-4) * row["now"]["J"]
    for label in ("now", "probe", "previous"):
        assert 1 <= row[label]["ratio"] <= 1 + 1e-4
        assert row[label]["iterations"] > 0
    rows = descent_time.run_families(count=2, out=lambda *a: None)
    assert len(rows) == 2 and all(r["J_ratio"] > 0 for r in rows)


def test_descent_target_benchmark_small():
    """The lower bound's stopping rule: where it fires, J is within
    lb_rtol = 5e-5 of the lower bound and at most that above the run
    without it (which follows the same path further); on the paper's
    example it fires on some machines and not on others (the descent then
    ends by its line search at 5.3e-5, benchmarks/README.md), so either
    way J / LB - 1 <= 1e-4. On families instance 2 (J / LB 1.026) it never
    fires, and the design is the same."""
    from benchmarks import descent_time
    rows = descent_time.run_target(first=2, count=1, repeat=1, out=lambda *a: None)
    paper, fam = rows
    if "target" in paper["stop_reason"]:
        assert paper["now_J_over_LB"] <= 1.00005
    assert paper["now_J_over_LB"] <= 1.0001
    assert 1 <= paper["J_ratio"] <= 1.00005
    assert fam["J_ratio"] == 1 and fam["before_J_over_LB"] > 1.00005


def test_descent_limits_small():
    """The limits benchmark on the paper's example and families instance 2:
    on the paper's example the winning start alone ends where the lockstep
    run of all starts ends (to the bit in benchmarks/results/descent_limits.txt;
    held to 1e-8 here, since a batch's last bits depend on the LAPACK
    build); on instance 2 (a proper local minimum, where the runs converge)
    neither the winner alone, nor the nudge, nor the Kronecker evaluation
    moves J by more than 1e-8; the nudged starts are within NUDGE of the
    starts."""
    from benchmarks import descent_time
    rows = descent_time.run_limits(count=1, first=2, out=lambda *a: None)
    paper, fam = rows
    assert abs(paper["alone_J_ratio"] - 1) <= 1e-8
    for key in ("alone_J_ratio", "nudged_J_ratio", "kron_J_ratio"):
        assert abs(fam[key] - 1) <= 1e-8
    assert 0 <= paper["batch_bits_differ"] <= paper["batch_bits_compared"] >= 1
    starts = [("s", np.array([[1.0, -2.0]]), np.array([[3.0], [4.0]]))]
    (_, F, G), = descent_time._nudged(starts)
    nudge = 1.01 * descent_time.NUDGE
    assert 0 < np.linalg.norm(F - starts[0][1]) <= nudge * np.sqrt(5)
    assert 0 < np.linalg.norm(G - starts[0][2]) <= nudge * 5


def test_apriori_programs_benchmark_small():
    from benchmarks import apriori_programs
    rows = apriori_programs.run(instances=1, first=2, out=lambda *a: None)
    assert [r["variant"] for r in rows] == ["cvxpy", "direct / 200", "direct / 100"]
    assert all(r["programs"] == rows[0]["programs"] > 0 for r in rows)
    # the direct programs verify (families instance 2: every program)
    assert rows[2]["verified"] == rows[2]["programs"]


def test_exact_h2_heterogeneous_small():
    rows = exact_h2.run_heterogeneous(sizes=(300,), full=(6,), models=3,
                                      out=lambda *a: None)
    assert rows[0]["rel_diff"] < 1e-9 and rows[1]["M"] == 300
    assert all(r["J"] > 0 for r in rows)


def test_exact_accuracy_benchmark_small():
    """benchmarks/exact_accuracy.py in a small form: its random problems
    stay below their estimate (what its table reports), the designs'
    comparison and the timing run."""
    from benchmarks import exact_accuracy

    quiet = lambda *a: None  # noqa: E731
    rows = exact_accuracy.run_random(count=8, out=quiet)
    ok = [r for r in rows if "ratio" in r]
    assert ok and all(r["ratio"] < 1 for r in ok)
    designs = exact_accuracy.run_designs(count=2, methods=("riccati",), out=quiet)
    assert designs and all(r["change"] < 1e-8 for r in designs)
    times = exact_accuracy.run_time(repeat=1, families=2, sizes=(50,), out=quiet)
    assert {r["case"] for r in times} >= {"paper, riccati", "M = 50"}
    speeds = exact_accuracy.run_dd_speed(out=quiet)
    assert {r["arithmetic"] for r in speeds} >= {"double", "double-double (h2lmi)"}


def test_graph_bounds_small_without_dense_matrices(monkeypatch):
    """The sparse path must not build an M x M matrix: dense conversions and
    dense eigensolvers raise while the bounds are computed."""
    import numpy as np
    import scipy.linalg as sla
    import scipy.sparse as sp

    from benchmarks import graph_bounds

    want = {}
    for fam in ("tree", "grid", "ring", "erdos-renyi"):
        g = graph_bounds._graph(fam, 2500, 0)
        lam = np.linalg.eigvalsh(g.L1.toarray())
        want[fam] = (lam[0], lam[-1], float(np.sum(lam**2)), float(np.sum(lam**4)))

    def boom(*a, **k):
        raise AssertionError("dense matrix on the sparse path")
    for cls in (sp.csr_array, sp.csc_array, sp.coo_array, sp.csr_matrix):
        monkeypatch.setattr(cls, "toarray", boom)
    monkeypatch.setattr(np.linalg, "eigvalsh", boom)
    monkeypatch.setattr(sla, "eigvalsh", boom)
    rows = graph_bounds.run(sizes=(2500,), check=0, out=lambda *a: None)
    for r in rows:
        l1, lM, tr2, tr4 = want[r["family"]]
        assert r["l1"] == pytest.approx(l1, rel=1e-8)
        assert r["lM"] == pytest.approx(lM, rel=1e-9)
        assert r["tr2"] == pytest.approx(tr2, rel=1e-10)
        assert r["tr4"] == pytest.approx(tr4, rel=1e-9)


@pytest.mark.slow
def test_graph_bounds_full_size():
    from benchmarks import graph_bounds
    rows = graph_bounds.run(sizes=(1_000_000,), families=("tree",), check=0)
    assert rows[0]["l1"] > 0


def test_lmi_scaling_small():
    from benchmarks import lmi_scaling
    quiet = dict(out=lambda *a: None)
    d = lmi_scaling.run_dims(dims=(2,), instances=1, repeat=1,
                             methods=("certified",), **quiet)
    s = lmi_scaling.run_sizes(sizes=(5, 40), repeat=1, methods=("certified",),
                              **quiet)
    v = lmi_scaling.run_solvers(dims=(2,), instances=1, **quiet)
    assert d[0]["certified"] > 0 and [r["M"] for r in s] == [5, 40]
    assert v[0]["rel_diff"] < 0.5  # both solvers certify comparable bounds
    # the speed target's line: the median per design over n >= 6
    lines = []
    d = lmi_scaling.run_dims(dims=(6,), instances=1, repeat=1, methods=("lmi",),
                             out=lines.append)
    assert d[0]["lmi_designs"] == [d[0]["lmi"]] and len(d[0]["lmi_steps"]) == 1
    assert lines[-1] == (f"n >= 6, median per design: lmi {d[0]['lmi']:.3f} s "
                         f"(1 designs, {int(d[0]['lmi_steps'][0] == 0)} start-only)")


def test_sweep_throughput_small():
    from benchmarks import sweep_throughput
    rows = sweep_throughput.run(instances=2, workers=(1,), out=lambda *a: None)
    assert [r["executor"] for r in rows] == ["local", "dask"]
    assert all(r["rate"] > 0 for r in rows)
    # instance 0 (||P|| = 2e7) failed Theorem 8's re-verification with
    # scipy's Riccati solution (its residual 200x its rounding level); the
    # Newton-refined one passes, under both executors
    assert [r["errors"] for r in rows] == [0, 0]


def test_saved_runs_make_plots(tmp_path, capsys):
    import json

    from benchmarks import graph_bounds, lmi_scaling, plots
    from benchmarks.record import Recorder

    rec = Recorder(tmp_path / "exact_h2")
    rec.save(homogeneous=exact_h2.run(sizes=(4,), structured_only=(30,),
                                      repeat=1, out=rec),
             heterogeneous=exact_h2.run_heterogeneous(sizes=(40,), full=(4,),
                                                      models=2, out=rec))
    rec = Recorder(tmp_path / "graph_bounds")
    rec.save(rows=graph_bounds.run(sizes=(100, 400), families=("ring",), out=rec))
    rec = Recorder(tmp_path / "lmi_scaling")
    q = dict(methods=("certified",), out=rec)
    rec.save(dims=lmi_scaling.run_dims(dims=(2, 3), instances=1, repeat=1, **q),
             sizes=lmi_scaling.run_sizes(sizes=(5, 20), repeat=1, **q), solvers=[])
    doc = json.loads((tmp_path / "exact_h2.json").read_text())
    assert "cores" in doc["machine"] and doc["homogeneous"][0]["M"] == 4
    assert (tmp_path / "exact_h2.txt").read_text().startswith("# machine:")
    plots.main(["--results", str(tmp_path)])
    for name in ("exact_h2", "graph_bounds", "lmi_scaling"):
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000
    capsys.readouterr()


def test_apriori_tree_small_without_dense_matrices(monkeypatch):
    """`certify`'s path on a sparse tree (the 10^6-follower benchmark in
    small form): no dense M x M matrix, the enclosure of the spectrum
    proved by inertia and containing numpy's dense spectrum, and the
    certificate above the exact J (all eigenvalues, computed beforehand)."""
    import numpy as np
    import scipy.linalg as sla
    import scipy.sparse as sp

    from benchmarks import apriori_certificates as ac

    M = 3000
    from h2lmi import builtin_problem
    agent = builtin_problem("paper-homogeneous").agent
    ref = ac.tree(M, exact=True, out=lambda *a: None)       # dense allowed here
    lam = np.linalg.eigvalsh(ac.random_graph(
        0, followers=M, leaders=3, family="tree", extra_edges=0.0,
        leader_links=(ref["links_per_leader"],) * 2).L1.toarray())

    def guard(real):       # small dense matrices (cvxpy's n x n data) pass
        def check(X, *a, **k):
            if tuple(np.shape(X)) == (M, M):
                raise AssertionError("dense M x M matrix on the sparse path")
            return real(X, *a, **k)
        return check
    for cls in (sp.csr_array, sp.csc_array, sp.coo_array, sp.csr_matrix,
                sp.csc_matrix, sp.coo_matrix):
        monkeypatch.setattr(cls, "toarray", guard(cls.toarray))
    monkeypatch.setattr(np.linalg, "eigvalsh", guard(np.linalg.eigvalsh))
    monkeypatch.setattr(sla, "eigvalsh", guard(sla.eigvalsh))
    r = ac.tree(M, agent=agent, out=lambda *a: None)
    assert r["enclosure"] == "inertia" and r["status"] == "certified"
    assert r["lambda_min"] <= lam[0] and lam[-1] <= r["lambda_max"]
    assert r["lambda_min"] == pytest.approx(lam[0], rel=1e-6)
    assert ref["J"] <= r["a_priori_gamma"] <= 1.01 * ref["J"]


def test_apriori_families_small():
    """Two instances of the families benchmark: certified, no gamma below J,
    and the lowest J of the checked-in sweep (when pyarrow reads it) not
    below this run's lower bound (a lower bound is never above the truth)."""
    from benchmarks import apriori_certificates as ac
    res = ac.families(count=2, out=lambda *a: None)
    s = res["summary"]
    assert s["certified"] == 2 and s["wrong_numbers"] == []
    best = ac._sweep_best_J()
    for r in res["rows"]:
        assert r["lower_bound"] <= r["J"] <= r["gamma"]
        if r["instance"] in best:
            assert best[r["instance"]] >= r["lower_bound"]
    if best:
        assert s["best_J_over_lb_p95"] >= 1.0


def test_apriori_scaling_small():
    """One families instance, the previous and the current program scaling:
    both verify, and every verified gamma is at least J."""
    from benchmarks import apriori_scaling as sc
    rows = sc.run(first=2, count=1, variants=(sc.VARIANTS[0], sc.VARIANTS[3]),
                  degrees=(3,), out=lambda *a: None)
    assert [r["variant"] for r in rows] == [sc.VARIANTS[0][0], sc.VARIANTS[3][0]]
    assert all(r["failed"] == 0 and len(r["ratios"]) == 1 for r in rows)
    assert all(x >= 1.0 for r in rows for x in r["ratios"])


def test_solver_threads_small():
    """Clarabel on one thread and on its default threads: on one instance's
    certificate programs the objectives agree to the solver's tolerance (the
    threads change the rounding of some factorisations, not the solution),
    and so do the LMI bounds at n = 6."""
    from benchmarks import solver_threads
    row = solver_threads.run_programs(count=1, out=lambda *a: None)
    assert row["programs"] > 0 and row["max_objective_difference"] < 1e-6
    rows = solver_threads.run_dims(dims=(6,), instances=1, out=lambda *a: None)
    assert [r["identical"] for r in rows] == [1, 1]


def test_certified_time_small():
    """certified with its refinement on the Kronecker evaluation (the code),
    on the cascade, one gain pair per call and every gradient solved with
    J (the benchmark's test doubles): on the paper's example the code's
    refinement really evaluates by the Kronecker solve, the cascade's does
    not, one pair per call evaluates the same pairs, and the eager double
    solves more adjoint equations than the code; on one families instance
    the cascade certifies above the lower bound and the other doubles
    repeat the code's gamma to the bit (the full-eig double's stability test
    really runs: it is spied on)."""
    import h2lmi
    from benchmarks import certified_time
    paper = h2lmi.builtin_problem("paper-homogeneous")
    pairs, calls, grads = {}, {}, {}
    real = certified_time._KRON_MODES
    init, gradients = real.__init__, real.gradients
    for variant in certified_time.VARIANTS:
        seen, asked = [], []

        def spy_init(self, problem, Fs, Gs, seen=seen):
            seen.append(len(Fs))
            init(self, problem, Fs, Gs)

        def spy_gradients(self, index, asked=asked):
            asked.append(len(index))
            return gradients(self, index)

        with patch.object(real, "__init__", spy_init), \
                patch.object(real, "gradients", spy_gradients), \
                certified_time._variant(variant):
            design(paper, "certified")
        pairs[variant], calls[variant] = sum(seen), len(seen)
        grads[variant] = sum(asked)
    assert pairs["kron"] > 100 * max(pairs["cascade"], 1)
    assert pairs["one-by-one"] == calls["one-by-one"] == pairs["kron"] > calls["kron"]
    # the code solves fewer adjoints than the eager double: one per wanted gradient
    assert pairs["eager"] == pairs["kron"] and grads["kron"] < grads["eager"]
    assert pairs["full-eig"] == pairs["kron"]
    with patch.object(certified_time, "_full_eig",
                      wraps=certified_time._full_eig) as full:
        with certified_time._variant("full-eig"):
            design(paper, "certified")
    assert full.call_count == calls["kron"]
    with patch.object(certified_time, "_whole_grid",
                      wraps=certified_time._whole_grid) as whole:
        with certified_time._variant("full-grid"):
            design(paper, "certified")
    assert whole.call_count > 0
    row = certified_time.run(first=0, count=1, out=lambda *a: None)[0]
    assert row["kron_gamma"] >= row["lower_bound"]
    assert row["cascade_gamma"] >= row["lower_bound"]
    # refine_above = 1.05 only adds candidates: never a higher bound
    row = certified_time.run(first=20, count=1, out=lambda *a: None,
                             variants=("kron", "refine-1.05"))[0]
    assert row["ratio"] <= 1 and row["refine-1.05_gamma"] >= row["lower_bound"]
    for double in ("one-by-one", "eager", "full-eig", "full-grid"):
        row = certified_time.run(first=0, count=1, out=lambda *a: None,
                                 variants=(double, "kron"))[0]
        assert row["ratio"] == 1


def test_paper_figures_benchmark_small():
    from benchmarks import paper_figures_time
    rows = paper_figures_time.run(samples=2, workers=(2,), out=lambda *a: None)
    assert rows[0]["files"] == 20


def test_lmi_ladder_small():
    """Two robustness instances under each SCS rule: rescuing with the same
    iterations never has more start-only designs than always trying SCS (by
    construction: the two rules differ only after a design's first verified
    step)."""
    from benchmarks import lmi_ladder
    s = lmi_ladder.run(count=2, seed=0, rules=("before", "rescue-20000"),
                       out=lambda *a: None)
    for m in lmi_ladder.METHODS:
        assert s["rescue-20000"][m]["start_only"] <= s["before"][m]["start_only"]
        assert s["before"][m]["same"] == 2 and s["before"][m]["errors"] == 0


def _under_rules(rules, problem, method):
    """``{rule: (gamma, verified LMI steps, solves, ladder log)}`` of one
    design under each of benchmarks/lmi_ladder.py's rules."""
    from benchmarks import lmi_ladder
    got = {}
    for rule in rules:
        with lmi_ladder._rule(rule):
            r = design(problem, method)
        d = r.design.data
        got[rule] = (r.gamma, d["lmi_steps"], len(d["solve_seconds"]),
                     tuple(d["ladder_log"]))
    return got


def test_lmi_ladder_levels_small():
    """One n = 10 instance of lmi_scaling (start-only: every rung fails) with
    the feasibility rung's 1 % probe and with every level in order: the same
    bound, no more start-only designs, no more solves (fewer with OpenBLAS's
    Haswell kernels, as many, 7, with its Prescott kernels: whether a
    level's solve fails depends on the last bits)."""
    from benchmarks import lmi_ladder
    from benchmarks.lmi_scaling import _instances
    got = _under_rules(lmi_ladder.LEVEL_RULES, _instances(10, 8, 1, 0)[0], "lmi")
    before, now = got["all-levels"], got["rescue"]
    # the same bound: a convex optimum, to the solver's tolerance (7e-10
    # apart with OpenBLAS's Sandybridge kernels, equal with others)
    assert now[0] == pytest.approx(before[0], rel=1e-8)
    assert now[1] > 0 or before[1] == 0          # not start-only unless both
    assert now[2] <= before[2]


def test_lmi_ladder_skip_small():
    """The same n = 10 instance with and without skipping the retry rungs
    after a solver failure on the first rung: the skip rule solves fewer
    programs, logs what it skipped, and its design is no worse. On families
    instance 142 Clarabel fails on lmi-free's first step: the rule keeps the
    SCS rung (which verifies it with some BLAS kernels and not with
    others), and the design is the same."""
    from benchmarks import lmi_ladder
    from benchmarks.lmi_scaling import _instances

    from .strategies import families_instance
    got = _under_rules(lmi_ladder.SKIP_RULES, _instances(10, 8, 1, 0)[0], "lmi")
    before, now = got["no-skip"], got["rescue"]
    # no worse (a convex optimum to the solver's tolerance); how many LMI
    # steps verify on the way there depends on the kernels (3 and 2 with
    # OpenBLAS's Sandybridge kernels)
    assert now[0] <= before[0] * (1 + 1e-8)
    assert now[1] > 0 or before[1] == 0
    assert now[2] < before[2]
    assert "skipped (the solver failed on the first rung)" in " ".join(now[3])
    assert "skipped (the solver failed" not in " ".join(before[3])
    got = _under_rules(lmi_ladder.SKIP_RULES, families_instance(142), "lmi-free")
    assert got["rescue"][0] == got["no-skip"][0]
    first_step = got["rescue"][3][0]
    assert "scs:" in first_step and "scs: skipped" not in first_step
    assert "skipped" in first_step


def test_lmi_ladder_scs_size_small():
    """The SCS rescue rung at every n and only for n <= 3: on the n = 10
    instance (where it never verified) the same design to the bit with one
    solve fewer and the skip logged; on families instance 142 (n = 2, SCS
    tried on lmi-free's first step) both rules are the same run; the tally
    counts the SCS attempts of one robustness instance."""
    from benchmarks import lmi_ladder
    from benchmarks.lmi_scaling import _instances

    from .strategies import families_instance
    got = _under_rules(lmi_ladder.SIZE_RULES, _instances(10, 8, 1, 0)[0], "lmi")
    before, now = got["scs-any-n"], got["rescue"]
    assert now[:2] == before[:2] and now[2] == before[2] - 1
    assert "scs: skipped (n = 10 > 3" in now[3][0] and "scs: '" in before[3][0]
    got = _under_rules(lmi_ladder.SIZE_RULES, families_instance(142), "lmi-free")
    assert got["rescue"] == got["scs-any-n"]
    assert "scs:" in got["rescue"][3][0] and "scs: skipped" not in got["rescue"][3][0]
    tally = lmi_ladder.run_scs_outcomes(count=1, families=0, dims=(6,),
                                        out=lambda *a: None)
    assert all(0 <= ok <= tried for tried, ok in tally.values())


def test_lmi_ladder_outcomes_small():
    """The log tally behind the skip rules, on one robustness and one n = 10
    instance: every feasibility rung and every solver failure is counted
    once, and a log entry is parsed as the ladder writes it."""
    from benchmarks import lmi_ladder
    s = lmi_ladder.run_outcomes(count=1, dims=(10,), out=lambda *a: None)
    assert s["steps"] > 0 and sum(s["after_failure"].values()) <= s["steps"]
    assert sum(v for _, _, v in s["after_probe"]) <= s["steps"]
    entry = ("P 2: clarabel: CLARABEL failed (x); margins x100: 'optimal', fails "
             "re-verification (P > 0); feasibility below the bound (1% lower): "
             "verified; feasibility below the bound (50% lower): verified")
    assert lmi_ladder._step_outcomes(entry) == (
        True, "feasibility below the bound (1% lower)", "verified",
        "feasibility below the bound (50% lower)")


def test_dense_eigenvalues_small():
    from benchmarks import dense_eigenvalues
    from h2lmi.linalg.spectrum import _two_stage
    if _two_stage() is None:
        pytest.skip("this scipy build bundles no OpenBLAS with dsyevd_2stage")
    rows = dense_eigenvalues.run(sizes=(300,), out=lambda *a: None)
    assert rows[0]["rel_diff"] < 1e-12


def test_directed_h2_benchmark_small():
    from benchmarks import directed_h2
    rows = directed_h2.run(sizes=(12, 60), full=(12,), out=lambda *a: None)
    assert rows[0]["rel_diff"] < 1e-9 and rows[1]["M"] == 60 and rows[1]["J"] > 0
    grads = directed_h2.run_gradient(sizes=(10,), out=lambda *a: None)
    assert grads[0]["grad_rel_diff"] < 1e-8
    des = directed_h2.design_small(out=lambda *a: None)
    assert des.bound == "certified" and des.certificate.passed


def test_sweep_compare_small(tmp_path):
    """The checked-in families table against itself (all identical) and
    against a copy with one gamma raised by 1 % and one status changed."""
    from pathlib import Path

    from benchmarks import sweep_compare
    from h2lmi.batch.results import read_rows, write_rows
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "results"
    rows = read_rows(path / "sweep_families.parquet")[:60]
    s = sweep_compare.compare(rows, rows, out=lambda *a: None)
    assert s["rows"] == 60 and s["numbers"]["gamma"]["identical"] == 60
    changed = [dict(r) for r in rows]
    k = next(i for i, r in enumerate(changed) if r["method"] == "lmi")
    changed[k]["gamma"] *= 1.01
    changed[k]["status"] = "violated"
    write_rows(tmp_path / "new.csv", changed)
    s = sweep_compare.compare(rows, read_rows(tmp_path / "new.csv"),
                              out=lambda *a: None)
    g = s["numbers"]["gamma"]
    assert g["differ"] == 1 and g["by_method"] == {"lmi": 1}
    assert abs(g["max_rise"] - 0.01) < 1e-12 and g["max_fall"] == 0
    assert s["numbers"]["J"]["differ"] == 0 and len(s["status_changes"]) == 1


def test_descent_gradients_small():
    """Descent with gradients on request and with every gradient computed
    (the test double): the same design to the bit on the paper's example
    and one families instance."""
    from benchmarks import descent_time
    rows = descent_time.run_gradients(count=1, repeat=1, out=lambda *a: None)
    assert len(rows) == 2 and all(r["same"] for r in rows)


def test_multistart_small():
    """More starts on families instance 72 (certified 1.65 x the lower
    bound): every run ends at or above the best, the best is no worse than
    descent's own design, and J stays above the lower bound."""
    from benchmarks import multistart
    rows = multistart.run(instances=[72], perturbed=2, out=lambda *a: None)
    r = rows[0]
    assert 1 <= r["best"] <= r["descent"] and r["within_1e-4"] >= 1
    assert r["starts"] >= 2 and r["random_run"] == 0
    # random LQG starts, each run to the end: stabilising draws run, none
    # ends below the best or the lower bound, and the hard instances'
    # table (the checked-in sweep) has 72 among them
    rows = multistart.run(instances=[72], perturbed=0, random=12,
                          out=lambda *a: None)
    r = rows[0]
    assert 1 <= r["random_run"] <= 12
    assert 1 <= r["best"] <= r["random_best"]
    assert 72 in multistart._hard_instances(1.5, "sweep")
    assert 72 not in multistart._hard_instances(1.7, "sweep")


def test_descent_in_sweeps_small():
    """The sweep's starts with certified's recorded Kalman-route gains end
    where descent computing them again ends, to the bit (instance 0)."""
    from benchmarks import descent_in_sweeps
    rows = descent_in_sweeps.run(count=1, out=lambda *a: None)
    assert len(rows) == 1 and rows[0]["same"]
    assert rows[0]["J_ratio"] <= 1 + 1e-4


def test_kernel_check_lists_and_runs_one_kernel():
    """benchmarks/kernel_check.py in a small form: the kernels follow the
    CPU flags (Prescott on every x86-64, SkylakeX only with AVX-512); the
    native child's environment is this one, unchanged; one child run of a
    single numerical test with the native kernel (the suite itself never
    starts a process with another kernel: other kernels are emulated only
    by the benchmark command)."""
    import os

    from benchmarks import kernel_check

    assert kernel_check.runnable_kernels("x86_64", {"sse3"}) == ["Prescott"]
    assert kernel_check.runnable_kernels(
        "x86_64", {"sse3", "avx", "avx2", "fma"}) == ["Prescott", "Sandybridge",
                                                      "Haswell", "Zen"]
    assert "SkylakeX" in kernel_check.runnable_kernels("x86_64", {"avx512f"})
    assert kernel_check.runnable_kernels("riscv64", set()) == []
    assert kernel_check._child_env(None) == dict(os.environ)
    rows = kernel_check.run([None], args=(
        "-n", "0", "tests/test_h2.py::test_paper_examples_structured_equals_full"),
        out=lambda *a: None)
    assert rows[0]["kernel"] == "native" and rows[0]["returncode"] == 0
    assert rows[0]["passed"] == 1 and rows[0]["failed"] == 0


def test_kernel_spread_small(tmp_path):
    """benchmarks/kernel_spread.py in a small form, with the native kernel
    only (the suite never starts a process with another kernel): the first
    two families instances swept (descent alone) and designed alone in a
    child agree to the bit, and the spread of a table against itself
    counts every row as identical."""
    from benchmarks import kernel_spread

    def quiet(*a):
        return None
    sweep = kernel_spread.run_sweeps(["native"], ["descent"], limit=2,
                                     directory=tmp_path / "sweep",
                                     out=quiet)["native"][0]
    alone = kernel_spread.run_designs(["native"], ["descent"], [0, 1], {},
                                      out=quiet,
                                      directory=tmp_path / "alone")["native"][0]
    s = kernel_spread.spread(sweep, alone, ["descent"])["descent"]
    assert s["instances"] == 2 and s["identical"] == 2 and s["within_0.0001"] == 2
    med = kernel_spread.medians(alone, ["descent"])["descent"]
    assert med["J_over_lb"] >= 1 and med["errors"] == 0


def test_same_designs_small():
    """The refactor check in a small form: the designs of the paper's
    examples and one families instance, compared with themselves (equal)
    and with one gamma nudged by 1e-9 (caught at rtol 1e-12)."""
    from benchmarks import same_designs
    rows = same_designs.designs(count=1, out=lambda *_: None)
    assert {"paper-homogeneous / descent", "paper-directed / descent",
            "families 0 / certified"} <= set(rows)
    assert same_designs.compare(rows, rows, out=lambda *_: None) == 0
    key = "paper-homogeneous / certified"
    nudged = {**rows, key: {**rows[key], "gamma": rows[key]["gamma"] * (1 + 1e-9)}}
    assert same_designs.compare(rows, nudged, out=lambda *_: None) == 1
