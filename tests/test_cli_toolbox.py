"""The command line as a toolbox: --help that explains itself, designs saved
and reused (JSON and MATLAB), comparison tables written to files, a
simulation horizon that fits the design."""

import argparse
import csv
import json

import numpy as np
import pytest
import scipy.io

from h2lmi.cli import build_parser, main
from h2lmi.cli.format import fmt_matrix
from h2lmi.model.io import save_problem
from h2lmi.protocols import ClosedLoop
from h2lmi.studies.simulate import default_t_final

from .reference_values import REFS, approx


def run(argv, capsys):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def _subcommands():
    parser = build_parser()
    action = next(a for a in parser._actions
                  if isinstance(a, argparse._SubParsersAction))
    return action.choices


@pytest.mark.parametrize("name", sorted(_subcommands()))
def test_every_subcommand_explains_itself(name):
    p = _subcommands()[name]
    text = p.format_help()
    assert "examples:" in text and "exit codes:" in text
    assert text.count(f"h2lmi {name}") >= 2 or name == "certify"
    for a in p._actions:
        if isinstance(a, argparse._HelpAction):
            continue
        assert a.help, f"{name}: option {a.option_strings or a.dest} has no help"
        has_default = a.default not in (None, False) and a.option_strings
        if has_default:
            assert "default" in a.help, f"{name} {a.option_strings}: default unstated"


def test_simulate_help_states_its_conventions(capsys):
    text = _subcommands()["simulate"].format_help()
    for words in ("containment reached", "1%", "seed", "[-10, 10]",
                  "slowest closed-loop", "--gains"):
        assert words in " ".join(text.split()), words


@pytest.mark.parametrize("suffix", [".json", ".mat"])
def test_tune_save_then_simulate_and_certify_the_saved_gains(suffix, capsys,
                                                             tmp_path):
    gains = tmp_path / f"gains{suffix}"
    rc, out, err = run(["tune", "--method", "certified", "-o", str(gains),
                        "--json"], capsys)
    assert rc == 0 and err == ""
    J = json.loads(out)["J"]
    rc, out, err = run(["simulate", "--gains", str(gains), "--no-noise", "--json"],
                       capsys)
    assert rc == 0 and err == ""
    doc = json.loads(out)
    assert doc["method"] == "certified" and doc["J"] == J
    assert doc["containment"]["converged"] is True
    assert doc["containment"]["tolerance"] == 0.01
    rc, out, err = run(["certify", "--gains", str(gains), "--json"], capsys)
    assert rc == 0 and json.loads(out)["status"] == "certified"


def test_saved_heterogeneous_design_in_matlab(capsys, tmp_path):
    gains = tmp_path / "het.mat"
    rc, _, err = run(["tune", "paper-heterogeneous", "-o", str(gains)], capsys)
    assert rc == 0 and err == ""
    raw = scipy.io.loadmat(gains)      # a 1 x 6 cell array of 1 x 3 matrices
    assert raw["F"].shape == (1, 6) and raw["F"][0, 0].shape == (1, 3)
    assert raw["status"][0] == "certified"
    rc, out, _ = run(["simulate", "paper-heterogeneous", "--gains", str(gains),
                      "--no-noise"], capsys)
    assert rc == 0 and "gains from" in out and "containment reached" in out


def test_simulate_gains_errors(capsys, tmp_path):
    gains = tmp_path / "g.json"
    run(["tune", "-o", str(gains)], capsys)
    rc, out, err = run(["simulate", "--gains", str(gains), "--method", "lmi"], capsys)
    assert rc == 2 and out == "" and "not both" in err
    rc, out, err = run(["simulate", "paper-heterogeneous", "--gains", str(gains)],
                       capsys)
    assert rc == 2 and "homogeneous problem" in err and err.count("\n") == 1
    bad = tmp_path / "bad.json"
    bad.write_text('{"F": [[1, 2]], "G": "x"}')
    rc, _, err = run(["simulate", "--gains", str(bad)], capsys)
    assert rc == 2 and err.startswith("h2lmi: error:")


@pytest.mark.parametrize("suffix", [".json", ".csv", ".mat"])
def test_compare_output_file(suffix, capsys, tmp_path):
    path = tmp_path / f"table{suffix}"
    rc, out, err = run(["compare", "--methods", "riccati,li2017", "-o", str(path),
                        "--json"], capsys)
    assert rc == 0 and err == ""
    doc = json.loads(out)
    Js = [m["J"] for m in doc["methods"]]
    if suffix == ".json":
        assert json.loads(path.read_text()) == doc
    elif suffix == ".csv":
        with open(path) as fh:
            rows = list(csv.DictReader(fh))
        assert [r["method"] for r in rows] == ["riccati", "li2017"]
        assert [float(r["J"]) for r in rows] == Js
    else:
        raw = scipy.io.loadmat(path, simplify_cells=True)
        assert list(raw["table"]["J"]) == Js
        assert raw["methods"][0]["method"] == "riccati"
        assert np.size(raw["methods"][0]["F"]) == 3


