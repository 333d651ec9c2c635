"""The package's shape: what `.ci/run`'s import-linter contracts do not cover.

Each check reads the source (ast), so it fails on the first offending line
and names it.
"""

import ast
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PKG = ROOT / "h2lmi"
SOURCES = sorted(PKG.rglob("*.py"))


def _rel(path):
    return path.relative_to(ROOT).as_posix()


def _is_protocol_name(node):
    return ((isinstance(node, ast.Name) and node.id == "protocol")
            or (isinstance(node, ast.Attribute) and node.attr == "protocol"))


def _protocol_switches(tree):
    """``protocol == "..."``, ``!=``, ``in ("...", ...)`` comparisons."""
    for node in ast.walk(tree):
        if not isinstance(node, ast.Compare):
            continue
        sides = [node.left, *node.comparators]
        if not any(_is_protocol_name(s) for s in sides):
            continue
        consts = [s for s in sides if isinstance(s, ast.Constant)
                  and isinstance(s.value, str)]
        seqs = [s for s in sides if isinstance(s, (ast.Tuple, ast.List, ast.Set))
                and all(isinstance(e, ast.Constant) for e in s.elts)]
        if consts or seqs:
            yield node.lineno


def test_the_checker_finds_a_switch():
    code = ('if des.protocol == "li2017":\n    pass\n'
            'if protocol in ("a", "b"):\n    pass\n')
    assert list(_protocol_switches(ast.parse(code))) == [1, 3]
    assert list(_protocol_switches(ast.parse("x = proto.observer_form"))) == []


def test_no_protocol_switch_outside_protocols():
    found = [f"{_rel(f)}:{line}" for f in SOURCES if "protocols" not in f.parts
             for line in _protocol_switches(ast.parse(f.read_text()))]
    assert found == [], ("ask h2lmi.protocols.get_protocol() instead: "
                         + ", ".join(found))


def _long_functions(tree, limit):
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            first = body[0]
            if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
                    and isinstance(first.value.value, str) and len(body) > 1):
                first = body[1]
            length = node.end_lineno - first.lineno + 1
            if length > limit:
                yield node.name, node.lineno, length


def test_no_long_functions():
    """Functions stay readable: at most 60 lines of code (docstrings not
    counted), everywhere in the package, the command-line parser included."""
    found = [f"{_rel(f)}:{line} {name} ({n} lines)" for f in SOURCES
             for name, line, n in _long_functions(ast.parse(f.read_text()), 60)]
    assert found == []


def test_long_function_rule_counts_code_not_docstrings():
    body = '    """A docstring\n' + "    of many lines\n" * 30 + '    """\n'
    short = "def f():\n" + body + "    x = 1\n" * 60
    long_ = "def g():\n" + body + "    x = 1\n" * 61
    assert [n for n, _, _ in _long_functions(ast.parse(short + long_), 60)] == ["g"]


@pytest.mark.parametrize("path", [p for p in SOURCES
                                  if p.name not in ("__init__.py", "__main__.py",
                                                    "_version.py")],
                         ids=_rel)
def test_every_module_declares_all(path):
    tree = ast.parse(path.read_text())
    names = {t.id for n in tree.body if isinstance(n, ast.Assign)
             for t in n.targets if isinstance(t, ast.Name)}
    assert "__all__" in names


def test_no_citation_of_files_outside_the_repository():
    """Code, docs and notebooks cite docs/theory.md, never notes or issue
    numbers a reader of the repository cannot open."""
    pattern = re.compile(r"math\.md|\.\./shared|\b[Ii]ssue ?#?\d+")
    files = [*SOURCES, *(ROOT / "tests").glob("*.py"),
             *(ROOT / "benchmarks").glob("*.py"),
             *(ROOT / "notebooks").glob("*.ipynb"), *(ROOT / "docs").glob("*.md"),
             *(ROOT / "docs" / "guide").glob("*.md"),
             ROOT / "README.md", ROOT / "benchmarks" / "README.md"]
    me = pathlib.Path(__file__).resolve()
    found = [f"{_rel(f)}:{i}" for f in files if f.resolve() != me
             for i, line in enumerate(f.read_text().splitlines(), 1)
             if pattern.search(line)]
    assert found == []


def test_layout_page_names_every_module():
    """The site's layout page lists every subpackage and module."""
    layout = (ROOT / "docs" / "layout.md").read_text()
    missing = []
    for f in SOURCES:
        if f.name in ("__init__.py", "__main__.py") or "data" in f.parts:
            continue
        rel = f.relative_to(PKG)
        if len(rel.parts) == 2 and not re.search(rf"^\s*{rel.parts[0]}/", layout,
                                                 re.M):
            missing.append(rel.parts[0] + "/")
        if not re.search(rf"\b{re.escape(f.stem)}\b", layout):
            missing.append(str(rel))
    assert sorted(set(missing)) == []


#: The imports allowed inside functions, and why: optional extras (pandas,
#: pyarrow, networkx, mpmath, distributed), heavy libraries a command may
#: never need (cvxpy, python-control, matplotlib, Clarabel, tqdm, scipy.io),
#: and platform or run-time probes (fcntl, ctypes, scipy's bundled BLAS,
#: threadpoolctl). Everything else, h2lmi's own modules above all, is
#: imported at module level, where import-linter sees the layering.
LAZY_IMPORTS = {
    "pandas": "optional", "pyarrow": "optional", "pyarrow.parquet": "optional",
    "networkx": "optional", "mpmath": "optional", "distributed": "optional",
    "cvxpy": "heavy", "control": "heavy", "matplotlib": "heavy",
    "matplotlib.figure": "heavy", "matplotlib.ticker": "heavy", "clarabel": "heavy",
    "tqdm": "heavy", "tqdm.auto": "heavy", "scipy.io": "heavy",
    "scipy.io.matlab": "heavy", "fcntl": "platform", "ctypes": "platform",
    "scipy": "probe", "threadpoolctl": "probe",
}


def test_imports_inside_functions_are_optional_or_heavy():
    found = []
    for f in SOURCES:
        for fn in ast.walk(ast.parse(f.read_text())):
            if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            for n in ast.walk(fn):
                if isinstance(n, ast.ImportFrom):
                    names = ["." * n.level + (n.module or "")]
                elif isinstance(n, ast.Import):
                    names = [a.name for a in n.names]
                else:
                    continue
                found += [f"{_rel(f)}:{n.lineno} {m}" for m in names
                          if m not in LAZY_IMPORTS]
    assert found == []
