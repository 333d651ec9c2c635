"""``python -m h2lmi.cli`` runs the command-line interface (as ``python -m
h2lmi`` does)."""

import sys

from . import main

sys.exit(main())