def test_compare_bad_output_extension(capsys, tmp_path):
    rc, out, err = run(["compare", "--methods", "riccati", "-o",
                        str(tmp_path / "t.xlsx")], capsys)
    assert rc == 2 and ".csv or .mat" in err and out == ""
    rc, out, err = run(["tune", "-o", str(tmp_path / "g.txt")], capsys)
    assert rc == 2 and ".json or .mat" in err and out == ""


def test_descent_options_reach_descent_only(capsys):
    rc, out, err = run(["tune", "--method", "descent", "--maxiter", "5",
                        "--gain-cap", "1e3", "--json"], capsys)
    assert rc == 0 and err == ""
    doc = json.loads(out)
    assert doc["status"] == "certified"
    rc, _, err = run(["tune", "--maxiter", "5"], capsys)
    assert rc == 2 and "maxiter" in err
    # lb_rtol: every start stops once one is within 1e-3 of the lower bound
    # (on the paper's example the default 5e-5 ends at J / LB 1.000048)
    rc, out, _ = run(["tune", "--method", "descent", "--lb-rtol", "1e-3", "--json",
                      "--details"], capsys)
    doc = json.loads(out)
    assert rc == 0 and 1.0001 < doc["J_over_lower_bound"] <= 1.001
    assert doc["details"]["stop_reason"] == "reached the target"
    assert "details" not in json.loads(run(["tune", "--json"], capsys)[1])
    rc, _, err = run(["tune", "--method", "descent", "--lb-rtol", "-1"], capsys)
    assert rc == 2 and "lb_rtol" in err and len(err.strip().splitlines()) == 1


def test_problem_file_in_matlab_form(hom, capsys, tmp_path):
    path = tmp_path / "p.mat"
    save_problem(hom, path)
    rc, out, err = run(["check", str(path)], capsys)
    assert rc == 0 and "valid" in out
    rc, out, _ = run(["tune", str(path), "--json"], capsys)
    assert json.loads(out)["gamma"] == approx(REFS["hom.riccati.gamma"])
    junk = tmp_path / "junk.mat"
    junk.write_bytes(b"\x00" * 200)
    rc, out, err = run(["check", str(junk)], capsys)
    assert rc == 2 and out == "" and err.count("\n") == 1


def test_tune_text_output(capsys):
    rc, out, _ = run(["tune", "paper-heterogeneous"], capsys)
    assert rc == 0 and "n_i = 3" in out and "J / lower bound = " in out
    rc, out, _ = run(["tune"], capsys)
    assert "J / lower bound = 3.69" in out   # README table: riccati 3.69


def test_matrix_printing_aligns_decimal_points():
    text = fmt_matrix(np.array([[-1.0005, 12.5], [3.25, -0.125]]), 0)
    rows = text.splitlines()
    assert rows == ["[-1.0005  12.5  ]", "[ 3.25    -0.125]"]
    assert rows[0].index(".") == rows[1].index(".")


def _loop(eigs, leader_eigs=(0.0,)):
    n, k = len(eigs), len(leader_eigs)
    A = np.diag(list(eigs) + list(leader_eigs))
    return ClosedLoop(A, np.ones((n + k, 1)), {"x_f": slice(0, n),
                                               "x_l": slice(n, n + k)}, {}, 1, 1)


@pytest.mark.parametrize("eigs,expected", [
    ((-0.1, -2.0), 100.0),       # 10 / 0.1
    ((-0.3, -1.0), 50.0),        # 10 / 0.3 = 33.3 -> 50
    ((-4.0,), 5.0),              # 2.5 -> 5
    ((-1e-6,), 1e4),             # capped at 10^6 samples of 0.01
    ((0.5, -1.0), 20.0),         # unstable: the old default
])
def test_default_t_final(eigs, expected):
    assert default_t_final(_loop(eigs), 0.01) == expected


def test_default_horizon_lets_a_fast_design_converge(capsys, tmp_path, hom):
    """Without a [simulation] table the horizon follows the closed loop (the
    paper's own table fixes t_final = 20)."""
    from h2lmi.model.problem import HomogeneousProblem
    path = tmp_path / "bare.json"
    save_problem(HomogeneousProblem(hom.agent, hom.graph, name="bare"), path)
    rc, out, _ = run(["simulate", str(path), "--no-noise", "--json"], capsys)
    doc = json.loads(out)
    assert rc == 0 and doc["t_final"] == 50.0 and doc["containment"]["converged"]


def test_descent_random_starts_from_the_cli(capsys):
    """--random-starts N --seed S add N random LQG starts (recorded under
    "random k" names in the details); the same seed, the same design; a
    negative count is a one-line error, exit 2."""
    args = ["tune", "--method", "descent", "--random-starts", "3", "--seed", "1",
            "--json", "--details"]
    rc, out, err = run(args, capsys)
    assert rc == 0 and err == ""
    doc = json.loads(out)
    names = [s["start"] for s in doc["details"]["starts"]]
    assert any(n.startswith("random ") for n in names) and "riccati" in names
    assert json.loads(run(args, capsys)[1])["F"] == doc["F"]
    rc, _, err = run(["tune", "--method", "descent", "--random-starts", "-1"],
                     capsys)
    assert rc == 2 and "random_starts" in err and len(err.strip().splitlines()) == 1
    rc, _, err = run(["tune", "--random-starts", "2"], capsys)
    assert rc == 2 and "random_starts" in err
