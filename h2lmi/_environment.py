"""The numerical environment a result was computed in.

Researchers rerun published tables on other computers, and OpenBLAS's
kernels (picked by CPU) round differently, so results record where they
were computed: the versions of the numerical stack and the BLAS library
with its core type (through threadpoolctl when it is installed, else
"unknown").
"""

from __future__ import annotations

import os
import platform
from importlib import metadata

__all__ = ["environment", "environment_key", "environment_text"]

#: Distributions whose versions decide h2lmi's numbers.
PACKAGES = ("h2lmi", "numpy", "scipy", "cvxpy", "clarabel", "control")


def _version(name):
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _blas():
    """Per BLAS library of numpy and of scipy (their wheels bundle one each;
    a system build's shared BLAS is listed under its library's name), sorted
    by owner: ``{"owner", "library", "version", "core",
    "threads"}``; ``None`` without threadpoolctl."""
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return None
    out = []
    for info in threadpool_info():
        if info.get("user_api") != "blas":
            continue
        path = str(info.get("filepath", ""))
        owner = next((p for p in ("numpy", "scipy") if f"{p}.libs" in path
                      or f"{p}/.dylibs" in path), None)
        out.append({"owner": owner or info.get("internal_api"),
                    "library": info.get("internal_api"),
                    "version": info.get("version"), "core": info.get("architecture"),
                    "threads": info.get("num_threads"), "bundled": owner is not None})
    # where numpy and scipy bundle their own BLAS, another package's (SCS
    # bundles one too) is loaded or not depending on what ran before: it
    # would make one environment look like two
    if any(d["bundled"] for d in out):
        out = [d for d in out if d["bundled"]]
    for d in out:
        del d["bundled"]
    return sorted(out, key=lambda d: (str(d["owner"]), str(d["version"])))


def environment():
    """A JSON-ready dict: Python, machine, the numerical packages' versions,
    the BLAS libraries (owner, library, version, core type, threads) and
    ``OPENBLAS_CORETYPE`` where it is set."""
    env = {"python": platform.python_version(), "machine": platform.machine()}
    env.update({name: _version(name) for name in PACKAGES})
    env["blas"] = _blas()
    env["openblas_coretype"] = os.environ.get("OPENBLAS_CORETYPE")
    return env


def environment_key(env=None):
    """One line that differs exactly where the numbers may: the numerical
    packages and the BLAS with its core type (not h2lmi's own version, not
    the thread count)."""
    env = environment() if env is None else env
    parts = [f"{name} {env.get(name)}" for name in PACKAGES[1:]]
    blas = env.get("blas")
    parts += ([f"{b['owner']}'s {b['library']} {b['version']} {b['core']}"
               for b in blas] if blas else ["BLAS unknown"])
    return ", ".join(parts)


def environment_text(env=None):
    """The environment as lines for a terminal."""
    env = environment() if env is None else env
    lines = [f"h2lmi {env.get('h2lmi')}",
             f"Python {env['python']} on {env['machine']}"]
    lines += [f"{name} {env.get(name) or 'not installed'}" for name in PACKAGES[1:]]
    for b in env.get("blas") or ():
        lines.append(f"BLAS ({b['owner']}): {b['library']} {b['version']}, core "
                     f"{b['core']}, {b['threads']} threads")
    if not env.get("blas"):
        lines.append("BLAS: unknown (install threadpoolctl to see it)")
    if env.get("openblas_coretype"):
        lines.append(f"OPENBLAS_CORETYPE={env['openblas_coretype']}")
    return "\n".join(lines)
