"""The command line: outputs, JSON documents, and one-line errors with the
right exit code for every class of bad input."""

import json
import subprocess
import sys
from importlib import resources

import numpy as np
import pytest

from h2lmi.cli import main

from .reference_values import REFS, approx
from .strategies import fake_clarabel

DATA = resources.files("h2lmi.data")


def run(argv, capsys):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_paper_table(capsys):
    rc, out, err = run(["paper"], capsys)
    assert rc == 0 and err == ""
    for printed in ("0.6856", "5.8245", "288.2621", "3.2966", "6.2937",
                    "0.5630", "0.3917", "0.3350", "[-1.0005 -1.7329 -0.7326]"):
        assert printed in out
    assert "All printed numbers reproduced." in out
    assert " NO" not in out


def test_paper_json(capsys):
    rc, out, _ = run(["paper", "--json"], capsys)
    assert rc == 0
    doc = json.loads(out)
    ho, he = doc["homogeneous"], doc["heterogeneous"]
    assert set(ho) >= {"lambda_min", "lambda_max", "c_p", "F", "G", "gamma", "J",
                       "h2_norm"}
    assert set(he) >= {"lambda_max", "F", "G", "S", "gamma", "J", "h2_norm"}
    assert ho["gamma"] == approx(REFS["hom.riccati.gamma"])
    assert ho["h2_norm"] == approx(REFS["hom.riccati.h2_norm"])
    assert np.shape(ho["F"]) == (1, 3) and np.shape(ho["G"]) == (3, 1)
    assert len(he["F"]) == 6 and np.shape(he["F"][0]) == (1, 3)
    assert he["h2_norm"] == approx(REFS["het.riccati.h2_norm"]) and len(he["S"]) == 6
    assert all(row["agrees"] for row in doc["comparison"])


@pytest.mark.parametrize("source", [None, "paper-homogeneous",
                                    "paper-heterogeneous",
                                    str(DATA / "paper_homogeneous.toml")])
def test_tune_json(source, capsys, tmp_path):
    out_file = tmp_path / "gains.json"
    argv = ["tune"] + ([source] if source else []) + ["--json", "-o", str(out_file)]
    rc, out, err = run(argv, capsys)
    assert rc == 0 and err == ""
    doc = json.loads(out)
    assert set(doc) >= {"kind", "method", "gamma", "J", "h2_norm", "stable", "F",
                        "G", "seconds"}
    assert doc["method"] == "riccati" and doc["stable"] is True
    saved = json.loads(out_file.read_text())
    # the file holds the printed document plus every check and the record
    assert {k: saved[k] for k in doc} == doc
    assert saved["checks"] and all(c["passed"] for c in saved["checks"])
    assert "P" in saved["details"] and "Q" in saved["details"]
    if doc["kind"] == "heterogeneous":
        assert len(doc["F"]) == 6 and doc["status"] == "certified"
    else:
        assert doc["gamma"] == approx(REFS["hom.riccati.gamma"])
        assert doc["status"] == "claimed"


def test_tune_options_change_the_design(capsys):
    _, out1, _ = run(["tune", "--json"], capsys)
    _, out2, _ = run(["tune", "--json", "--delta", "1e-2", "--eta", "1e-2",
                      "--c-p", "0.005"], capsys)
    assert json.loads(out1)["gamma"] != json.loads(out2)["gamma"]


def test_tune_human_output(capsys):
    rc, out, _ = run(["tune", "paper-homogeneous"], capsys)
    assert rc == 0
    assert "claimed" in out and "||T||_H2 = 3.29658" in out
    rc, out, _ = run(["tune", "paper-heterogeneous"], capsys)
    assert "certified" in out and "F_6" in out


def test_check_command(capsys):
    rc, out, _ = run(["check", "paper-heterogeneous"], capsys)
    assert rc == 0 and "Assumption 1 holds" in out


def base(kind="homogeneous"):
    name = "paper_homogeneous.json" if kind == "homogeneous" else \
        "paper_heterogeneous.json"
    return json.loads((DATA / name).read_text())


def set_in(d, path, value):
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


A_UNCTRL = [[1, 0, 0], [0, -1, 0], [0, 0, -2]]

