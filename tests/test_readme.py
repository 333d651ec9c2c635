"""The README's comparison table on the paper's homogeneous example is
recomputed here, number by number, at the precision it is printed.

Expected values are the README's (the text a user reads); the test fails
when the code and the README part ways. Independent checks of the same
numbers live elsewhere (the paper's printed values in tests/test_paper.py,
python-control and 40-digit J in tests/test_h2.py, the lower bound in
tests/test_mathnotes.py)."""

import re
from pathlib import Path

import pytest

from h2lmi import builtin_problem, compare

README = Path(__file__).resolve().parents[1] / "README.md"
HEADER = ("| homogeneous | gamma | status | exact J | J / lower bound | a priori "
          "| a posteriori |")


def _table():
    text = README.read_text()
    assert HEADER in text, "the README's homogeneous comparison table moved"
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


def test_homogeneous_table_matches_the_readme(table):
    rows = _table()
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
        # solvers (LMI, BFGS) to 1e-4; the a-priori certificate of gains it
        # does not fit tightly (descent's) to 1 % (the margin ladder's rung)
        it = 0.0 if row.method in ("riccati", "li2017") else 1e-4
        for cell, value, what, rel in (
                (gamma, r.gamma, "gamma", it), (J, r.J, "J", it),
                (ratio, r.J / lb, "J / LB", it),
                (apri, cert.get("a_priori_gamma"), "a priori", 1e-2),
                (apost, cert.get("a_posteriori_gamma"), "a posteriori", it)):
            assert _agrees(cell, value, rel), (row.method, what, cell, value)
