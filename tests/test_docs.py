"""The documentation site (docs/) and the README as a front page: the site
builds offline with warnings as errors (nitpicky on h2lmi's own
references), it documents every public name, every subcommand and the four
notebooks, its Python examples run, its shell examples are commands the
parser accepts, and every ``benchmarks/...`` path the library or the
documents cite exists.

The interop page's study is run, with its numbers checked, by
tests/test_readme_study.py; the comparison table by tests/test_readme.py."""

import argparse
import ast
import inspect
import io
import os
import re
import shlex
import subprocess
import sys
import tokenize
from pathlib import Path

import pytest

import h2lmi
from h2lmi.cli import build_parser
from h2lmi.methods.registry import METHODS

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = ROOT / "README.md"
PAGES = sorted([*DOCS.glob("*.md"), *(DOCS / "guide").glob("*.md")])
PUBLIC = [n for n in h2lmi.__all__ if n != "__version__"]


def _rel(path):
    return str(path.relative_to(ROOT))


def _blocks(text, *langs):
    """The fenced code blocks of a Markdown text whose info string is one of
    ``langs`` (``""``: a fence without one), in order."""
    out, lang, lines = [], None, []
    for line in text.splitlines():
        if lang is None and line.startswith("```"):
            lang, lines = line[3:].strip(), []
        elif lang is not None and line.strip() == "```":
            if lang in langs:
                out.append("\n".join(lines) + "\n")
            lang = None
        elif lang is not None:
            lines.append(line)
    return out


def _subcommands():
    parser = build_parser()
    sub = next(a for a in parser._actions
               if isinstance(a, argparse._SubParsersAction))
    return sub.choices


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    pytest.importorskip("sphinx")
    out = tmp_path_factory.mktemp("site")
    run = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         "-d", str(out / "doctrees"), str(DOCS), str(out / "html")],
        capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert run.returncode == 0, run.stderr[-4000:]
    return out / "html"


def test_site_builds_with_every_page(site):
    for page in PAGES:
        name = page.relative_to(DOCS).with_suffix(".html")
        assert (site / name).is_file(), name
    for nb in (ROOT / "notebooks").glob("*.ipynb"):
        assert (site / "notebooks" / f"{nb.stem}.html").is_file(), nb.name
    for name in PUBLIC:
        assert (site / "generated" / f"h2lmi.{name}.html").is_file(), name


def test_cli_reference_covers_every_subcommand_and_option(site):
    html = (site / "cli.html").read_text()
    for name, sub in _subcommands().items():
        assert f'id="h2lmi-{name}"' in html, name
        for action in sub._actions:
            for flag in action.option_strings:
                assert flag in html, (name, flag)


def test_api_reference_lists_every_public_name():
    text = (DOCS / "api.md").read_text()
    listed = re.findall(r"^   (\w+)$", text, flags=re.M)
    assert sorted(listed) == sorted(PUBLIC)


def _public_members(obj):
    for name, member in vars(obj).items():
        if name.startswith("_"):
            continue
        if isinstance(member, property | staticmethod | classmethod) or \
                inspect.isfunction(member):
            yield name, member


def test_every_public_name_has_a_docstring():
    missing = []
    for name in PUBLIC:
        obj = getattr(h2lmi, name)
        if not (inspect.getdoc(obj) or "").strip():
            missing.append(name)
        if inspect.isclass(obj):
            missing += [f"{name}.{m}" for m, member in _public_members(obj)
                        if not (inspect.getdoc(member) or "").strip()]
    assert missing == []


def test_design_help_lists_every_method_and_option():
    doc = h2lmi.design.__doc__
    for name, method in METHODS.items():
        assert f"``{name}``" in doc, name
        for kind in method.kinds:
            params = list(inspect.signature(getattr(method, kind)).parameters
                          .values())[1:]
            for p in params:
                if p.kind is not p.VAR_KEYWORD:
                    assert f"``{p.name}" in doc, (name, kind, p.name)


def _with(*langs):
    return [p for p in (README, *PAGES) if _blocks(p.read_text(), *langs)]


@pytest.mark.parametrize("page", [p for p in _with("python") if p.name != "interop.md"],
                         ids=_rel)
def test_python_examples_run(page, tmp_path, monkeypatch):
    """Every Python block of a page, in order, in one namespace, in a fresh
    directory (the interop page's: tests/test_readme_study.py)."""
    blocks = _blocks(page.read_text(), "python")
    monkeypatch.chdir(tmp_path)
    namespace = {}
    for i, code in enumerate(blocks):
        exec(compile(code, f"{_rel(page)} block {i + 1}", "exec"),  # noqa: S102
             namespace)