BAD_INPUTS = [
    # (id, kind, path, value, exit code, message fragment)
    ("shape", "homogeneous", ("agent", "B"), [[1], [2]], 2,
     "agent: B must have 3 rows"),
    ("one-d", "homogeneous", ("agent", "C1"), [1, 1, 0], 2, "2-D matrix"),
    ("non-numeric", "homogeneous", ("agent", "A"),
     [[0, 0, -1], [0, 0, 2], [1, 0, "x"]], 2, "numeric"),
    ("nan", "homogeneous", ("agent", "A"),  # json writes the literal NaN
     [[0, 0, -1], [0, 0, 2], [1, 0, float("nan")]], 2,
     "agent: A contains NaN or Inf (first at entry (3, 3)"),
    ("inf", "homogeneous", ("agent", "E"),
     [[0.1, 0, 0], [float("inf"), 0, 0], [0, 0, 0.1]], 2, "E contains NaN or Inf"),
    ("cross-D1E", "homogeneous", ("agent", "D1"), [[0.1, 1, 0]], 2,
     r"D1 E^T != 0"),
    ("cross-D2C2", "homogeneous", ("agent", "D2"), [[1], [0], [1]], 2,
     r"D2^T C2 != 0"),
    ("regularity", "homogeneous", ("agent", "D2"), [[0], [0], [0]], 2,
     r"D2^T D2 is not positive definite"),
    ("stabilizable", "homogeneous", ("agent",),
     {**base()["agent"], "A": A_UNCTRL, "B": [[0], [1], [1]]}, 2,
     "not stabilizable: uncontrollable mode(s) at 1"),
    ("graph-leader-leader", "homogeneous", ("graph",),
     {"followers": 2, "leaders": 2, "edges": [[1, 2], [3, 1], [3, 4]]}, 2,
     "joins two leaders"),
    ("graph-self-loop", "homogeneous", ("graph",),
     {"followers": 2, "leaders": 1, "edges": [[1, 2], [2, 2], [3, 1]]}, 2,
     "self-loop"),
    ("graph-disconnected", "homogeneous", ("graph",),
     {"followers": 3, "leaders": 1, "edges": [[1, 2], [4, 1], [4, 3]]}, 2,
     "disconnected"),
    ("graph-isolated-leader", "homogeneous", ("graph",),
     {"followers": 2, "leaders": 2, "edges": [[1, 2], [3, 1]]}, 2,
     "leader 4 talks to no follower"),
    ("graph-directed", "homogeneous", ("graph",),
     {"L1": [[2, -1], [0, 1]]}, 2, "directed"),
    ("graph-leader-receives", "homogeneous", ("graph",),
     {"followers": 1, "adjacency": [[0, 1], [1, 0]]}, 2, "leader 2 receives"),
    ("graph-negative-weight", "homogeneous", ("graph",),
     {"followers": 2, "leaders": 1, "edges": [[1, 2, -2], [3, 1]]}, 2,
     "weights must be > 0"),
    ("graph-not-laplacian", "homogeneous", ("graph",),
     {"followers": 2, "laplacian": [[2, -1, 0], [-1, 1, 0], [0, 0, 0]]}, 2,
     "does not sum to zero"),
    ("graph-no-leader", "homogeneous", ("graph",),
     {"L1": [[1, -1], [-1, 1]]}, 2, "L1 is singular"),
    ("regularity-D1", "homogeneous", ("agent", "D1"), [[0, 0, 0]], 2,
     r"D1 D1^T is not positive definite"),
    ("schema", "homogeneous", ("agent", "F"), [[1]], 2, "unknown key"),
    ("leader-axis", "heterogeneous", ("leader", "S"), [[-1, 1], [0, 0]], 2,
     "imaginary axis"),
    ("leader-observable", "heterogeneous", ("leader", "R"), [[0, 1], [0, 1]], 2,
     "not observable"),
    ("regulator", "heterogeneous", ("followers", 1, "B"), [[0], [0], [1]], 2,
     "follower 2: the regulator equations"),
    ("detectable", "heterogeneous", ("followers", 0, "C1"), [[0, 0, 1]], 2,
     None),  # message checked below: detectability or regulator equations
]


