"""Sweep specifications: which random instances, which methods.

A spec is a TOML (or JSON) file, for example::

    [sweep]
    name = "families"
    seed = 2026
    instances = 200
    kind = "homogeneous"            # or "heterogeneous"
    methods = ["riccati", "lmi", "certified", "descent"]   # default: all

    [instance]                      # options of h2lmi.generate
    n = {min = 2, max = 4}          # an integer range, drawn per instance
    m = 1
    r = 1
    followers = {min = 4, max = 12}
    leaders = {min = 1, max = 3}
    family = ["tree", "ring", "grid", "erdos-renyi", "star"]   # a choice
    scale = 1.0

    [options.descent]               # keyword options of a method
    maxiter = 200

A scalar is used as is, ``{min, max}`` is a uniform integer (or, with float
bounds, real) range, and a list is a uniform choice. Instance ``i`` is
drawn from ``numpy.random.SeedSequence([seed, i])``, so it is the same on
every machine and independent of the other instances and of the executor.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np

from ..errors import InputError, ParameterError, ProblemFileError
from ..methods.registry import available_methods, get_method
from ..model import generate
from ..model.documents import parse_document, read_capped
from ..model.generate import GRAPH_FAMILIES, SWEEP_FAMILIES

__all__ = ["SweepSpec", "load_spec", "spec_from_dict", "Instance",
           "HOMOGENEOUS_KEYS", "HETEROGENEOUS_KEYS"]

#: Instance options of homogeneous sweeps and their defaults.
HOMOGENEOUS_KEYS = {"n": 3, "m": 1, "r": 1, "p_state": 1, "followers": 6,
                    "leaders": 2, "family": "tree", "extra_edges": 0.3,
                    "scale": 1.0, "general_weights": True}
#: Instance options of heterogeneous sweeps and their defaults (follower
#: ``i`` has ``n``, ``m``, ``r`` drawn separately when they are ranges).
HETEROGENEOUS_KEYS = {"n": 3, "m": 1, "r": 1, "leader_dim": 2, "p": 2,
                      "followers": 4, "leaders": 2, "family": "tree",
                      "extra_edges": 0.3, "scale": 1.0, "general_weights": True}
_PER_FOLLOWER = ("n", "m", "r")
#: Allowed ranges of the numeric instance options (inclusive): sizes a
#: 2-core machine can hold (10^6 followers as in benchmarks/graph_bounds.py,
#: agents up to n = 100), probabilities in [0, 1], positive finite scales.
_LIMITS = {"n": (1, 100), "m": (1, 100), "r": (1, 100), "p_state": (1, 100),
           "leader_dim": (1, 100), "p": (1, 100), "followers": (1, 10**6),
           "leaders": (1, 10**4), "extra_edges": (0.0, 1.0),
           "scale": (1e-300, 1e300)}
#: Most instances a spec may ask for.
MAX_INSTANCES = 10**7


def _frozen(d):
    return MappingProxyType({k: (_frozen(v) if isinstance(v, dict) else
                                 tuple(v) if isinstance(v, list) else v)
                             for k, v in d.items()})


def _thaw(v):
    if isinstance(v, MappingProxyType | dict):
        return {k: _thaw(x) for k, x in v.items()}
    if isinstance(v, tuple):
        return [_thaw(x) for x in v]
    return v


@dataclass(frozen=True)
class Instance:
    """One generated instance: its index, the drawn parameters and the
    problem (or the error that prevented drawing it)."""

    index: int
    params: object
    problem: object = None
    error: str = ""


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep specification (see the module docstring).

    Attributes
    ----------
    name : str
    seed : int
    instances : int
    kind : {"homogeneous", "heterogeneous"}
    methods : tuple of str
    instance : Mapping
        Generator options (scalars, ranges ``{"min", "max"}``, choices).
    options : Mapping[str, Mapping]
        Keyword options per method.
    certificates : bool
        Add each homogeneous design's a-priori and a-posteriori bounds to
        its row (``[sweep] certificates = false`` skips them).
    """

    name: str
    seed: int
    instances: int
    kind: str
    methods: tuple
    instance: object = field(default_factory=dict)
    options: object = field(default_factory=dict)
    certificates: bool = True

    def __post_init__(self):
        object.__setattr__(self, "instance", _frozen(dict(self.instance)))
        object.__setattr__(self, "options", _frozen(dict(self.options)))

    def to_dict(self):
        """The spec as plain data (what :func:`spec_from_dict` reads)."""
        return {"sweep": {"name": self.name, "seed": self.seed,
                          "instances": self.instances, "kind": self.kind,
                          "methods": list(self.methods),
                          "certificates": self.certificates},
                "instance": _thaw(self.instance), "options": _thaw(self.options)}

    @property
    def fingerprint(self):
        """A short hash of everything that determines the rows (stored in
        every row, so a results file is never resumed with another spec).

        The name and the instance count are left out: instance ``i`` does
        not depend on them, so a sweep can be renamed or extended."""
        d = self.to_dict()
        del d["sweep"]["name"], d["sweep"]["instances"]
        blob = json.dumps(d, sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:12]

    def draw_params(self, index):
        """The generator parameters of instance ``index`` (and the rng that
        then draws the matrices)."""
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, index]))
        params = {}
        for key, value in self.instance.items():
            if self.kind == "heterogeneous" and key in _PER_FOLLOWER:
                continue
            params[key] = _draw(rng, value)
        if self.kind == "heterogeneous":
            M = int(params["followers"])
            dims = [tuple(int(_draw(rng, self.instance[k])) for k in _PER_FOLLOWER)
                    for _ in range(M)]
            params["dims"] = dims
        return params, rng

    def instance_at(self, index):
        """Generate instance ``index``; an instance the generator cannot
        draw is returned with its error text instead of a problem."""

        params, rng = self.draw_params(index)
        kw = dict(params)
        if self.kind == "heterogeneous":
            kw["graph_options"] = {"extra_edges": kw.pop("extra_edges")}
        try:
            if self.kind == "homogeneous":
                problem = generate.random_homogeneous(rng, **kw)
            else:
                problem = generate.random_heterogeneous(rng, **kw)
        except InputError as exc:
            return Instance(index, _frozen(params), None,
                            f"{type(exc).__name__}: {exc}")
        return Instance(index, _frozen(params), problem)