def _commands(block):
    text = block.replace("\\\n", " ")
    for line in text.splitlines():
        line = line.split(" #", 1)[0].strip()
        for part in line.split("&&"):
            first = (part.split() or [""])[0]
            if first == "h2lmi" or first.endswith("/h2lmi"):
                yield shlex.split(part)[1:]


def _page_commands(page):
    return [argv for block in _blocks(page.read_text(), "bash", "")
            for argv in _commands(block)]


@pytest.mark.parametrize("page", [p for p in (README, *PAGES) if _page_commands(p)],
                         ids=_rel)
def test_shell_examples_are_valid_commands(page):
    """Every ``h2lmi ...`` line of a page's bash blocks parses with the
    command's own parser (a stale option fails here)."""
    parser = build_parser()
    for argv in _page_commands(page):
        try:
            parser.parse_args(argv)
        except SystemExit as exc:
            pytest.fail(f"{_rel(page)}: h2lmi {shlex.join(argv)} (exit {exc.code})")


_CITED = re.compile(r"benchmarks/[A-Za-z0-9_./-]*[A-Za-z0-9_]")
_MODULE = re.compile(r"benchmarks\.([a-z0-9_]+)")


def _cited_files():
    return [*sorted((ROOT / "h2lmi").rglob("*.py")), README, *PAGES]


def test_cited_benchmark_paths_exist():
    """A ``benchmarks/...`` path (a file, a directory or a saved run's stem)
    or ``benchmarks.MODULE`` cited from the library or the documents
    exists."""
    missing = []
    for f in _cited_files():
        text = f.read_text()
        for cited in sorted(set(_CITED.findall(text))):
            p = ROOT / cited
            if not (p.exists() or list(p.parent.glob(p.name + ".*"))):
                missing.append(f"{_rel(f)}: {cited}")
        for module in sorted(set(_MODULE.findall(text))):
            if not (ROOT / "benchmarks" / f"{module}.py").exists():
                missing.append(f"{_rel(f)}: benchmarks.{module}")
    assert missing == []


def test_readme_is_a_front_page():
    lines = README.read_text().splitlines()
    assert len(lines) <= 160
    first = "\n".join(lines[:40])
    assert "pip install ." in first and "python -m pytest" in first
    assert "```python" in first and "# h2lmi" in first


def test_docs_build_command_is_the_readme_one():
    text = README.read_text()
    assert "python -m sphinx -W --keep-going -b html docs docs/_build/html" in text
    assert os.path.isfile(DOCS / "conf.py")


# A measurement quoted in the library: a time ("4.3 s", "10-30 ms"), a
# speed ratio ("1.98x the time"), a run on named instances ("instance 33")
# or a before -> after pair. Rules in the library say what and why and
# point at the benchmark; the numbers live in benchmarks/README.md.
_QUOTED_RUN = re.compile(
    r"\b\d+(?:\.\d+)? (?:ms|s)\b|\b\d+(?:\.\d+)? ?x (?:faster|slower|the time)"
    r"|\binstances? \d+\b|\d ?-> ?\d|\b\d+ of (?:the )?\d+\b")


def _comments_and_docstrings(path):
    source = path.read_text()
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            yield tok.start[0], tok.string
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef
                      | ast.AsyncFunctionDef):
            doc = ast.get_docstring(node, clean=False)
            if doc:
                yield (node.body[0].lineno if node.body else 0), doc


def test_library_quotes_no_benchmark_runs():
    found = [f"{_rel(path)}:{line}: {m.group(0)!r}"
             for path in sorted((ROOT / "h2lmi").rglob("*.py"))
             for line, text in _comments_and_docstrings(path)
             for m in _QUOTED_RUN.finditer(text)]
    assert found == []


_FUNCTIONS = [n for n in PUBLIC if inspect.isfunction(getattr(h2lmi, n))]


@pytest.mark.parametrize("name", _FUNCTIONS)
def test_public_functions_document_parameters_returns_raises_and_an_example(name):
    """numpydoc sections of every public function (``help()`` at the prompt
    is what a user reads first); the examples run as doctests in .ci/run."""
    from numpydoc.docscrape import FunctionDoc
    doc = FunctionDoc(getattr(h2lmi, name))
    missing = [s for s in ("Parameters", "Returns", "Raises", "Examples")
               if not doc[s]]
    assert missing == []
    assert ">>>" in "\n".join(doc["Examples"])