@pytest.mark.parametrize("case", BAD_INPUTS, ids=[c[0] for c in BAD_INPUTS])
def test_bad_input_one_line_and_exit_code(case, tmp_path, capsys):
    _, kind, path, value, code, fragment = case
    d = base(kind)
    set_in(d, path, value)
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(d))
    rc, out, err = run(["tune", str(f)], capsys)
    assert rc == code
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("h2lmi: error: ")
    assert "Traceback" not in err
    if fragment:
        assert fragment in err
    assert f"error: {f}: " in err  # the file is named


def test_detectability_error_message(tmp_path, capsys):
    d = base()
    set_in(d, ("agent", "A"), A_UNCTRL)
    set_in(d, ("agent", "B"), [[1], [1], [1]])
    set_in(d, ("agent", "C1"), [[0, 1, 1]])
    set_in(d, ("agent", "D1"), [[0, 1, 0]])
    f = tmp_path / "undetectable.json"
    f.write_text(json.dumps(d))
    rc, _, err = run(["tune", str(f)], capsys)
    assert rc == 2 and "not detectable" in err


@pytest.mark.parametrize("argv,fragment", [
    (["tune", "missing.json"], "cannot read missing.json"),
    (["tune", "problem.yaml"], "unknown problem file type"),
    (["tune", "--delta", "0"], "delta must be > 0"),
    (["tune", "--c-p", "1"], "c_p must be <"),
    (["tune", "paper-heterogeneous", "--c-p", "0.01"], "does not take option"),
    (["tune", "--method", "magic"], "invalid choice"),
    (["tune", "--delta", "abc"], "invalid float value"),
    (["frobnicate"], "invalid choice"),
])
def test_bad_arguments(argv, fragment, capsys):
    with pytest.raises(SystemExit) as info:
        rc = main(argv)
        raise SystemExit(rc)
    _, err = capsys.readouterr()
    assert info.value.code == 2
    assert fragment in err and err.count("\n") == 1


def test_syntax_errors_in_files(tmp_path, capsys):
    f = tmp_path / "broken.toml"
    f.write_text("kind = \n")
    rc, _, err = run(["tune", str(f)], capsys)
    assert rc == 2 and "invalid TOML" in err and err.count("\n") == 1


def test_numerical_failure_exit_code_3(tmp_path, capsys):
    """An unstable mode barely seen by C1 (detectable, but Q ~ 1e10): the
    recipe's solution cannot be re-verified in double precision. (With
    C1 = [[1e-4, 1]] it could once the Riccati solutions were refined.)"""
    d = {"kind": "homogeneous",
         "agent": {"A": [[1, 0], [0, -1]], "B": [[1], [1]], "E": [[1, 0], [0, 0]],
                   "C1": [[1e-5, 1]], "D1": [[0, 1]], "C2": [[1, 0], [0, 0]],
                   "D2": [[0], [1]]},
         "graph": {"followers": 1, "leaders": 1, "edges": [[2, 1]]}}
    f = tmp_path / "fragile.json"
    f.write_text(json.dumps(d))
    rc, out, err = run(["tune", str(f)], capsys)
    assert rc == 3 and out == ""
    assert "fails re-verification" in err and err.count("\n") == 1


