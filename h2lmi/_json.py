"""JSON conversion of results and readable JSON text (one matrix row per line)."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping

import numpy as np

__all__ = ["jsonable", "dumps"]


def jsonable(obj):
    """Recursively convert numpy data to JSON types; non-finite -> None;
    dataclass records -> dicts of their public fields."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: jsonable(getattr(obj, f.name))
                for f in dataclasses.fields(obj) if not f.name.startswith("_")}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if np.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def dumps(obj, indent=0):
    """JSON text with matrices written one row per line (readable files)."""
    pad = " " * indent
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        items = [f'{pad}  {json.dumps(k)}: {dumps(v, indent + 2).lstrip()}'
                 for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + f"\n{pad}}}"
    if isinstance(obj, list) and obj and all(isinstance(r, list) for r in obj) \
            and all(not isinstance(x, (list, dict)) for r in obj for x in r):
        rows = [json.dumps(r) for r in obj]
        if sum(len(r) for r in rows) < 70:
            return "[" + ", ".join(rows) + "]"
        return "[\n" + ",\n".join(f"{pad}  {r}" for r in rows) + f"\n{pad}]"
    if isinstance(obj, list) and any(isinstance(x, dict) for x in obj):
        return "[\n" + ",\n".join(pad + "  " + dumps(x, indent + 2).lstrip()
                                   for x in obj) + f"\n{pad}]"
    return json.dumps(obj)
