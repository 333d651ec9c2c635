"""The comparison table on the paper's homogeneous example (in the README
and on the site's methods page) is recomputed here, number by number, at
the precision it is printed.

Expected values are the documents' (the text a user reads); the test fails
when the code and the documents part ways. Independent checks of the same
numbers live elsewhere (the paper's printed values in tests/test_paper.py,
python-control and 40-digit J in tests/test_h2.py, the lower bound in
tests/test_mathnotes.py)."""

import re
from pathlib import Path

import pytest

from h2lmi import builtin_problem, compare

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
METHODS_PAGE = ROOT / "docs" / "guide" / "methods.md"
FILES_PAGE = ROOT / "docs" / "guide" / "problem-files.md"
HEADER = ("| homogeneous | gamma | status | exact J | J / lower bound | a priori "
          "| a posteriori |")


def _table(path):
    text = path.read_text()
    assert HEADER in text, f"{path.name}'s homogeneous comparison table moved"
    block = text.split(HEADER, 1)[1].split("\n\n", 1)[0]
    rows = {}
    for line in block.strip().splitlines()[1:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        rows[cells[0].strip("`")] = cells[1:]
    return rows


def _printed(cell):
    """(value, half a unit in the last printed digit) of a table cell."""
    m = re.match(r"^(-?\d+(?:\.(\d+))?)", cell)
    if not m:
        return None
    digits = len(m.group(2) or "")
    return float(m.group(1)), 0.5 * 10.0**-digits


def _agrees(cell, value, rel=0.0):
    """``value`` rounds to ``cell`` (half a unit in its last digit), or is
    within ``rel`` of it: the conic solver's and BFGS's last digits can
    move with the library versions a fresh install picks."""
    p = _printed(cell)
    if p is None:
        return cell == "-" and value is None
    x, half = p
    return value is not None and abs(value - x) <= max(half * (1 + 1e-9),
                                                        rel * abs(x))


@pytest.fixture(scope="module")
def table():
    return compare(builtin_problem("paper-homogeneous"))


@pytest.mark.parametrize("path", [README, METHODS_PAGE], ids=lambda p: p.name)
def test_homogeneous_table_matches_the_documents(table, path):
    rows = _table(path)
    assert set(rows) >= {"riccati", "lmi", "lmi-free", "certified", "descent",
                         "lower bound"}
    lb = table.lower_bound
    assert _agrees(rows["lower bound"][2], lb)
    for row in table.rows:
        if row.method not in rows:
            continue
        gamma, status, J, ratio, apri, apost = rows[row.method]
        r = row.result
        assert r is not None, row.method
        assert status == r.status, row.method
        cert = row.certificates or {}
        # Riccati-only numbers to the printed digit; results of iterative
        # solvers (LMI, BFGS) to 1e-4; the a-priori certificates to 1e-3 (of
        # gains they do not fit tightly, descent's, the margin ladder's rung
        # can move; 1e-2 let a README cell stay 0.07 % off, 2.945 for 2.94281)
        it = 0.0 if row.method in ("riccati", "li2017") else 1e-4
        for cell, value, what, rel in (
                (gamma, r.gamma, "gamma", it), (J, r.J, "J", it),
                (ratio, r.J / lb, "J / LB", it),
                (apri, cert.get("a_priori_gamma"), "a priori", 1e-3),
                (apost, cert.get("a_posteriori_gamma"), "a posteriori", it)):
            assert _agrees(cell, value, rel), (row.method, what, cell, value)


def _section_json(marker):
    text = FILES_PAGE.read_text()
    block = text.split(marker, 1)[1].split("```json\n", 1)[1].split("```", 1)[0]
    import json
    return json.loads(block)


def test_heterogeneous_worked_example():
    """The problem-files page's two-follower ramp example loads, its regulator solutions
    are the ones the README states (Pi_1 = I, Pi_2 = [I; 0], Gamma_i = 0, by
    hand from A_i Pi_i + B_i Gamma_i = Pi_i S, C2_i Pi_i + D2_i Gamma_i = R),
    and the paper's recipe designs for it."""
    import numpy as np

    from h2lmi import design, problem_from_dict
    problem = problem_from_dict(_section_json("A worked example: two followers"))
    (P1, G1), (P2, G2) = problem.regulation
    assert np.allclose(P1, np.eye(2), atol=1e-12) and np.allclose(G1, 0, atol=1e-12)
    assert np.allclose(P2, np.vstack([np.eye(2), np.zeros((1, 2))]), atol=1e-12)
    assert np.allclose(G2, 0, atol=1e-12)
    res = design(problem, "riccati")
    assert res.stable and res.status == "certified"


def test_typical_costs_of_the_checked_in_sweeps():
    """The sweeps page: 'the lower bound runs from 449 to 5.9e6 (10th to
    90th percentile, median 2.0e4), ... heterogeneous ones from 4.2e5 to 4.6e9 (median
    1.8e7)': recomputed from the checked-in sweep tables."""
    import numpy as np
    pd = pytest.importorskip("pandas")
    results = ROOT / "benchmarks" / "results"
    for name, n, (p10, p50, p90) in (("families", 200, (449, 2.0e4, 5.9e6)),
                                     ("heterogeneous", 50, (4.2e5, 1.8e7, 4.6e9))):
        df = pd.read_parquet(results / f"sweep_{name}.parquet")
        lb = df.groupby("instance").lower_bound.first().dropna()
        assert len(lb) == n
        q = np.quantile(lb, [0.1, 0.5, 0.9])
        for got, said in zip(q, (p10, p50, p90)):
            digits = 3 if said == 449 else 2
            assert float(f"{got:.{digits}g}") == said


def test_notebooks_readme_lists_every_notebook():
    nb = ROOT / "notebooks"
    listed = (nb / "README.md").read_text()
    for path in nb.glob("*.ipynb"):
        assert f"`{path.name}`" in listed
