"""Command-line interface: ``h2lmi paper | tune | compare | certify | simulate |
check | generate | sweep | report``.

Exit codes: 0 success; 2 bad input (malformed file, violated assumption,
bad option); 3 numerical failure (no stabilizing Riccati solution, solver
failure, failed certificate). Errors are one line on stderr, never a
traceback.
"""

from __future__ import annotations

import os
import sys

from ..errors import H2LMIError
from .parser import build_parser

__all__ = ["main", "build_parser"]


def main(argv=None, out=None):
    """Entry point of the ``h2lmi`` console script; returns the exit code."""
    out = out or sys.stdout
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args, out)
    except H2LMIError as exc:
        msg = " ".join(str(exc).split())
        print(f"h2lmi: error: {msg}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:  # pragma: no cover
        print("h2lmi: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # pragma: no cover  (output piped into head)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except RecursionError:
        print("h2lmi: error: input nested too deeply", file=sys.stderr)
        return 2
    except MemoryError:
        print("h2lmi: error: out of memory (the problem or option is too large "
              "for this machine)", file=sys.stderr)
        return 3
    except Exception as exc:   # a bug: still one line, never a traceback
        msg = " ".join(str(exc).split())[:300]
        print(f"h2lmi: internal error: {type(exc).__name__}: {msg} (please "
              f"report it with the input that caused it)", file=sys.stderr)
        return 1
