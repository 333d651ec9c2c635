"""The interop page's two-mass-spring study (docs/guide/interop.md), run as
written (its Python block, then its shell commands through the CLI), and the
numbers the page states about it.

The expected numbers are the page's text; the independent checks of the
same quantities are python-control's H2 norm of the exported closed loop
(in the page's own code, asserted there) and the lower bound's own tests
(tests/test_mathnotes.py)."""

import re
import shlex
from pathlib import Path

import pytest

from h2lmi.cli import main

README = Path(__file__).resolve().parents[1] / "docs" / "guide" / "interop.md"
HEADING = "# Your own study: python-control, networkx and MATLAB"


def _section():
    text = README.read_text()
    assert HEADING in text, "the interop page's study moved"
    return text.split(HEADING, 1)[1].split("\n## ", 1)[0]


def _blocks(section, lang):
    return re.findall(rf"```{lang}\n(.*?)```", section, flags=re.S)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """Run the section's Python block in a fresh directory."""
    import os
    where = tmp_path_factory.mktemp("study")
    code = _blocks(_section(), "python")[0]
    env = {}
    cwd = os.getcwd()
    os.chdir(where)
    try:
        exec(compile(code, "interop page study", "exec"), env)   # noqa: S102
    finally:
        os.chdir(cwd)
    return where, env


def test_python_block_runs_and_its_numbers_hold(study):
    where, env = study
    table, res = env["table"], env["res"]
    assert (where / "two_mass_spring.json").exists() and (where / "gains.mat").exists()
    section = " ".join(_section().split())
    assert f"lower bound is {table.lower_bound:.2f}" in section
    lb = table.lower_bound
    assert f"J = {res.J:.3f} (J / lower bound {res.J / lb:.4f})" in section
    rec = {r["method"]: (r["J"], r["J_over_lower_bound"]) for r in table.records()}
    assert "recipe {:.1f} ({:.2f})".format(*rec["riccati"]) in section
    assert "protocol {:.1f} ({:.2f})".format(*rec["li2017"]) in section
    assert abs(rec["certified"][0] - res.J) <= 5e-4 * res.J
    assert env["K1"].input_labels == ["zeta[1]"] + [f"psi[{k}]" for k in range(1, 5)]


def test_shell_block_runs_on_the_written_file(study, capsys, monkeypatch):
    where, _ = study
    monkeypatch.chdir(where)
    lines = [ln.split("#")[0].strip() for ln in _blocks(_section(), "bash")[0]
             .splitlines()]
    for line in filter(None, lines):
        argv = shlex.split(line)
        assert argv[0] == "h2lmi"
        rc = main(argv[1:])
        out, err = capsys.readouterr()
        assert rc == 0, (line, err)
        if argv[1] == "simulate":
            # "hull distance 16.3 at t = 0, below 1e-6 at the default horizon
            # of 2000"
            m = re.search(r"hull distance ([\d.]+) at t = 0 -> ([\de.+-]+) at "
                          r"t = (\d+)", out)
            assert m and round(float(m.group(1)), 1) == 16.3
            assert float(m.group(2)) < 1e-6 and m.group(3) == "2000"
            assert "containment reached" in out
    assert (where / "table.mat").exists() and (where / "gains.json").exists()
    assert any((where / "figs").glob("*.pdf"))
