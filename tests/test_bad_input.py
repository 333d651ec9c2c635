"""Misuse of the API and the command line gets h2lmi's own errors (and, in
the CLI, one line on stderr with exit code 2): the items of the fault and
fuzz review, one regression test each."""

import json
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import h2lmi
from h2lmi import compare, design, h2_cost
from h2lmi.batch.results import normalise, read_rows, write_rows
from h2lmi.cli import main
from h2lmi.errors import InputError, NonFiniteError, ParameterError, ShapeError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PAPER = os.path.join(ROOT, "h2lmi", "data", "paper_homogeneous.json")


@pytest.fixture(scope="module")
def ric(hom):
    return design(hom, "riccati")


# ------------------------------------------------------------------ API
def _api_cases(hom, ric):
    F, G = ric.F, ric.G
    return [
        ("design(dict)", lambda: design({}, "riccati"), ParameterError),
        ("solver=5", lambda: design(hom, "lmi", solver=5), ParameterError),
        ("solver NOSUCH", lambda: design(hom, "lmi", solver="NOSUCH"),
         ParameterError),
        ("maxiter x", lambda: design(hom, "descent", maxiter="x"), ParameterError),
        ("gain_cap -1", lambda: design(hom, "certified", gain_cap=-1.0),
         ParameterError),
        ("h2_cost method", lambda: h2_cost(hom, F, G, method="nosuch"),
         ParameterError),
        ("h2_cost protocol", lambda: h2_cost(hom, F, G, protocol="x"),
         ParameterError),
        ("h2_cost full shapes", lambda: h2_cost(hom, F[:, :2], G, method="full"),
         ShapeError),
        ("a_posteriori shapes",
         lambda: h2lmi.a_posteriori_certificate(hom, F[:, :2], G), ShapeError),
        ("a_priori shapes", lambda: h2lmi.a_priori_certificate(hom, F, G[:2]),
         ShapeError),
        ("a_priori degree", lambda: h2lmi.a_priori_certificate(hom, F, G, degree=-1),
         ParameterError),
        ("complex gain", lambda: h2_cost(hom, F + 1j, G), ShapeError),
        ("NaN gain", lambda: h2_cost(hom, F * np.nan, G), NonFiniteError),
        ("load_problem(123)", lambda: h2lmi.load_problem(123), ParameterError),
        ("lower_bound(None)", lambda: h2lmi.lower_bound(None), ParameterError),
        ("simulate seed -1",
         lambda: __import__("h2lmi.studies.simulate", fromlist=["simulate"]).simulate(
             hom, F, G, seed=-1), ParameterError),
        ("generate seed 1.5",
         lambda: h2lmi.generate.random_graph(1.5, followers=3), ParameterError),
        ("compare methods []", lambda: compare(hom, methods=[]), ParameterError),
        ("compare duplicate",
         lambda: compare(hom, methods=["riccati", "riccati"]), ParameterError),
        ("compare empty name", lambda: compare(hom, methods=[""]), ParameterError),
    ]


def test_api_misuse_raises_h2lmi_errors(hom, ric):
    for name, call, exc in _api_cases(hom, ric):
        with pytest.raises(exc):
            call()
        try:
            call()
        except InputError as e:
            assert str(e), name


def test_h2lmi_generate_is_the_documented_module():
    p = h2lmi.generate.random_homogeneous(0, n=2, followers=3)
    assert p.kind == "homogeneous"


def test_from_blocks_of_an_existing_graphs_read_only_arrays(hom):
    g = h2lmi.Graph.from_blocks(hom.graph.L1, hom.graph.L2)
    assert np.allclose(g.L1.toarray(), hom.graph.L1.toarray())


def test_true_and_huge_integers_in_a_matrix(tmp_path):
    d = json.load(open(PAPER))
    d["agent"]["A"][0][0] = True
    with pytest.raises(ShapeError, match="true/false"):
        h2lmi.problem_from_dict(d)
    d["agent"]["A"][0][0] = 10**400
    with pytest.raises(NonFiniteError, match="floating-point range"):
        h2lmi.problem_from_dict(d)


def test_one_failing_method_is_an_error_row(hom, monkeypatch):
    """Any exception inside one method (here numpy's LinAlgError from an
    eigensolver) becomes that method's row; the others are computed."""
    import h2lmi.studies.compare as cmp
    real = cmp.design

    def flaky(problem, name, **k):
        if name == "lmi":
            raise np.linalg.LinAlgError("Eigenvalues did not converge")
        return real(problem, name, **k)
    monkeypatch.setattr(cmp, "design", flaky)
    c = compare(hom, methods=["riccati", "lmi"], certificates=False)
    rows = {r.method: r for r in c.rows}
    assert rows["riccati"].result is not None
    assert rows["lmi"].result is None and "LinAlgError" in rows["lmi"].error