def _draw(rng, value):
    if isinstance(value, MappingProxyType):
        lo, hi = value["min"], value["max"]
        if isinstance(lo, int) and isinstance(hi, int):
            return int(rng.integers(lo, hi + 1))
        return float(rng.uniform(lo, hi))
    if isinstance(value, tuple):
        v = value[int(rng.integers(0, len(value)))]
        return _thaw(v)
    return value


def _check_value(key, value, default):
    where = f"[instance] {key}"
    if isinstance(value, dict):
        if set(value) != {"min", "max"}:
            raise ParameterError(f"{where}: a range needs exactly the keys min "
                                 f"and max, got {sorted(value)}")
        lo, hi = value["min"], value["max"]
        if not all(isinstance(v, int | float) and not isinstance(v, bool)
                   for v in (lo, hi)) or lo > hi:
            raise ParameterError(f"{where}: need numbers min <= max, got "
                                 f"{lo!r}, {hi!r}")
        if isinstance(default, int) and not isinstance(default, bool) and not (
                isinstance(lo, int) and isinstance(hi, int)):
            raise ParameterError(f"{where}: an integer option needs integer "
                                 f"bounds, got {lo!r}, {hi!r}")
        _check_value(key, lo, default)
        _check_value(key, hi, default)
        return
    if isinstance(value, list):
        if not value:
            raise ParameterError(f"{where}: an empty list of choices")
        for v in value:
            _check_value(key, v, default)
        return
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(default, float):
        ok = isinstance(value, int | float) and not isinstance(value, bool)
    else:
        ok = isinstance(value, str)
    if not ok:
        raise ParameterError(f"{where}: expected {type(default).__name__}, got "
                             f"{value!r}")
    if key in _LIMITS:
        lo, hi = _LIMITS[key]
        if not (math.isfinite(value) and lo <= value <= hi):
            raise ParameterError(f"{where}: must be in [{lo:g}, {hi:g}], got "
                                 f"{value!r}")
    if key == "family":
        if value not in SWEEP_FAMILIES:
            raise ParameterError(f"{where}: unknown graph family {value!r} "
                                 f"(choose from {', '.join(SWEEP_FAMILIES)})")


