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

import os
from importlib import resources
from pathlib import Path

from .._json import dumps
from .._matlab import load_mat, save_mat
from ..errors import InputError, ParameterError, ProblemFileError
from .documents import parse_document, read_capped
from .graph import Graph
from .mat_tree import problem_tree_from_mat
from .problem import Agent, HeterogeneousProblem, HomogeneousProblem, Leader
from .scenario import Scenario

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