# ------------------------------------------------------------ files
def _one_line_exit(capsys, argv, code=2):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == code, (argv, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


def test_deeply_nested_files_are_refused(tmp_path, capsys):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000 + "]" * 100000)
    assert "nested deeper" in _one_line_exit(capsys, ["check", str(deep)])
    toml = tmp_path / "deep.toml"
    toml.write_text("a = " + "[" * 50000 + "]" * 50000 + "\n")
    assert "nested deeper" in _one_line_exit(capsys, ["check", str(toml)])
    spec = tmp_path / "s.toml"
    spec.write_text("a = " + "[" * 50000 + "]" * 50000 + "\n")
    _one_line_exit(capsys, ["sweep", str(spec), "--out", str(tmp_path / "o.csv")])


def test_devices_and_huge_files_are_refused(tmp_path, capsys):
    link = tmp_path / "rand.json"
    link.symlink_to("/dev/urandom")
    assert "not a regular file" in _one_line_exit(capsys, ["check", str(link)])
    from h2lmi.errors import ProblemFileError
    from h2lmi.model.documents import read_capped
    big = tmp_path / "big.json"
    big.write_bytes(b" " * 2048)
    with pytest.raises(ProblemFileError, match="larger than"):
        read_capped(big, limit=1024)


@pytest.mark.parametrize("argv, text", [
    (["simulate", "--method", "riccati", "--seed", "-1"], "seed"),
    (["paper", "--figures", "FIGDIR", "--samples", "-3"], "samples"),
    (["tune", "--method", "lmi", "--solver", "NOSUCH"], "not installed"),
    (["compare", "--methods", "riccati,riccati"], "twice"),
    (["compare", "--methods", ""], "non-empty"),
    (["compare", "--methods", ","], "non-empty"),
    (["generate", "--out", "GEN", "--n", "0"], "n"),
    (["generate", "--out", "GEN", "--followers", "0"], "followers"),
    (["generate", "--out", "GEN", "--leaders", "0"], "leaders"),
    (["generate", "--out", "GEN", "--n", "100000"], "n"),
    (["generate", "--out", "GEN", "--followers", str(10**12)], "followers"),
])
def test_cli_bad_values_exit_2(argv, text, tmp_path, capsys):
    argv = [a.replace("FIGDIR", str(tmp_path / "f")).replace("GEN", str(tmp_path / "g"))
            for a in argv]
    assert text in _one_line_exit(capsys, argv)
    assert not (tmp_path / "f").exists() and not (tmp_path / "g").exists()


@pytest.mark.parametrize("body, text", [
    ("[instance]\nn = 0\n", "n"),
    ("[instance]\nscale = -1.0\n", "scale"),
    ("[instance]\nscale = nan\n", "scale"),
    ("[instance]\nfollowers = 1000000000000\n", "followers"),
    ("[instance]\nn = {min = 0, max = 3}\n", "n"),
    ('[options.descent]\nmaxiter = "x"\n', "maxiter"),
    # negative counts, seeds and tolerances: refused once, not per instance
    ("[options.descent]\nmaxiter = -5\n", "maxiter"),
    ("[options.descent]\nrandom_starts = -4\n", "random_starts"),
    ("[options.descent]\nlb_rtol = -1e-3\n", "lb_rtol"),
    ("[options.riccati]\ndelta = -0.1\n", "delta"),
])
def test_bad_spec_values_are_refused_up_front(body, text, tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\ninstances = 3\nmethods = ["riccati", "descent"]\n'
                    + body)
    out = tmp_path / "o.csv"
    assert text in _one_line_exit(capsys, ["sweep", str(spec), "--out", str(out)])
    assert not out.exists()


def test_heterogeneous_leader_dim_zero(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\ninstances = 3\nkind = "heterogeneous"\n'
                    'methods = ["riccati"]\n[instance]\nleader_dim = 0\n')
    assert "leader_dim" in _one_line_exit(
        capsys, ["sweep", str(spec), "--out", str(tmp_path / "o.csv")])


