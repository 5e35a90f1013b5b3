"""The ``gcs`` command line: drive a running fleet.

    gcs mission start SCENARIO [--fleet-id ID] [network flags]
"""

from __future__ import annotations

import argparse
import sys

from comms.network import NetworkConfigError, NetworkOpenError, add_network_arguments
from fleet.errors import FleetError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="gcs", description="Ground control for a running fleet.")
    groups = parser.add_subparsers(dest="group", required=True)
    mission = groups.add_parser("mission", help="the leader trajectory").add_subparsers(dest="action", required=True)
    start = mission.add_parser("start", help="stream the scenario's leader and fence on sim time")
    start.add_argument("scenario", help="scenario file (TOML)")
    start.add_argument("--fleet-id", default="demo", help="fleet id in the key expressions (default: %(default)s)")
    add_network_arguments(start)
    args = parser.parse_args(argv)
    try:
        from gcs.mission import start as start_mission

        return start_mission(args)
    except (FleetError, NetworkConfigError, NetworkOpenError) as exc:
        print(f"gcs: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