def _check_family_kind(where, kind, family):
    """Directed graph families make homogeneous problems only (the
    heterogeneous theory needs an undirected follower graph)."""
    choices = family if isinstance(family, list) else [family]
    directed = [f for f in choices if f is not None and f not in GRAPH_FAMILIES]
    if kind == "heterogeneous" and directed:
        raise ParameterError(f"{where}: [instance] family {directed[0]!r} is a "
                             f"directed graph family, which only homogeneous "
                             f"sweeps take (heterogeneous problems need an "
                             f"undirected graph: {', '.join(GRAPH_FAMILIES)})")


def _check_option_types(where, method, function, options):
    """A method option must have the type of its default (an integer where
    the default is an integer, a finite number where it is a float, ...),
    and not be negative where the default is a number >= 0 (counts, seeds,
    tolerances, caps, regularisations: no method takes a negative one), so a
    bad value is refused before any instance runs, not once per instance."""
    defaults = {k: p.default for k, p in inspect.signature(function).parameters.items()
                if p.default is not inspect.Parameter.empty}
    for k, v in options.items():
        d = defaults.get(k)
        if d is None:
            continue
        if isinstance(d, bool):
            ok = isinstance(v, bool)
        elif isinstance(d, int):
            ok = isinstance(v, int) and not isinstance(v, bool)
        elif isinstance(d, float):
            ok = (isinstance(v, int | float) and not isinstance(v, bool)
                  and math.isfinite(v))
        elif isinstance(d, str):
            ok = isinstance(v, str)
        else:
            ok = True
        if not ok:
            want = ("true or false" if isinstance(d, bool) else "an integer"
                    if isinstance(d, int) else "a finite number"
                    if isinstance(d, float) else "a string")
            raise ParameterError(f"{where}: [options.{method}] {k} must be "
                                 f"{want} like its default {d!r}, got {v!r}")
        if isinstance(d, int | float) and not isinstance(d, bool) and d >= 0 \
                and v < 0:
            raise ParameterError(f"{where}: [options.{method}] {k} must be >= 0 "
                                 f"like its default {d!r}, got {v!r}")


def _sweep_table(where, data):
    """The validated ``[sweep]`` table and the problem kind."""
    sw = data.get("sweep", {})
    allowed = {"name", "seed", "instances", "kind", "methods", "certificates"}
    if not isinstance(sw, dict) or set(sw) - allowed:
        raise ParameterError(f"{where}: [sweep] takes {', '.join(sorted(allowed))}"
                             + (f", not {', '.join(sorted(set(sw) - allowed))}"
                                if isinstance(sw, dict) else ""))
    kind = sw.get("kind", "homogeneous")
    if kind not in ("homogeneous", "heterogeneous"):
        raise ParameterError(f"{where}: kind must be homogeneous or "
                             f"heterogeneous, got {kind!r}")
    for key in ("seed", "instances"):
        v = sw.get(key, 0 if key == "seed" else None)
        top = MAX_INSTANCES if key == "instances" else 2**63 - 1
        if not isinstance(v, int) or isinstance(v, bool) or not (
                1 if key == "instances" else 0) <= v <= top:
            raise ParameterError(f"{where}: [sweep] {key} must be an integer in "
                                 f"{'1' if key == 'instances' else '0'}..{top}, "
                                 f"got {v!r}")
    certs = sw.get("certificates", True)
    if not isinstance(certs, bool):
        raise ParameterError(f"{where}: [sweep] certificates must be true or "
                             f"false, got {certs!r}")
    return sw, kind


