"""The numerically sensitive tests once per OpenBLAS kernel this CPU runs.

Run ``python -m benchmarks.kernel_check [--kernels Prescott Haswell]
[--save STEM]``.

A suite that passes only with the kernels of its authors' CPU is not a
suite (issue "The same numbers on every machine"): OpenBLAS picks its
kernels by CPU, and each rounds differently. This script runs the tests
marked ``numerical`` (tests/conftest.py: designs, certificates, exact costs,
solver paths) in a child process per kernel, with ``OPENBLAS_CORETYPE`` set
in that child's environment alone, and reports which pass. On x86-64,
``Prescott`` (SSE3) runs everywhere; ``Sandybridge`` needs AVX,
``Haswell`` and ``Zen`` AVX2 and FMA, ``SkylakeX`` AVX-512; on aarch64,
``ARMV8`` and, where the CPU has them, the Neoverse kernels. The tests
themselves and ``.ci/run`` never set the variable (some machines set it on
purpose, where older OpenBLAS builds compute wrong results).

The kernel a child really used is read back through threadpoolctl when it
is installed (``numpy.show_runtime``'s source); without it, the report says
"not confirmed".
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

from .record import Recorder

#: (kernel, CPU flags it needs) per architecture, as OpenBLAS names them.
KERNELS = {
    "x86_64": (("Prescott", ("sse3",)), ("Sandybridge", ("avx",)),
               ("Haswell", ("avx2", "fma")), ("Zen", ("avx2", "fma")),
               ("SkylakeX", ("avx512f",))),
    "aarch64": (("ARMV8", ()), ("NeoverseN1", ("asimddp",)),
                ("NeoverseV1", ("sve",))),
}

_PROBE = ("import numpy, json\n"
          "try:\n"
          "    from threadpoolctl import threadpool_info\n"
          "    info = [i for i in threadpool_info() if i.get('internal_api') == "
          "'openblas']\n"
          "    print(json.dumps(info[0].get('architecture') if info else None))\n"
          "except ImportError:\n"
          "    print(json.dumps(None))\n")


def cpu_flags(path="/proc/cpuinfo"):
    """The CPU's feature flags (Linux); empty where they cannot be read."""
    try:
        text = Path(path).read_text()
    except OSError:
        return frozenset()
    m = re.search(r"^(?:flags|Features)\s*:\s*(.*)$", text, re.MULTILINE)
    return frozenset(m.group(1).split()) if m else frozenset()


def runnable_kernels(machine=None, flags=None):
    """The OpenBLAS kernels this CPU can execute, in :data:`KERNELS` order."""
    machine = machine or platform.machine()
    flags = cpu_flags() if flags is None else frozenset(flags)
    # sse3 is the x86-64 floor OpenBLAS assumes: always listed there
    return [k for k, need in KERNELS.get(machine, ())
            if k == "Prescott" or set(need) <= flags]


def _child_env(kernel):
    env = dict(os.environ)
    if kernel is not None:
        env["OPENBLAS_CORETYPE"] = kernel
    return env


def used_kernel(kernel):
    """The core type OpenBLAS reports in a child started with ``kernel``
    (``None`` when threadpoolctl is not installed)."""
    import json
    done = subprocess.run([sys.executable, "-c", _PROBE], env=_child_env(kernel),
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def run_kernel(kernel, marker="numerical", args=(), out=print):
    """One pytest run of the ``marker`` tests with ``kernel`` (``None``: the
    native choice). Returns a row: passed, failed, the failing test ids,
    seconds, the kernel OpenBLAS reported."""
    root = Path(__file__).resolve().parents[1]
    cmd = [sys.executable, "-m", "pytest", "-m", f"{marker} and not slow", "-q",
           "-p", "no:cacheprovider", *args]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=_child_env(kernel), cwd=root,
                          capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    text = done.stdout
    last = text.strip().splitlines()[-1] if text.strip() else ""

    def count(word):
        return sum(int(n) for n in re.findall(rf"(\d+) {word}", last))
    row = {"kernel": kernel or "native", "used": used_kernel(kernel),
           "passed": count("passed"), "failed": count("failed") + count("error"),
           "failures": re.findall(r"^(?:FAILED|ERROR) (\S+)", text, re.MULTILINE),
           "seconds": seconds, "returncode": done.returncode}
    out(f"{row['kernel']:<12} {str(row['used'] or 'not confirmed'):<14} "
        f"{row['passed']:>7} {row['failed']:>7} {seconds:>8.0f}  "
        + ("ok" if done.returncode == 0 else "FAILED: " + " ".join(row["failures"])))
    return row


def run(kernels=None, marker="numerical", args=(), out=print):
    """Every kernel in turn (default: the native choice, then every one
    :func:`runnable_kernels` lists)."""
    kernels = [None] + runnable_kernels() if kernels is None else list(kernels)
    out(f"# {marker} tests per OpenBLAS kernel ({platform.machine()}; "
        f"OPENBLAS_CORETYPE set in each child alone)")
    out(f"{'kernel':<12} {'reported':<14} {'passed':>7} {'failed':>7} {'seconds':>8}")
    return [run_kernel(k, marker, args, out) for k in kernels]


def main(argv=None):
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="examples:\n  python -m benchmarks.kernel_check --list\n"
               "  python -m benchmarks.kernel_check --kernels Prescott Haswell "
               "--save benchmarks/results/kernel_check",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kernels", nargs="+", metavar="NAME",
                    help="OpenBLAS core types to run (default: native, then "
                         "every kernel this CPU executes)")
    ap.add_argument("--marker", default="numerical")
    ap.add_argument("--list", action="store_true",
                    help="print the kernels this CPU executes and stop")
    ap.add_argument("--save", metavar="STEM")
    a = ap.parse_args(argv)
    if a.list:
        print(" ".join(runnable_kernels()) or "(none known for this architecture)")
        return 0
    rec = Recorder(a.save)
    rows = run(a.kernels, a.marker, out=rec)
    rec.save(kernels=rows)
    return 0 if all(r["returncode"] == 0 for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
