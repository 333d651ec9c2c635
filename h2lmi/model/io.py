"""Problem files (JSON and TOML, one schema) and the built-in examples.

Schema (JSON shown; TOML is the same tree, heterogeneous followers as an
array of tables ``[[followers]]``)::

    {"kind": "homogeneous", "name": "...", "description": "...",
     "agent": {"A": [[...]], "B": ..., "E": ..., "C1": ..., "D1": ...,
               "C2": ..., "D2": ...},
     "graph": GRAPH}

    {"kind": "heterogeneous", "name": "...",
     "leader": {"S": [[...]], "R": [[...]]},
     "followers": [{"A": ..., ...}, ...],
     "graph": GRAPH}

where ``GRAPH`` is one of

* ``{"laplacian": [[...]], "followers": M}`` -- the full ``N x N`` Laplacian;
* ``{"adjacency": [[...]], "followers": M}`` -- ``a_ij = 1`` when node i
  receives from node j;
* ``{"followers": M, "leaders": K, "edges": [[i, j], ...]}`` -- 1-based,
  followers first; follower-follower edges are undirected, leader-follower
  edges point from the leader to the follower whichever way they are
  written; ``[i, j, w]`` gives a weight;
* ``{"L1": [[...]], "L2": [[...]]}`` -- the Laplacian blocks (``L2``
  optional: H2 quantities need only ``L1``).

Any form may add ``"directed": true`` for a directed follower graph
(homogeneous problems): then edges ``[i, j]`` mean node i receives from node
j (between followers and from a leader alike), matrices are taken as given,
and every follower must be reachable from a leader along a directed path.

``"followers"`` may be omitted in the matrix forms: the trailing all-zero
rows are then the leaders (for heterogeneous problems it defaults to the
number of follower models).

MATLAB ``.mat`` files (v5-v7.2) hold the same tree as variables: ``kind``
and ``name`` as char arrays, ``agent`` / ``leader`` / ``graph`` /
``simulation`` as structs with the same field names, heterogeneous
``followers`` as a cell array of structs (or a struct array). For example::

    agent.A = [0 1; 0 0]; agent.B = [0; 1]; ...   % every field of "agent"
    graph.followers = 3; graph.leaders = 1; graph.edges = [1 2; 2 3; 4 1];
    kind = 'homogeneous';
    save('problem.mat', 'kind', 'agent', 'graph')

An optional ``"simulation"`` table gives a scenario for ``h2lmi simulate``:
``"followers"`` (``x_i(0)`` per follower), ``"leaders"`` (``x_l(0)``),
``"observer"`` (``w_i(0)``, default zero), ``"reference"`` (``v_i(0)`` of the
heterogeneous protocol), ``"E"`` (the scenario's disturbance matrix, one for
all or one per follower), ``"noise_amplitude"``, ``"t_final"`` and
``"sample_time"``.
"""

from __future__ import annotations

import json
import os
import re
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from .._json import dumps
from .._matlab import load_mat, save_mat
from ..errors import InputError, ParameterError, ProblemFileError
from .graph import Graph
from .problem import Agent, HeterogeneousProblem, HomogeneousProblem, Leader

__all__ = ["load_problem", "problem_from_dict", "save_problem", "problem_tree_from_mat",
           "graph_from_dict", "builtin_problem", "BUILTIN_PROBLEMS"]

#: Built-in problem names and the data files that define them.
BUILTIN_PROBLEMS = {
    "paper-homogeneous": "paper_homogeneous.json",
    "paper-heterogeneous": "paper_heterogeneous.json",
    "paper-directed": "paper_directed.json",
}

_AGENT_KEYS = ("A", "B", "E", "C1", "D1", "C2", "D2")
_TOP_KEYS = {
    "homogeneous": {"kind", "name", "description", "agent", "graph", "simulation"},
    "heterogeneous": {"kind", "name", "description", "leader", "followers",
                      "graph", "simulation"},
}


