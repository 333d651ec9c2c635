"""Sphinx configuration of h2lmi's documentation site.

Build (offline, warnings are errors): ``python -m sphinx -W --keep-going -b
html docs docs/_build/html``. The notebooks are rendered from their committed
form (without outputs) and not executed here: ``tests/test_notebooks.py``
runs them.
"""

import shutil
import sys
from pathlib import Path

import h2lmi

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE / "_ext"))

project = "h2lmi"
author = "the h2lmi developers"
copyright = "2026, the h2lmi developers"
release = version = h2lmi.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
    "myst_nb",
    "sphinxarg.ext",
]

# The notebooks live in notebooks/ (tests execute them there); the site
# renders copies, refreshed on every build.
_NOTEBOOKS = HERE / "notebooks"
_NOTEBOOKS.mkdir(exist_ok=True)
for _nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
    shutil.copyfile(_nb, _NOTEBOOKS / _nb.name)

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "README.md"]
root_doc = "index"
smartquotes = False          # options keep their two hyphens
highlight_language = "none"

nb_execution_mode = "off"
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

autosummary_generate = True
autodoc_typehints = "none"
autodoc_default_options = {"members": True, "inherited-members": False}
numpydoc_show_class_members = False
numpydoc_xref_param_type = False

# nitpicky on h2lmi's own references; other projects' names are not
# resolved (no intersphinx: the build is offline).
nitpicky = True
nitpick_ignore_regex = [(r"py:.*", r"(?!h2lmi\b).*")]

html_theme = "furo"
html_title = f"h2lmi {release}"
html_static_path = ["_static"]
templates_path = ["_templates"]

# Module pages leave out the public names: the API reference documents them.
autosummary_context = {"public": [n for n in h2lmi.__all__ if n != "errors"]}


def _public_alias(app, env, node, contnode):
    """Resolve ``h2lmi.<module>.<name>[.<member>]`` of a public name to
    ``h2lmi.<name>[.<member>]``, where the API reference documents it."""
    target = node.get("reftarget", "")
    if node.get("refdomain") != "py" or not target.startswith("h2lmi."):
        return None
    parts = target.split(".")[1:]
    public = [i for i, p in enumerate(parts) if p in autosummary_context["public"]]
    if not public or public[0] == 0:
        return None
    domain = env.get_domain("py")
    return domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"],
                               "h2lmi." + ".".join(parts[public[0]:]), node,
                               contnode)


def setup(app):
    app.connect("missing-reference", _public_alias)
