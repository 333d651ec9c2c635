"""Sweeps: specs, seeded instances, rows, resuming, both executors, reports."""

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from h2lmi.batch.report import summarise, summary_table
from h2lmi.batch.results import COLUMNS, TIMING_COLUMNS, read_rows, write_rows
from h2lmi.batch.spec import spec_from_dict
from h2lmi.batch.sweep import run_sweep
from h2lmi.cli import main
from h2lmi.errors import GraphError, ParameterError, ProblemFileError
from h2lmi.model.generate import GRAPH_FAMILIES, random_graph

METHODS = ["riccati", "lmi", "certified", "li2017"]


def _spec(instances=4, methods=METHODS, kind="homogeneous", seed=7, **inst):
    base = ({"n": {"min": 2, "max": 3}, "followers": {"min": 3, "max": 7},
             "family": list(GRAPH_FAMILIES)} if kind == "homogeneous" else
            {"followers": {"min": 2, "max": 4}})
    return {"sweep": {"name": "t", "seed": seed, "instances": instances,
                      "kind": kind, "methods": list(methods)},
            "instance": {**base, **inst}}


def _strip(rows):
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def _bits(rows):
    """Rows as exact text (NaN equals NaN, floats to the last bit)."""
    return [json.dumps(r, sort_keys=True) for r in rows]


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(_strip(a), _strip(b)):
        for k in x:
            if isinstance(x[k], float) and math.isnan(x[k]):
                assert math.isnan(y[k]), k
            else:
                assert x[k] == y[k], (k, x[k], y[k])


# ------------------------------------------------------------ graph families
@given(family=st.sampled_from(GRAPH_FAMILIES), M=st.integers(1, 40),
       K=st.integers(1, 4), seed=st.integers(0, 2**32 - 1))
def test_every_family_satisfies_assumption_1(family, M, K, seed):
    g = random_graph(seed, followers=M, leaders=K, family=family)
    assert g.n_followers == M and g.n_leaders == K  # validated by Graph
    assert g.lambda_min > 0
    np.testing.assert_allclose(g.hull_weights().sum(axis=1), 1.0, atol=1e-10)


def test_family_shapes():
    M = 12
    deg = lambda g: np.asarray((g.L1 != 0).sum(axis=1)).ravel() - 1  # noqa: E731
    ring = random_graph(0, followers=M, family="ring", leader_links=(1, 1))
    assert np.all(deg(ring) == 2)
    star = random_graph(0, followers=M, family="star")
    assert sorted(deg(star))[-1] == M - 1 and sorted(deg(star))[-2] == 1
    grid = random_graph(0, followers=M, family="grid", shape=(3, 4))
    assert sorted(deg(grid)) == [2] * 4 + [3] * 6 + [4] * 2
    tree = random_graph(0, followers=M, family="tree", extra_edges=0)
    assert int((tree.L1 != 0).sum() - M) == 2 * (M - 1)  # a tree: M - 1 edges
    w = random_graph(0, followers=M, family="ring", weights=(0.5, 2.0))
    off = -w.L1.toarray()[~np.eye(M, dtype=bool)]
    assert off[off > 0].min() >= 0.5 and off.max() <= 2.0


def test_same_seed_same_graph_and_big_sparse_graphs():
    a = random_graph(3, followers=200, family="erdos-renyi")
    b = random_graph(3, followers=200, family="erdos-renyi")
    assert (a.L1 != b.L1).nnz == 0
    # 20,000 followers: pairs are sampled, not enumerated
    g = random_graph(1, followers=20_000, family="tree", extra_edges=1e-4)
    assert 20_000 - 1 < g.L1.nnz / 2 < 20_000 + 40_000