def _require_mapping(where, obj):
    if not isinstance(obj, dict):
        raise ProblemFileError(f"{where} must be a table/object, got "
                               f"{type(obj).__name__}")
    return obj


def _check_keys(where, obj, allowed, required=()):
    unknown = sorted(set(obj) - set(allowed))
    if unknown:
        raise ProblemFileError(f"{where}: unknown key(s) {', '.join(unknown)} "
                               f"(allowed: {', '.join(sorted(allowed))})")
    missing = [k for k in required if k not in obj]
    if missing:
        raise ProblemFileError(f"{where}: missing key(s) {', '.join(missing)}")


def _agent(where, obj):
    _require_mapping(where, obj)
    _check_keys(where, obj, _AGENT_KEYS, _AGENT_KEYS)
    return Agent(**{k: obj[k] for k in _AGENT_KEYS}, name=where)


def graph_from_dict(obj, *, n_followers=None):
    """Build a :class:`~h2lmi.model.graph.Graph` from its schema representation.

    Parameters
    ----------
    obj : dict
        One of the four graph forms (see the module docstring).
    n_followers : int, optional
        Number of followers implied by the rest of the problem
        (heterogeneous problems), checked against ``obj["followers"]``.
    """
    _require_mapping("graph", obj)
    forms = [k for k in ("laplacian", "adjacency", "edges", "L1") if k in obj]
    if len(forms) != 1:
        raise ProblemFileError("graph: give exactly one of 'laplacian', "
                               "'adjacency', 'edges' or 'L1'"
                               + (f" (found {', '.join(forms)})" if forms else ""))
    form = forms[0]
    M = obj.get("followers")
    if M is not None and n_followers is not None and M != n_followers:
        raise ProblemFileError(f"graph: 'followers' is {M} but the problem has "
                               f"{n_followers} follower models")
    if M is None:
        M = n_followers
    directed = obj.get("directed", False)
    if not isinstance(directed, bool):
        raise ProblemFileError(f"graph: 'directed' must be true or false, got "
                               f"{directed!r}")
    if form == "laplacian":
        _check_keys("graph", obj, {"laplacian", "followers", "directed"})
        return Graph.from_laplacian(obj["laplacian"], n_followers=M,
                                    directed=directed)
    if form == "adjacency":
        _check_keys("graph", obj, {"adjacency", "followers", "directed"})
        return Graph.from_adjacency(obj["adjacency"], n_followers=M,
                                    directed=directed)
    if form == "edges":
        _check_keys("graph", obj, {"edges", "followers", "leaders", "directed"},
                    ("edges", "leaders"))
        if M is None:
            raise ProblemFileError("graph: the edge form needs 'followers'")
        return Graph.from_edges(obj["edges"], M, obj["leaders"], base=1,
                                directed=directed)
    _check_keys("graph", obj, {"L1", "L2", "followers", "directed"})
    g = Graph.from_blocks(obj["L1"], obj.get("L2"), directed=directed)
    if M is not None and g.n_followers != M:
        raise ProblemFileError(f"graph: L1 is {g.n_followers} x "
                               f"{g.n_followers} but 'followers' is {M}")
    return g


