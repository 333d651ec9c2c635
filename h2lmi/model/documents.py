"""Reading a document safely: files capped in size (devices and FIFOs refused),
JSON and TOML parsed with a bounded nesting depth, every failure one
:class:`~h2lmi.errors.ProblemFileError`."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

import numpy as np

from ..errors import ProblemFileError

__all__ = ["MAX_FILE_BYTES", "MAX_NESTING", "read_capped", "parse_document"]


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
