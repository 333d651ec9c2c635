"""MATLAB problem files: the variables of a ``.mat`` file as the problem tree of the
JSON / TOML schema (counts and scalars as numbers, cell arrays and struct
arrays as lists, char arrays as strings)."""

from __future__ import annotations

import numpy as np

from ..errors import ProblemFileError

__all__ = ["problem_tree_from_mat"]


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
