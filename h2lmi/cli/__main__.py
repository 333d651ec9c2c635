"""``python -m h2lmi.cli`` runs the command-line interface (as ``python -m
h2lmi`` does)."""

import sys

from . import main

if __name__ == "__main__":   # not when a documentation tool imports it
    sys.exit(main())
