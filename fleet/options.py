"""The options of one run (either transport), apart from the nodes' builders so that a launcher or a
command line that only passes them on loads no simulator."""

from __future__ import annotations

from dataclasses import dataclass, field

from scenario.link_options import LinkSettings

__all__ = ["RunOptions"]


@dataclass(frozen=True, slots=True)
class RunOptions:
    gains: str = "default"
    controller: str = "proposed"
    quantization: bool = True
    seed: int = 0
    fleet_id: str = "demo"
    wire_fidelity: bool = True  # in memory: every message as its MAVLink frame carries it (False: the idealised run)
    signing: bool = True  # distributed runs: MAVLink 2 signing on every link (docs/security.md)
    links: LinkSettings = field(default_factory=LinkSettings)