def test_bad_graph_options():
    with pytest.raises(ParameterError, match="unknown graph family"):
        random_graph(0, family="hypercube")
    with pytest.raises(ParameterError, match="disconnected"):
        random_graph(0, followers=50, family="erdos-renyi", p=0.001)
    with pytest.raises(ParameterError, match="grid shape"):
        random_graph(0, followers=10, family="grid", shape=(3, 4))
    with pytest.raises(ParameterError, match="weights"):
        random_graph(0, family="ring", weights=(0, 1))
    with pytest.raises(GraphError):  # Graph itself still guards Assumption 1
        from h2lmi.model.graph import Graph
        Graph.from_edges([[1, 2]], 3, 1)


# -------------------------------------------------------------------- specs
@pytest.mark.parametrize("change, match", [
    ({"sweep": {"instances": 0}}, "instances"),
    ({"sweep": {"kind": "mixed"}}, "kind"),
    ({"sweep": {"methods": ["nope"]}}, "unknown method"),
    ({"sweep": {"methods": ["qin2018"]}}, "does not support"),
    ({"sweep": {"colour": 1}}, "colour"),
    ({"instance": {"dims": 3}}, "does not take dims"),
    ({"instance": {"n": {"min": 3}}}, "min and max"),
    ({"instance": {"n": {"min": 3, "max": 2}}}, "min <= max"),
    ({"instance": {"n": {"min": 2.5, "max": 3}}}, "integer bounds"),
    ({"instance": {"family": ["tree", "cube"]}}, "unknown graph family"),
    ({"instance": {"scale": "big"}}, "expected float"),
    ({"options": {"lmi": {"colour": 1}}}, "does not take colour"),
    ({"options": {"descent": {}}}, "not in the sweep"),
    ({"extra": {}}, "unknown section"),
])
def test_spec_errors_are_specific(change, match):
    data = _spec()
    for section, values in change.items():
        data.setdefault(section, {}).update(values)
    with pytest.raises(ParameterError, match=match):
        spec_from_dict(data)


def test_instances_are_seeded_and_independent():
    s4, s9 = spec_from_dict(_spec(4)), spec_from_dict(_spec(9))
    assert s4.fingerprint == s9.fingerprint  # the count is not part of it
    for i in range(4):
        a, b = s4.instance_at(i), s9.instance_at(i)
        assert dict(a.params) == dict(b.params)
        np.testing.assert_array_equal(a.problem.agent.A, b.problem.agent.A)
        assert (a.problem.graph.L1 != b.problem.graph.L1).nnz == 0
    other = spec_from_dict(_spec(4, seed=8))
    assert other.fingerprint != s4.fingerprint
    assert not np.array_equal(other.instance_at(0).problem.agent.A,
                              s4.instance_at(0).problem.agent.A)


# ------------------------------------------------------------------- sweeps
@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "local.csv"
    return run_sweep(_spec(5), out, workers=2, progress=False)


def test_rows_and_invariants(local_run):
    rows = local_run.rows
    assert len(rows) == 5 * len(METHODS) and local_run.computed == len(rows)
    assert [r["method"] for r in rows[:4]] == METHODS
    for r in rows:
        assert set(r) == set(COLUMNS)
        assert r["status"] in ("certified", "claimed", "violated"), r["error"]
        assert r["stable"] and np.isfinite(r["J"])
        # no protocol beats the lower bound; certified bounds hold
        assert r["lower_bound"] <= r["J"] * (1 + 1e-9)
        assert r["J_over_lower_bound"] == pytest.approx(r["J"] / r["lower_bound"])
        if r["status"] == "certified":
            assert r["gamma"] >= r["J"]
        assert r["h2_norm"] == pytest.approx(math.sqrt(r["J"]))
    assert {r["family"] for r in rows} <= set(GRAPH_FAMILIES)
    lmi = [r for r in rows if r["method"] == "lmi"]
    assert all("optimal" in r["solver_status"] for r in lmi)


