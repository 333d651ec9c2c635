"""The h2lmi parser as the CLI reference renders it.

sphinx-argparse reads descriptions and epilogs as reStructuredText; the
parser's epilogs are plain text whose ``examples:`` heading is followed by
indented command lines, so they become literal blocks here (the text is the
parser's own: nothing is copied by hand).
"""

import argparse
import re

from h2lmi.cli import build_parser

_HEADING = re.compile(r"^([a-z][a-z ]*):\n(?=  )", re.MULTILINE)


def _literal(text):
    return _HEADING.sub(lambda m: f"{m.group(1)}::\n\n", text) if text else text


def _rewrite(parser):
    parser.epilog = _literal(parser.epilog)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                _rewrite(sub)


def parser():
    """``h2lmi.cli.build_parser()`` with literal example blocks."""
    p = build_parser()
    _rewrite(p)
    return p
