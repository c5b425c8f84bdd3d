"""The ``octopod`` command's entry point (``pyproject.toml``, ``python -m octopod``).

It imports nothing but the standard library before it can catch Ctrl-C: an interruption while
the command's modules are imported (NumPy and the rest take ≈ 0.3 s) ends it like one later
(``octopod: interrupted``, status 130) instead of with a traceback and a death by the signal.
"""

import os
import sys


def entry():
    try:
        from .cli import entry as command
    except KeyboardInterrupt:
        print("octopod: interrupted", file=sys.stderr)
        try:
            sys.stderr.flush()
        except (OSError, ValueError):
            pass
        os._exit(130)
    command()