def problem_from_dict(obj):
    """Build a validated problem from its schema representation.

    Parameters
    ----------
    obj : dict
        The problem file's tree (``kind``, ``agent`` or ``leader`` and
        ``followers``, ``graph``, optionally ``name`` and ``simulation``;
        the schema: the site's "Problem files" page).

    Returns
    -------
    HomogeneousProblem or HeterogeneousProblem

    Raises
    ------
    ProblemFileError
        Schema violations (unknown or missing keys, wrong kinds).
    InputError
        Any validation error of the data itself (shapes, assumptions, graph).

    Examples
    --------
    >>> import h2lmi
    >>> p = h2lmi.problem_from_dict({
    ...     "kind": "homogeneous",
    ...     "agent": {"A": [[0, 1], [0, 0]], "B": [[0], [1]], "E": [[0, 0], [1, 0]],
    ...               "C1": [[1, 0]], "D1": [[0, 0.1]], "C2": [[1, 0], [0, 0]],
    ...               "D2": [[0], [1]]},
    ...     "graph": {"followers": 2, "leaders": 1, "edges": [[1, 2], [3, 1]]}})
    >>> p.kind, p.graph.n_followers, p.agent.n
    ('homogeneous', 2, 2)
    """
    _require_mapping("problem", obj)
    kind = obj.get("kind")
    if not isinstance(kind, str) or kind not in _TOP_KEYS:
        raise ProblemFileError(f"'kind' must be 'homogeneous' or "
                               f"'heterogeneous', got {kind!r}")
    req = ("agent", "graph") if kind == "homogeneous" else ("leader", "followers",
                                                             "graph")
    _check_keys("problem", obj, _TOP_KEYS[kind], req)
    name = obj.get("name", "")
    if not isinstance(name, str):
        raise ProblemFileError("'name' must be a string")
    scenario = None
    if "simulation" in obj:
        from .scenario import Scenario
        scenario = Scenario.from_dict(_require_mapping("simulation", obj["simulation"]))
    if kind == "homogeneous":
        agent = _agent("agent", obj["agent"])
        return HomogeneousProblem(agent, graph_from_dict(obj["graph"]), name=name,
                                  scenario=scenario)
    lead = _require_mapping("leader", obj["leader"])
    _check_keys("leader", lead, {"S", "R"}, ("S", "R"))
    leader = Leader(lead["S"], lead["R"])
    fl = obj["followers"]
    if not isinstance(fl, list) or not fl:
        raise ProblemFileError("'followers' must be a non-empty list of agent "
                               "tables")
    followers = tuple(_agent(f"follower {i + 1}", f) for i, f in enumerate(fl))
    graph = graph_from_dict(obj["graph"], n_followers=len(followers))
    return HeterogeneousProblem(leader, followers, graph, name=name,
                                scenario=scenario)


def load_problem(source):
    """Load a problem from a JSON/TOML file, a built-in name or a dict.

    Parameters
    ----------
    source : str, Path or dict
        A path ending in ``.json``, ``.toml`` or ``.mat``, one of
        :data:`BUILTIN_PROBLEMS` (``"paper-homogeneous"``,
        ``"paper-heterogeneous"``, ``"paper-directed"``), or an already
        parsed dict.

    Returns
    -------
    HomogeneousProblem or HeterogeneousProblem

    Raises
    ------
    ProblemFileError
        Unreadable file, syntax errors, unknown extension, schema errors.
    InputError
        Invalid data in a well-formed file.
    ParameterError
        ``source`` is neither a path, a built-in name nor a dict.

    Examples
    --------
    >>> import h2lmi
    >>> p = h2lmi.load_problem("paper-heterogeneous")
    >>> p.kind, p.graph.n_followers
    ('heterogeneous', 6)
    """
    if isinstance(source, dict):
        return problem_from_dict(source)
    if not isinstance(source, (str, os.PathLike)):
        raise ParameterError(f"load_problem needs a path, a built-in name "
                             f"({', '.join(BUILTIN_PROBLEMS)}) or a dict, got "
                             f"{type(source).__name__}")
    if isinstance(source, str) and source in BUILTIN_PROBLEMS:
        return builtin_problem(source)
    path = Path(source)
    suffix = path.suffix.lower()
    if suffix not in (".json", ".toml", ".mat"):
        raise ProblemFileError(f"{path}: unknown problem file type (use .json, "
                               f".toml or .mat, or one of "
                               f"{', '.join(BUILTIN_PROBLEMS)})")
    data = read_capped(path, "problem file")
    if suffix == ".mat":
        parsed = problem_tree_from_mat(load_mat(path, data), str(path))
    else:
        parsed = parse_document(data, suffix, str(path))
    try:
        return problem_from_dict(parsed)
    except InputError as exc:
        exc.args = (f"{path}: {exc}",)  # keep the specific type, add the file
        raise