def test_dask_local_cluster_equals_local(local_run, tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "dask.parquet"
    pytest.importorskip("pyarrow")
    run = run_sweep(_spec(5), out, executor="dask", workers=2, progress=False)
    _same(run.rows, local_run.rows)
    _same(read_rows(out), read_rows(local_run.path))


def test_resume_keeps_finished_rows(tmp_path, local_run):
    out = tmp_path / "r.csv"
    first = run_sweep(_spec(5), out, workers=1, progress=False, limit=2)
    assert first.computed == 2 * len(METHODS) and first.reused == 0
    assert not (tmp_path / "r.csv.journal").exists()
    second = run_sweep(_spec(5), out, workers=2, progress=False)
    assert second.reused == 2 * len(METHODS)
    assert second.computed == 3 * len(METHODS)
    # finished rows are kept bit for bit, timings included (not recomputed)
    assert _bits(second.rows[:8]) == _bits(first.rows)
    _same(second.rows, local_run.rows)
    third = run_sweep(_spec(5), out, progress=False)
    assert third.computed == 0 and _bits(third.rows) == _bits(second.rows)
    # extending the sweep computes only the new instances
    fourth = run_sweep(_spec(6), out, workers=1, progress=False)
    assert fourth.computed == len(METHODS) and fourth.reused == 5 * len(METHODS)
    assert fourth.outside == 0
    # a smaller spec keeps every finished row and says how many are not its own
    fifth = run_sweep(_spec(3), out, workers=1, progress=False)
    assert fifth.computed == 0 and len(fifth.rows) == 6 * len(METHODS)
    assert fifth.outside == 3 * len(METHODS)


def test_resume_reads_a_journal_cut_by_a_crash(tmp_path, local_run):
    out = tmp_path / "crash.csv"
    journal = tmp_path / "crash.csv.journal"
    lines = [json.dumps(r) for r in local_run.rows[:7]]
    journal.write_text("\n".join(lines[:6]) + "\n" + lines[6][:40])  # cut mid-line
    run = run_sweep(_spec(5), out, workers=2, progress=False)
    assert run.reused == 6 and run.computed == 14
    assert _bits(run.rows[:6]) == _bits(local_run.rows[:6])
    assert not journal.exists()


def test_rows_record_their_environment_and_resume_says_when_it_differs(
        tmp_path, local_run, capsys):
    """Every row records the numerical environment it was computed in (the
    packages and the BLAS core type: issue "The same numbers on every
    machine"); resuming rows of another environment says so in one line on
    stderr, keeps them as they are and goes on."""
    from h2lmi._environment import environment_key

    here = environment_key()
    assert {r["environment"] for r in local_run.rows} == {here}
    assert "numpy" in here and ("BLAS unknown" in here or "openblas" in here.lower()
                                or "mkl" in here.lower())
    out = tmp_path / "env.csv"
    elsewhere = [dict(r, environment="numpy 0.0, BLAS unknown")
                 for r in local_run.rows[:4]]
    (tmp_path / "env.csv.journal").write_text(
        "\n".join(json.dumps(r) for r in elsewhere) + "\n")
    capsys.readouterr()
    run = run_sweep(_spec(5), out, workers=1, progress=False, limit=1)
    err = capsys.readouterr().err.strip().splitlines()
    notes = [line for line in err if "another numerical environment" in line]
    assert len(notes) == 1 and "numpy 0.0" in notes[0] and here in notes[0]
    assert run.reused == 4 and run.computed == len(METHODS)
    kept = [r for r in run.rows if r["instance"] == 0]
    assert {r["environment"] for r in kept} == {"numpy 0.0, BLAS unknown"}
    assert {r["environment"] for r in run.rows if r["instance"] == 1} == {here}


def test_refuses_a_table_of_another_spec(tmp_path, local_run):
    out = tmp_path / "x.csv"
    write_rows(out, local_run.rows)
    with pytest.raises(ParameterError, match="another spec"):
        run_sweep(_spec(5, seed=99), out, progress=False)


def test_failing_instances_and_methods_are_rows(tmp_path):
    # m = 3 > p = 2: the generator cannot draw these followers
    spec = _spec(2, methods=["riccati", "qin2018"], kind="heterogeneous", m=3)
    run = run_sweep(spec, tmp_path / "e.csv", workers=1, progress=False)
    assert len(run.rows) == 4 and len(run.errors) == 4
    assert all(r["error"].startswith("ParameterError: need m <= p")
               for r in run.rows)
    # a method option that cannot work: c_p far above 2 / l_M^3
    spec = _spec(2, methods=["riccati", "li2017"])
    spec["options"] = {"riccati": {"c_p": 1e6}}
    run = run_sweep(spec, tmp_path / "f.csv", workers=1, progress=False)
    by = {m: [r for r in run.rows if r["method"] == m] for m in ("riccati", "li2017")}
    assert all(r["status"] == "error" and "c_p" in r["error"] for r in by["riccati"])
    assert all(r["status"] == "certified" for r in by["li2017"])
    # error rows are finished rows: kept on resume
    again = run_sweep(spec, tmp_path / "f.csv", workers=1, progress=False)
    assert again.computed == 0


def test_retry_errors_recomputes_only_error_rows(tmp_path, local_run):
    rows = [dict(r) for r in local_run.rows]
    rows[5].update(status="error", error="SolverError: pretend", J=math.nan)
    write_rows(tmp_path / "g.csv", rows)
    kept = run_sweep(_spec(5), tmp_path / "g.csv", progress=False)
    assert kept.computed == 0 and kept.rows[5]["status"] == "error"
    run = run_sweep(_spec(5), tmp_path / "g.csv", progress=False,
                    retry_errors=True, workers=1)
    assert run.computed == 1 and run.reused == len(rows) - 1
    _same(run.rows, local_run.rows)


def test_bad_sweep_arguments(tmp_path):
    with pytest.raises(ParameterError, match="executor"):
        run_sweep(_spec(1), tmp_path / "a.csv", executor="mpi")
    with pytest.raises(ParameterError, match=".csv or .parquet"):
        run_sweep(_spec(1), tmp_path / "a.xlsx")
    with pytest.raises(ParameterError, match="workers"):
        run_sweep(_spec(1), tmp_path / "a.csv", workers=0)
    with pytest.raises(ParameterError, match="scheduler"):
        run_sweep(_spec(1), tmp_path / "a.csv", scheduler="tcp://x:1")
    (tmp_path / "junk.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ProblemFileError, match="not an h2lmi sweep table"):
        run_sweep(_spec(1), tmp_path / "junk.csv")


# ------------------------------------------------------------------- report
def _row(method, status, J, gamma, lb=1.0, error=""):
    from h2lmi.batch.results import normalise
    return normalise({"instance": 0, "method": method, "status": status, "J": J,
                      "gamma": gamma, "lower_bound": lb, "stable": status != "error",
                      "J_over_lower_bound": J / lb, "gamma_over_J": gamma / J,
                      "seconds": 0.5, "error": error})


def test_summary_numbers():
    rows = [_row("a", "claimed", 2.0, 3.0), _row("a", "violated", 4.0, 3.0),
            _row("a", "claimed", 3.0, 3.5), _row("a", "violated", 5.0, 1.0),
            _row("b", "certified", 2.0, 20.0), _row("b", "certified", 4.0, 8.0),
            _row("b", "error", math.nan, math.nan, error="SolverError: x")]
    a, b = summarise(rows)
    assert (a.rows, a.claimed, a.violated, a.violated_share) == (4, 2, 2, 0.5)
    assert a.median_J_over_lower_bound == 3.5
    assert math.isnan(a.median_certified_gamma_over_J)
    assert (b.rows, b.errors, b.certified) == (3, 1, 2)
    assert b.median_certified_gamma_over_J == 6.0  # median of 10 and 2
    text = summary_table(rows)
    assert "SolverError" in text and "50.0" in text


def test_cli_generate_sweep_report(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nseed = 3\ninstances = 2\nmethods = ["riccati", '
                    '"certified"]\n[instance]\nfamily = ["ring", "star"]\n'
                    'followers = {min = 3, max = 5}\n')
    out = tmp_path / "res.csv"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert "4 rows (4 computed now, 0 kept" in text and "certified" in text
    assert main(["report", str(out), "--figures", str(tmp_path / "fig")]) == 0
    assert "2 instances, 4 rows" in capsys.readouterr().out
    for stem in ("distributions", "violations"):
        assert (tmp_path / "fig" / f"{stem}.png").stat().st_size > 5000
    assert main(["report", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [d["method"] for d in doc] == ["riccati", "certified"]
    assert main(["generate", str(spec), "--out", str(tmp_path / "g"),
                 "--count", "3"]) == 0
    files = sorted((tmp_path / "g").glob("*.json"))
    assert len(files) == 3
    assert main(["check", str(files[0])]) == 0
    capsys.readouterr()


@pytest.mark.parametrize("argv, match", [
    (["sweep", "missing.toml", "--out", "r.csv"], "cannot read"),
    (["report", "missing.csv"], "cannot read"),
    (["report", "r.txt"], ".csv or .parquet"),
    (["generate", "--out", "g", "--family", "cube"], "unknown graph family"),
    (["sweep", "SPEC", "--out", "r.csv", "--executor", "dask",
      "--scheduler", "tcp://127.0.0.1:9"], "cannot reach the Dask scheduler"),
])
def test_cli_errors_are_one_line(argv, match, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "SPEC").write_text("")
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\ninstances = 1\nmethods = ["riccati"]\n')
    argv = [str(spec) if a == "SPEC" else a for a in argv]
    rc = main(argv)
    _, err = capsys.readouterr()
    assert rc == 2 and err.count("\n") == 1 and match in err


def test_documented_specs_validate():
    """The sweeps page's spec, the module docstring's and the checked-in specs."""
    import textwrap
    import tomllib
    from pathlib import Path

    import h2lmi.batch.spec
    from h2lmi.batch.spec import load_spec

    root = Path(__file__).resolve().parents[1]
    readme = (root / "docs" / "guide" / "sweeps.md").read_text()
    block = readme.split("```toml\n", 1)[1].split("```", 1)[0]
    assert "descent" in spec_from_dict(tomllib.loads(block)).methods
    doc = h2lmi.batch.spec.__doc__.split("::\n\n", 1)[1].split("A scalar is", 1)[0]
    assert spec_from_dict(tomllib.loads(textwrap.dedent(doc))).instances == 200
    for path in sorted((root / "benchmarks" / "specs").glob("*.toml")):
        assert load_spec(path).instances >= 50


def test_cli_generate_from_options(tmp_path, capsys):
    from h2lmi.model.io import load_problem

    out = tmp_path / "het"
    assert main(["generate", "--kind", "heterogeneous", "--followers", "3",
                 "--family", "star", "--count", "2", "--seed", "4", "--out",
                 str(out)]) == 0
    files = sorted(out.glob("*.json"))
    assert len(files) == 2
    p = load_problem(files[1])
    assert p.kind == "heterogeneous" and p.n_followers == 3
    # the same options give the same files
    assert main(["generate", "--kind", "heterogeneous", "--followers", "3",
                 "--family", "star", "--count", "2", "--seed", "4", "--out",
                 str(tmp_path / "again")]) == 0
    assert files[1].read_text() == (tmp_path / "again" / files[1].name).read_text()
    capsys.readouterr()


def test_descent_starts_from_the_designs_of_its_instance(tmp_path):
    """In a sweep, descent starts from the designs the instance already has
    (as compare does): its J is that of design(..., initial=those gains),
    and its record names exactly those starts (plus the Riccati scalings)."""
    from h2lmi import design
    spec = spec_from_dict(_spec(instances=1, methods=["riccati", "descent"]))
    run_sweep(spec, tmp_path / "out.csv", workers=1, progress=False)
    row = next(x for x in read_rows(tmp_path / "out.csv") if x["method"] == "descent")
    problem = spec.instance_at(0).problem
    r = design(problem, "riccati")
    d = design(problem, "descent", initial=[("riccati", r.F, r.G)])
    assert row["J"] == pytest.approx(d.J, rel=1e-12)
    names = {s["start"] for s in d.design.data["starts"]}
    assert "riccati" in names and not names & {"lmi", "lmi-free", "certified"}


def test_directed_families_in_a_sweep(tmp_path):
    """Directed generator families: riccati and descent give certified rows
    without a lower bound; an undirected-only method is an error row naming
    the reason, not a crash."""
    spec = spec_from_dict({
        "sweep": {"name": "directed", "seed": 7, "instances": 3,
                  "kind": "homogeneous", "methods": ["riccati", "lmi", "descent"]},
        "instance": {"n": 2, "followers": {"min": 3, "max": 4}, "leaders": 1,
                     "family": ["directed-tree", "directed-ring"]}})
    run = run_sweep(spec, tmp_path / "d.csv", workers=1, progress=False)
    assert len(run.rows) == 9
    for r in run.rows:
        assert r["family"].startswith("directed-")
        if r["method"] == "lmi":
            assert "needs an undirected follower graph" in r["error"]
            continue
        assert r["status"] == "certified" and r["J"] <= r["gamma"], r["error"]
        assert r["lower_bound"] is None or math.isnan(r["lower_bound"])
    with pytest.raises(ParameterError, match="unknown graph family"):
        spec_from_dict({"sweep": {"name": "x", "seed": 1, "instances": 1,
                                  "kind": "homogeneous", "methods": ["riccati"]},
                        "instance": {"family": "directed-grid"}})


def test_progress_lines_for_logs_at_most_every_interval():
    """Without a terminal a sweep writes progress lines, not a bar: at most
    one per interval, with the instances done, the time spent and the time
    left at the rate so far (a fake clock: 2 of 10 done at 31 s leave 8 x
    15.5 s = 2:04), and none for the last instance."""
    import io

    from h2lmi.batch.sweep import _clock, _ProgressLines
    assert (_clock(59.6), _clock(3725)) == ("1:00", "1:02:05")
    times = iter([0.0, 10.0, 31.0, 40.0, 70.0, 80.0, 0.0, 3700.0])
    buf = io.StringIO()
    bar = _ProgressLines(10, "t", buf, every=30.0, clock=lambda: next(times))
    with bar:
        for _ in range(5):
            bar.update(1)
    assert buf.getvalue().splitlines() == [
        "t: 2 / 10 instances in 0:31, about 2:04 left",
        "t: 4 / 10 instances in 1:10, about 1:45 left"]
    last = _ProgressLines(6, "t", buf, every=30.0, clock=lambda: next(times))
    last.update(6)                     # at 3700 s, but all done: no line
    assert len(buf.getvalue().splitlines()) == 2


def test_sweep_without_a_terminal_reports_progress_lines(tmp_path, monkeypatch,
                                                         capsys):
    from h2lmi.batch import sweep as sweep_module
    monkeypatch.setattr(sweep_module, "PROGRESS_SECONDS", 0.0)
    run_sweep(_spec(3, ["riccati"]), tmp_path / "p.csv", workers=1)
    err = capsys.readouterr().err.splitlines()
    assert [line.split(" instances")[0] for line in err] == ["t: 1 / 3", "t: 2 / 3"]
    run_sweep(_spec(3, ["riccati"]), tmp_path / "q.csv", workers=1, progress=False)
    assert capsys.readouterr().err == ""
