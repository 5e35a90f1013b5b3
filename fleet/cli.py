"""The ``fleet`` command line: ``fleet run SCENARIO --out DIR`` and friends."""

from __future__ import annotations

import sys

from comms.cli import OneLineParser
from scenario.errors import FleetError


def build_parser() -> OneLineParser:
    """Every ``fleet`` command's parser (docker-compose's recorder service is checked against it)."""
    from fleet.commands import add_commands

    parser = OneLineParser(prog="fleet", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    add_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except FleetError as exc:
        print(f"fleet: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fleet: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