#: Largest problem, spec or gains file read (a 10^6-follower edge list in
#: JSON is about 40 MB).
MAX_FILE_BYTES = 256 * 2**20
#: Deepest nesting of arrays / tables accepted in a file (a problem file
#: needs 4: document, agent, matrix, row).
MAX_NESTING = 64


def read_capped(path, what="file", limit=MAX_FILE_BYTES):
    """The bytes of ``path``, refusing more than ``limit`` (reads at most
    ``limit + 1`` bytes, so a device such as ``/dev/urandom`` or a FIFO
    cannot make it run forever or exhaust memory).

    Raises
    ------
    ProblemFileError
        Unreadable, not a regular file, or too large.
    """
    path = Path(path)
    try:
        if path.exists() and not path.is_file():
            raise ProblemFileError(f"{what} {path} is not a regular file")
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise ProblemFileError(f"cannot read {path} ({what}): "
                               f"{exc.strerror or exc}") from None
    if len(data) > limit:
        raise ProblemFileError(f"{what} {path} is larger than {limit // 2**20} MiB")
    return data


def _nesting(data):
    """Deepest bracket nesting of JSON/TOML text, ignoring strings (a cheap
    scan, so a deep document is refused before a recursive parser overflows
    the stack)."""
    text = data.decode("utf-8", errors="replace") if isinstance(data, bytes) else data
    text = re.sub(r'"(?:[^"\\\n]|\\.)*"' + r"|'[^'\n]*'", "", text)
    b = np.frombuffer(text.encode("utf-8"), dtype=np.uint8)
    step = (np.isin(b, (ord("["), ord("{"))).astype(np.int64)
            - np.isin(b, (ord("]"), ord("}"))))
    return int(np.cumsum(step).max(initial=0))


