"""One tick of the in-memory fleet (fleet.run's loop) and the inboxes it drains, compiled with the nodes.

A tick at sim time t_k: the GCS publishes; every vehicle drains what it has heard (so a neighbour's
broadcast from tick k-1 is used at tick k, whatever the vehicles' order) and publishes its command,
broadcast and telemetry; the recorder samples; the physics applies the commands and publishes the states
at t_k+1 (not after the last tick).
"""

from __future__ import annotations

from comms.bus import MemoryBus, MemorySubscription
from comms.link_plan import NodeLinks
from comms.messages import Message
from fleet.neighbourhood import Neighbourhood
from gcs.leader import GroundControl
from gcs.recorder import Recorder
from sim.physics import Physics
from vehicles.node import VehicleNode


class Inbox:
    """Every subscription of one node, drained together, oldest first within each.

    With ``node``, what is drained also initialises it until it has a state (VehicleNode.initialise: the
    first state the physics sends, before the links), as the vehicle process does; with ``links``, what
    is drained then passes through the receiver's links at the tick's sim time."""

    def __init__(self, subscriptions: list[MemorySubscription], node: VehicleNode | None = None,
                 links: NodeLinks | None = None) -> None:
        self.subscriptions = subscriptions
        self.node = node
        self.links = links

    def drain(self, now_s: float) -> list[Message]:
        heard: list[Message] = []
        for sub in self.subscriptions:
            heard.extend(sub.drain())
        node = self.node
        if node is not None and node.last_state is None:
            node.initialise(heard)
        if self.links is not None:
            return self.links.filter(heard, now_s)
        return heard


def publish_all(bus: MemoryBus, out: list[tuple[str, Message]]) -> None:
    for key, message in out:
        bus.publish(key, message)


class FleetTick:
    """The nodes of one in-memory run and their inboxes, stepped a tick at a time."""

    def __init__(self, bus: MemoryBus, gcs: GroundControl, vehicles: list[VehicleNode], inboxes: list[Inbox],
                 hood: Neighbourhood | None, recorder: Recorder, recorder_inbox: Inbox, physics: Physics,
                 physics_inbox: Inbox) -> None:
        self.bus = bus
        self.gcs = gcs
        self.vehicles = vehicles
        self.inboxes = inboxes
        self.hood = hood
        self.recorder = recorder
        self.recorder_inbox = recorder_inbox
        self.physics = physics
        self.physics_inbox = physics_inbox

    def step(self, t_s: float, last: bool) -> None:
        """The tick at ``t_s``; the ``last`` one does not step the physics on."""
        bus = self.bus
        publish_all(bus, self.gcs.step(t_s))
        heard = [inbox.drain(t_s) for inbox in self.inboxes]
        if self.hood is not None:
            self.hood.begin_tick()
        for node, inbox in zip(self.vehicles, heard):
            publish_all(bus, node.step(inbox, t_s))
        self.recorder.sample(t_s, self.recorder_inbox.drain(t_s))
        if not last:
            publish_all(bus, self.physics.step(self.physics_inbox.drain(t_s)))
