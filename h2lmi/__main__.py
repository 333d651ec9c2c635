"""``python -m h2lmi`` runs the command-line interface."""

import sys

from .cli import main

if __name__ == "__main__":   # not when a documentation tool imports it
    sys.exit(main())