def test_huge_spec_with_limit_builds_only_what_it_runs(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\ninstances = 10000000\nmethods = ["riccati"]\n'
                    '[instance]\nfollowers = 3\nn = 2\n')
    out = tmp_path / "o.csv"
    assert main(["sweep", str(spec), "--out", str(out), "--limit", "1",
                 "--workers", "1", "-q"]) == 0
    assert len(read_rows(out)) == 1
    spec.write_text('[sweep]\ninstances = 1000000000000000\nmethods = ["riccati"]\n')
    assert "instances" in _one_line_exit(capsys, ["sweep", str(spec), "--out",
                                                  str(tmp_path / "p.csv")])
    assert "limit" in _one_line_exit(capsys, ["sweep", str(spec), "--out",
                                              str(out), "--limit", "-1"])


# ------------------------------------------------------------ tables
def _row(**k):
    base = {"spec": "abc", "instance": 0, "method": "riccati", "status": "claimed",
            "gamma": 1.0, "J": 0.5}
    return {**base, **k}


def test_unknown_status_is_refused(tmp_path):
    with pytest.raises(ValueError, match="status"):
        normalise(_row(status="bogus"))
    out = tmp_path / "t.csv"
    write_rows(out, [_row()])
    text = out.read_text().replace("claimed", "bogus")
    out.write_text(text)
    with pytest.raises(h2lmi.errors.ProblemFileError, match="malformed"):
        read_rows(out)


def test_a_csv_cut_mid_row_is_not_a_complete_table(tmp_path):
    out = tmp_path / "t.csv"
    write_rows(out, [_row(instance=0), _row(instance=1)])
    text = out.read_text()
    out.write_text(text[: text.rindex("\n", 0, len(text) - 1) + 30])
    with pytest.raises(h2lmi.errors.ProblemFileError, match="cut"):
        read_rows(out)
    rows = read_rows(out, incomplete="drop")
    assert [r["instance"] for r in rows] == [0]


def test_binary_or_non_object_journal_lines_are_skipped(tmp_path):
    from h2lmi.batch.spec import spec_from_dict
    from h2lmi.batch.sweep import run_sweep
    spec = spec_from_dict({"sweep": {"instances": 2, "methods": ["riccati"]},
                           "instance": {"followers": 3, "n": 2}})
    out = tmp_path / "r.csv"
    journal = tmp_path / "r.csv.journal"
    journal.write_bytes(b"\xff\xfe\x00garbage\n[1, 2, 3]\n\"text\"\n42\n")
    run = run_sweep(spec, out, workers=1, progress=False)
    assert run.computed == 2 and run.reused == 0
    assert not journal.exists()


def test_rows_of_another_h2lmi_version_are_not_mixed(tmp_path, monkeypatch):
    from h2lmi.batch.spec import spec_from_dict
    from h2lmi.batch.sweep import run_sweep
    spec = spec_from_dict({"sweep": {"instances": 2, "methods": ["riccati"]},
                           "instance": {"followers": 3, "n": 2}})
    out = tmp_path / "r.csv"
    run_sweep(spec, out, workers=1, progress=False, limit=1)
    assert read_rows(out)[0]["h2lmi_version"] == h2lmi.__version__
    import h2lmi.batch.sweep as sw
    monkeypatch.setattr(sw, "__version__", "99.0")
    with pytest.raises(ParameterError, match="h2lmi 0"):
        run_sweep(spec, out, workers=1, progress=False)


# ------------------------------------------------------------ fuzz
def _mutations():
    leaf = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                     st.floats(allow_nan=True, allow_infinity=True),
                     st.text(max_size=5), st.just([]), st.just([[1.0, 2.0]]))
    return st.tuples(st.sampled_from(["agent.A", "agent.B", "agent.E", "agent.C1",
                                      "agent.D1", "agent.C2", "agent.D2",
                                      "graph.followers", "graph.leaders",
                                      "graph.edges", "kind", "agent", "graph"]),
                     leaf)


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(mut=_mutations(), cmd=st.sampled_from(["check", "tune"]))
def test_fuzzed_problem_files_exit_0_2_or_3_in_one_line(mut, cmd, tmp_path, capsys):
    d = json.load(open(PAPER))
    key, value = mut
    where = d
    parts = key.split(".")
    for p in parts[:-1]:
        where = where[p]
    where[parts[-1]] = value
    f = tmp_path / "p.json"
    f.write_text(json.dumps(d, allow_nan=True))
    rc = main([cmd, str(f)] if cmd == "check" else ["tune", str(f), "--method",
                                                    "riccati", "--json"])
    err = capsys.readouterr().err
    assert rc in (0, 2, 3), err
    assert "Traceback" not in err
    assert rc == 0 or len(err.strip().splitlines()) == 1, err


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(["n", "m", "r", "followers", "leaders", "scale",
                            "extra_edges", "family", "general_weights"]),
       value=st.one_of(st.integers(-5, 10**7), st.floats(allow_nan=True),
                       st.text(max_size=4), st.booleans()))