def test_console_entry_point_runs_without_traceback(tmp_path):
    f = tmp_path / "bad.json"
    f.write_text("{}")
    proc = subprocess.run([sys.executable, "-m", "h2lmi", "tune", str(f)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1
    proc = subprocess.run([sys.executable, "-m", "h2lmi", "paper", "--json"],
                          capture_output=True, text=True)
    assert proc.returncode == 0 and json.loads(proc.stdout)["homogeneous"]


def test_compare_table_and_json(capsys):
    rc, out, err = run(["compare"], capsys)
    assert rc == 0
    for m in ("riccati", "lmi", "lmi-free", "certified"):
        assert m in out
    assert "lower bound" in out and "2.94267" in out and "certified" in out
    rc, out, _ = run(["compare", "paper-heterogeneous", "--json",
                      "--methods", "riccati,certified"], capsys)
    doc = json.loads(out)
    assert doc["kind"] == "heterogeneous"
    assert doc["lower_bound"] == approx(REFS["het.lower_bound"])
    assert [m["method"] for m in doc["methods"]] == ["riccati", "certified"]
    for m in doc["methods"]:
        assert set(m) >= {"method", "gamma", "status", "J", "h2_norm", "stable",
                          "F", "G", "seconds", "J_over_lower_bound"}
        assert m["status"] == "certified" and len(m["F"]) == 6


@pytest.mark.parametrize("method,status", [("lmi", "claimed"),
                                           ("lmi-free", "claimed"),
                                           ("certified", "certified")])
def test_tune_lmi_methods(method, status, capsys, tmp_path):
    f = tmp_path / "g.json"
    rc, out, _ = run(["tune", "--method", method, "--json", "-o", str(f)], capsys)
    doc = json.loads(out)
    assert rc == 0 and doc["status"] == status and doc["method"] == method
    assert json.loads(f.read_text())["gamma"] == doc["gamma"]


def test_solver_options_on_the_command_line(capsys):
    rc, out, _ = run(["tune", "--method", "certified", "--json",
                      "--max-alternations", "1", "--tol", "1e-9",
                      "--rel-margin", "1e-6"], capsys)
    assert rc == 0 and json.loads(out)["status"] == "certified"
    with pytest.raises(SystemExit) as info:
        raise SystemExit(main(["tune", "--tol", "1e-9"]))
    _, err = capsys.readouterr()
    assert info.value.code == 2 and "apply to the LMI methods" in err
    rc, _, err = run(["compare", "--methods", "riccati,magic"], capsys)
    assert rc == 2 and "unknown method 'magic'" in err
    rc, _, err = run(["tune", "--method", "lmi", "--solver-threads", "-1"], capsys)
    assert rc == 2 and "solver_threads must be a non-negative integer" in err
    assert err.count("\n") == 1


def test_solver_failure_exit_code_3(capsys, monkeypatch):
    import cvxpy as cp

    def broken(self, *a, **k):
        raise cp.error.SolverError("simulated crash")
    monkeypatch.setattr(cp.Problem, "solve", broken)
    fake_clarabel(monkeypatch, "NumericalError")   # the direct programs too
    # default: the verified constructive start is returned, and said so
    rc, out, err = run(["tune", "--method", "certified"], capsys)
    assert rc == 0 and "0 verified LMI steps" in out and "starting point" in out
    # --fallback raise gives up explicitly, naming what was tried
    rc, out, err = run(["tune", "--method", "certified", "--fallback", "raise"],
                       capsys)
    assert rc == 3 and out == "" and "simulated crash" in err
    assert "no LMI step could be verified" in err and "margins x100" in err
    assert err.count("\n") == 1


def test_paper_figures(tmp_path, capsys):
    assert main(["paper", "--figures", str(tmp_path / "figs"), "--samples", "3"]) == 0
    out, err = capsys.readouterr()
    assert "All printed numbers reproduced." in out and "wrote 20 files" in err
    # stderr is no terminal here: lines for a log, no progress bar's updates
    assert "\r" not in err
    assert "paper-homogeneous: Monte Carlo over 3 random E on" in err
    names = sorted(p.name for p in (tmp_path / "figs").iterdir())
    for kind in ("homogeneous", "heterogeneous"):
        for fig in ("trajectories", "eps", "containment", "monte_carlo",
                    "bound_ladder"):
            assert f"{kind}_{fig}.png" in names and f"{kind}_{fig}.pdf" in names
    for p in (tmp_path / "figs").iterdir():
        assert p.stat().st_size > 5000


def test_environment_is_printed_and_recorded(capsys, tmp_path):
    """h2lmi --environment prints the numerical environment; tune --json and
    the gains file of tune -o record it (issue "The same numbers on every
    machine": results say where they were computed)."""
    import numpy

    with pytest.raises(SystemExit) as exc:
        main(["--environment"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert f"numpy {numpy.__version__}" in text and "BLAS" in text
    out = tmp_path / "g.json"
    assert main(["tune", "paper-homogeneous", "--method", "riccati", "--json",
                 "-o", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["environment"]["numpy"] == numpy.__version__
    assert json.loads(out.read_text())["environment"]["numpy"] == numpy.__version__