def parse_document(data, suffix, where):
    """Parse JSON (``suffix == ".json"``) or TOML bytes.

    Raises
    ------
    ProblemFileError
        Syntax errors (with line and column), not UTF-8, nested deeper than
        :data:`MAX_NESTING`.
    """
    if _nesting(data) > MAX_NESTING:
        raise ProblemFileError(f"{where}: nested deeper than {MAX_NESTING} levels")
    try:
        if suffix == ".json":
            return json.loads(data)
        return tomllib.loads(data.decode("utf-8"))
    except json.JSONDecodeError as exc:
        raise ProblemFileError(f"{where}: invalid JSON at line {exc.lineno}, "
                               f"column {exc.colno}: {exc.msg}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ProblemFileError(f"{where}: invalid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ProblemFileError(f"{where}: not UTF-8 text") from None
    except RecursionError:
        raise ProblemFileError(f"{where}: nested too deeply") from None



def builtin_problem(name):
    """One of the built-in problems (the paper's Section 5 examples).

    Parameters
    ----------
    name : {"paper-homogeneous", "paper-heterogeneous", "paper-directed"}
        ``"paper-directed"``: the homogeneous example on its graph made
        directed (docs/theory.md section 11).

    Returns
    -------
    HomogeneousProblem or HeterogeneousProblem

    Raises
    ------
    ProblemFileError
        An unknown name (the message lists the known ones).

    Examples
    --------
    >>> import h2lmi
    >>> p = h2lmi.builtin_problem("paper-homogeneous")
    >>> p.name, p.agent.n, p.graph.n_followers, p.graph.n_leaders
    ('paper-homogeneous', 3, 6, 3)
    """
    try:
        fname = BUILTIN_PROBLEMS[name]
    except KeyError:
        raise ProblemFileError(f"unknown built-in problem {name!r} (known: "
                               f"{', '.join(BUILTIN_PROBLEMS)})") from None
    data = resources.files("h2lmi.data").joinpath(fname).read_bytes()
    return problem_from_dict(parse_document(data, Path(fname).suffix, fname))


def save_problem(problem, path):
    """Write ``problem`` as a JSON or MATLAB (``.mat``) problem file (graph in
    edge form when the leader block is known).

    Parameters
    ----------
    problem : HomogeneousProblem or HeterogeneousProblem
    path : str or Path
        Ending in ``.json`` or ``.mat`` (MATLAB v5: ``load`` reads it).

    Returns
    -------
    None

    Raises
    ------
    ProblemFileError
        Another file type.

    Examples
    --------
    >>> import os, tempfile, h2lmi
    >>> p = h2lmi.builtin_problem("paper-homogeneous")
    >>> path = os.path.join(tempfile.mkdtemp(), "p.json")
    >>> h2lmi.save_problem(p, path)
    >>> h2lmi.load_problem(path).graph.n_followers
    6
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".mat":
        save_mat(path, problem.to_dict())
        return
    if suffix != ".json":
        raise ProblemFileError(f"{path}: problems are written as .json or .mat")
    path.write_text(dumps(problem.to_dict()) + "\n")


_MAT_STRINGS = ("kind", "name", "description")
_MAT_COUNTS = ("followers", "leaders")
_MAT_SCALARS = ("noise_amplitude", "t_final", "sample_time")


def _not_numbers(value):
    """A MATLAB value that is not numeric: text, a logical, a struct or cell
    of them (the schema never turns those into numbers)."""
    if isinstance(value, list):
        return any(_not_numbers(v) for v in value)
    return (isinstance(value, (str, bool, dict))
            or (isinstance(value, np.ndarray) and value.dtype.kind not in "iuf"))


def _mat_number(where, value, integer):
    x = None
    if not _not_numbers(value) and not isinstance(value, list):
        arr = np.asarray(value, dtype=float)
        x = float(arr.ravel()[0]) if arr.size == 1 else None
    if x is None or not np.isfinite(x) or (integer and x != round(x)):
        raise ProblemFileError(f"{where} must be one "
                               f"{'integer' if integer else 'number'}")
    return int(x) if integer else x


def _mat_numeric(where, value, *, cell_vectors):
    """A numeric MATLAB value in schema form: a matrix as nested lists, or a
    cell array as a list of matrices (``cell_vectors=False``: per-follower
    ``E``) or of vectors (``True``: initial states, one per agent)."""
    as_2d = lambda v: np.atleast_2d(np.asarray(v, dtype=float))  # noqa: E731
    if _not_numbers(value):
        raise ProblemFileError(f"{where} must be numeric (not text or a MATLAB "
                               f"logical)")
    try:
        if isinstance(value, list):
            return [np.ravel(as_2d(v)).tolist() if cell_vectors else as_2d(v).tolist()
                    for v in value]
        return as_2d(value).tolist()
    except (TypeError, ValueError):
        raise ProblemFileError(f"{where} must be numeric") from None


def problem_tree_from_mat(tree, where="mat file"):
    """The schema tree of a problem from the variables of a ``.mat`` file
    (``h2lmi._matlab.load_mat``): counts and scalars become numbers,
    char arrays strings, a single follower struct a one-element list.

    Raises
    ------
    ProblemFileError
        A variable of the wrong MATLAB type.
    """
    out = dict(tree)
    for k in _MAT_STRINGS:
        if k in out and not isinstance(out[k], str):
            raise ProblemFileError(f"{where}: '{k}' must be a char array")
    graph = out.get("graph")
    if isinstance(graph, dict):
        graph = dict(graph)
        for k in _MAT_COUNTS:
            if k in graph:
                graph[k] = _mat_number(f"{where}: graph.{k}", graph[k], True)
        out["graph"] = graph
    if isinstance(out.get("followers"), dict):
        out["followers"] = [out["followers"]]
    sim = out.get("simulation")
    if isinstance(sim, dict):
        sim = dict(sim)
        for k, v in sim.items():
            here = f"{where}: simulation.{k}"
            if k in _MAT_SCALARS:
                sim[k] = _mat_number(here, v, False)
            else:
                sim[k] = _mat_numeric(here, v, cell_vectors=k != "E")
        out["simulation"] = sim
    return out