def test_fuzzed_specs_exit_0_or_2_in_one_line(key, value, tmp_path, capsys):
    import tomllib

    v = (repr(value).lower() if isinstance(value, bool) else json.dumps(value)
         if isinstance(value, str) else ("nan" if isinstance(value, float)
                                         and math.isnan(value) else repr(value)))
    v = {"inf": "inf", "-inf": "-inf"}.get(v, v)
    text = (f'[sweep]\ninstances = 1\nmethods = ["riccati"]\n[instance]\n'
            f'{key} = {v}\n')
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return
    spec = tmp_path / "s.toml"
    spec.write_text(text)
    small = key in ("followers", "n", "m", "r", "leaders") and isinstance(
        value, int) and not isinstance(value, bool) and value > 40
    if small:          # valid but expensive: the refusal path is what we test
        return
    rc = main(["sweep", str(spec), "--out", str(tmp_path / "o.csv"), "-q",
               "--workers", "1"])
    err = capsys.readouterr().err
    assert rc in (0, 2), err
    assert "Traceback" not in err
    assert rc == 0 or len(err.strip().splitlines()) == 1, err


def test_overflowing_gramians_are_a_certificate_error(hom, ric, monkeypatch):
    """The inflation of the a-posteriori certificate must not feed NaN to an
    eigensolver (LinAlgError): non-finite Gramians are CertificateError."""
    import h2lmi.evaluate.posteriori as post
    from h2lmi.errors import CertificateError

    real = post.solve_lyapunov_batched
    monkeypatch.setattr(post, "solve_lyapunov_batched",
                        lambda *a, **k: real(*a, **k) * np.inf)
    with pytest.raises(CertificateError, match="not finite"):
        h2lmi.a_posteriori_certificate(hom, ric.F, ric.G)


def test_a_graph_of_10_to_the_12_followers_is_refused_without_allocating():
    with pytest.raises(h2lmi.errors.GraphError, match="more than"):
        h2lmi.Graph.from_edges([[1, 2]], 10**12, 1)
    with pytest.raises(h2lmi.errors.GraphError, match="at least"):
        h2lmi.Graph.from_edges([[1, 2]], 2 * 10**6, 1)


# ------------------------------------------- the "Exact means exact" review
def test_simulate_refuses_unstable_gains_in_one_line(hom, ric, tmp_path, capsys):
    """F replaced by -10 F: before, seven RuntimeWarnings, a LAPACK line and
    "internal error: LinAlgError", exit 1; now exit 3, one line."""
    from h2lmi.methods.result import SavedGains  # noqa: F401  (the file format)
    gains = tmp_path / "g.json"
    doc = json.loads(json.dumps(ric.to_dict(), default=str))
    doc["F"] = (-10 * np.asarray(ric.F)).tolist()
    gains.write_text(json.dumps(doc))
    err = _one_line_exit(capsys, ["simulate", "paper-homogeneous", "--gains",
                                  str(gains), "--no-noise"], code=3)
    assert "do not stabilize" in err


def test_simulate_api_validates_gains(hom, ric):
    from h2lmi.errors import NumericalError
    from h2lmi.studies.simulate import simulate
    with pytest.raises(ShapeError, match="F must have 1 rows"):
        simulate(hom, np.ones((2, 2)), ric.G, t_final=1)
    with pytest.raises(NumericalError, match="do not stabilize"):
        simulate(hom, -10 * ric.F, ric.G, t_final=1)


def test_directed_problem_round_trips_through_mat(tmp_path, capsys):
    """Before: "graph: 'directed' must be true or false, got array([[1.]])"."""
    p = h2lmi.builtin_problem("paper-directed")
    path = tmp_path / "d.mat"
    h2lmi.save_problem(p, path)
    q = h2lmi.load_problem(path)
    assert q.graph.directed is True
    assert np.array_equal(q.graph.L1_dense(), p.graph.L1_dense())
    assert main(["check", str(path)]) == 0
    capsys.readouterr()