def _sweep_methods(where, sw, kind):
    """The ``methods`` of ``[sweep]`` (default: every method for ``kind``)."""
    methods = sw.get("methods", list(available_methods(kind)))
    if isinstance(methods, str):
        methods = [methods]
    if not methods or len(set(methods)) != len(methods):
        raise ParameterError(f"{where}: methods must be a non-empty list without "
                             f"repeats")
    for m in methods:
        get_method(m, kind)
    return tuple(methods)


def _instance_table(where, data, kind):
    """The ``[instance]`` options over their defaults for ``kind``."""
    defaults = HOMOGENEOUS_KEYS if kind == "homogeneous" else HETEROGENEOUS_KEYS
    inst = data.get("instance", {})
    if not isinstance(inst, dict):
        raise ParameterError(f"{where}: [instance] must be a table")
    bad = sorted(set(inst) - set(defaults))
    if bad:
        raise ParameterError(f"{where}: [instance] does not take "
                             f"{', '.join(bad)} for {kind} sweeps (it takes "
                             f"{', '.join(defaults)})")
    for key, value in inst.items():
        _check_value(key, value, defaults[key])
    _check_family_kind(where, kind, inst.get("family"))
    return {**defaults, **inst}


def _options_tables(where, data, methods, kind):
    """The ``[options.METHOD]`` tables, each checked against its method."""
    opts = data.get("options", {})
    if not isinstance(opts, dict):
        raise ParameterError(f"{where}: [options] must be a table of tables")
    for m, o in opts.items():
        if m not in methods:
            raise ParameterError(f"{where}: [options.{m}] names a method that "
                                 f"is not in the sweep")
        if not isinstance(o, dict):
            raise ParameterError(f"{where}: [options.{m}] must be a table")
        allowed = get_method(m, kind).options(kind)
        extra = sorted(set(o) - set(allowed))
        if extra:
            raise ParameterError(f"{where}: method {m!r} does not take "
                                 f"{', '.join(extra)} (it takes "
                                 f"{', '.join(allowed) or 'none'})")
        _check_option_types(where, m, get_method(m, kind).function(kind), o)
    return opts


def spec_from_dict(data, *, where="spec"):
    """Validate a parsed spec (see the module docstring).

    Raises
    ------
    ParameterError
        Unknown keys, wrong types, unknown methods or method options.
    """
    if not isinstance(data, dict):
        raise ParameterError(f"{where}: a spec is a table")
    unknown = sorted(set(data) - {"sweep", "instance", "options"})
    if unknown:
        raise ParameterError(f"{where}: unknown section(s) {', '.join(unknown)} "
                             f"(allowed: sweep, instance, options)")
    sw, kind = _sweep_table(where, data)
    methods = _sweep_methods(where, sw, kind)
    instance = _instance_table(where, data, kind)
    opts = _options_tables(where, data, methods, kind)
    return SweepSpec(str(sw.get("name", "sweep")), int(sw.get("seed", 0)),
                     int(sw["instances"]), kind, methods, instance, opts,
                     sw.get("certificates", True))


def load_spec(path):
    """Read and validate a sweep spec file (``.toml`` or ``.json``).

    Parameters
    ----------
    path : str or Path
        The spec (its keys: the site's "Batch sweeps" page).

    Returns
    -------
    SweepSpec

    Raises
    ------
    ProblemFileError
        Unreadable file or syntax error.
    ParameterError
        Invalid content.

    Examples
    --------
    >>> import os, tempfile, h2lmi
    >>> path = os.path.join(tempfile.mkdtemp(), "spec.toml")
    >>> with open(path, "w") as f:
    ...     _ = f.write('[sweep]\\nname = "tiny"\\ninstances = 3\\n'
    ...                 'methods = ["riccati", "descent"]\\n')
    >>> spec = h2lmi.load_spec(path)
    >>> spec.instances, spec.methods
    (3, ('riccati', 'descent'))
    """

    path = Path(path)
    raw = read_capped(path, "spec file")
    data = parse_document(raw, ".json" if path.suffix.lower() == ".json"
                          else ".toml", str(path))
    if not isinstance(data, dict):
        raise ProblemFileError(f"{path}: a spec must be a table / object")
    return spec_from_dict(data, where=str(path))
