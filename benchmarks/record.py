"""Saving a benchmark run: the printed table and the rows, side by side.

``Recorder(stem)`` is an ``out`` callable for the benchmarks' ``run``
functions: it prints and keeps every line; :meth:`Recorder.save` writes
``STEM.txt`` (the lines, with the machine noted) and ``STEM.json`` (the
rows), which ``python -m benchmarks.plots`` turns into figures.
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path

import numpy as np

__all__ = ["Recorder", "machine"]


def machine():
    """One line describing this machine and the numerical stack."""
    import scipy
    return (f"{os.cpu_count()} cores, {platform.processor() or platform.machine()}, "
            f"Python {platform.python_version()}, numpy {np.__version__}, "
            f"scipy {scipy.__version__}")


def _plain(x):
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


class Recorder:
    """Print and keep lines; save them with the rows."""

    def __init__(self, stem=None):
        self.stem = None if stem is None else Path(stem)
        self.lines = [f"# machine: {machine()}"]
        print(self.lines[0])

    def __call__(self, line=""):
        print(line, flush=True)
        self.lines.append(str(line))

    def save(self, **tables):
        """Write ``STEM.txt`` and ``STEM.json`` (``tables``: name -> rows)."""
        if self.stem is None:
            return
        self.stem.parent.mkdir(parents=True, exist_ok=True)
        self.stem.with_suffix(".txt").write_text("\n".join(self.lines) + "\n")
        doc = {"machine": machine(), **{k: _plain(v) for k, v in tables.items()}}
        self.stem.with_suffix(".json").write_text(json.dumps(doc, indent=1) + "\n")