def test_mat_logicals_are_booleans_not_numbers(tmp_path, capsys):
    """A MATLAB logical is true / false: accepted where the schema wants a
    boolean (graph.directed), refused where it wants numbers (a logical
    matrix for agent.B, a logical count); so is text for a count."""
    import scipy.io
    base = h2lmi.builtin_problem("paper-homogeneous").to_dict()
    from h2lmi._matlab import to_matlab
    tree = to_matlab(base)
    for field, value, text in ((("agent", "B"), np.array([[True], [False], [True]]),
                                "boolean"),
                               (("graph", "followers"), True, "integer"),
                               (("graph", "followers"), "6", "integer")):
        t = {k: (dict(v) if isinstance(v, dict) else v) for k, v in tree.items()}
        t[field[0]][field[1]] = value
        path = tmp_path / "p.mat"
        scipy.io.savemat(path, t)
        assert text in _one_line_exit(capsys, ["check", str(path)])


def test_complex_mat_data_names_file_and_variable(tmp_path, capsys):
    import scipy.io

    from h2lmi._matlab import to_matlab
    tree = to_matlab(h2lmi.builtin_problem("paper-homogeneous").to_dict())
    tree["agent"]["A"] = tree["agent"]["A"] + 1j
    path = tmp_path / "c.mat"
    scipy.io.savemat(path, tree)
    err = _one_line_exit(capsys, ["check", str(path)])
    assert "c.mat" in err and "agent.A" in err and "complex" in err


def test_directed_family_with_heterogeneous_kind_is_refused(tmp_path, capsys):
    """Before: a sweep ran with an error row per instance; generate exited 3
    with two lines."""
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\ninstances = 2\nkind = "heterogeneous"\n'
                    'methods = ["riccati"]\n[instance]\nfamily = "directed-tree"\n')
    out = tmp_path / "o.csv"
    assert "directed" in _one_line_exit(capsys, ["sweep", str(spec), "--out",
                                                 str(out)])
    assert not out.exists()
    assert "directed" in _one_line_exit(capsys, [
        "generate", "--kind", "heterogeneous", "--family", "directed-tree",
        "--out", str(tmp_path / "g")])


def test_compare_failed_and_unknown_rows_are_h2lmi_errors(hom, monkeypatch):
    """Before: compare(...)[method] was None for a failed method (then an
    AttributeError on .closed_loop()) and a raw KeyError for an unknown
    one."""
    import h2lmi.studies.compare as cmp
    from h2lmi.errors import MethodFailedError, NumericalError

    real = cmp.design

    def failing(problem, method, **kw):
        if method == "lmi":
            raise NumericalError("the solver gave up")
        return real(problem, method, **kw)
    monkeypatch.setattr(cmp, "design", failing)
    c = compare(hom, methods=["riccati", "lmi"], certificates=False)
    assert c["riccati"].J > 0
    with pytest.raises(MethodFailedError, match="lmi failed.*the solver gave up"):
        c["lmi"]
    with pytest.raises(ParameterError, match="no row for method 'nosuch'"):
        c["nosuch"]


def test_gain_files_with_true_false_entries_are_refused(hom, ric, tmp_path, capsys):
    doc = json.loads(json.dumps(ric.to_dict(), default=str))
    doc["F"] = [[True, False, 1.0]]
    path = tmp_path / "g.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="true/false"):
        h2lmi.load_gains(path, hom)
    assert "true/false" in _one_line_exit(capsys, ["certify", "--gains", str(path)])


@pytest.mark.parametrize("weight", ["2.5", True])
def test_networkx_weights_must_be_numbers(weight):
    nx = pytest.importorskip("networkx")
    G = nx.Graph()
    G.add_edge("a", "leader", weight=weight)
    G.add_edge("a", "b")
    G.add_edge("b", "leader")
    with pytest.raises(InputError, match="not a number"):
        h2lmi.Graph.from_networkx(G, leaders=["leader"])


@pytest.mark.parametrize("target, text", [("/nonexistent/x.mat", "No such file"),
                                          ("DIR", "Is a directory")])
def test_unwritable_output_names_the_reason(target, text, tmp_path, capsys):
    """Before: "Reader needs file name or open file-like object"."""
    if target == "DIR":
        target = tmp_path / "x.mat"
        target.mkdir()
    err = _one_line_exit(capsys, ["tune", "paper-homogeneous", "-o", str(target)])
    assert text in err


def test_missing_table_names_the_reason(tmp_path, capsys):
    """Before: "cannot read nosuch.parquet: None"."""
    pytest.importorskip("pyarrow")
    err = _one_line_exit(capsys, ["report", str(tmp_path / "nosuch.parquet")])
    assert "No such file or directory" in err
