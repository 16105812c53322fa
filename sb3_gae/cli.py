"""The ``sb3-gae`` command line (also ``python -m sb3_gae``)."""

from __future__ import annotations

import sys

USAGE = """usage: sb3-gae COMMAND [options]

commands:
  quickstart   a short GAETRPO training run on the paper's cart-pole (the README's main job)
"""


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(USAGE)
        return 0
    command, rest = argv[0], argv[1:]
    if command == "quickstart":
        from sb3_gae.quickstart import main as quickstart

        return quickstart(rest)
    print(f"sb3-gae: unknown command {command!r}\n\n{USAGE}", file=sys.stderr)
    return 2
