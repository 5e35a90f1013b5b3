"""Who may publish and subscribe to what on the fleet network: the router's Zenoh access control.

One Zenoh user per role, named after the process that plays it:

    physics      sysid 250  puts every vehicle's state; reads actuators and heartbeats
    <vehicle>    its sysid  puts its own actuator, position, telemetry, heartbeat, command_ack,
                            mission_reply, param_reply, fence report and radio status; reads its own state,
                            command, mission and param, every position broadcast, the leader and the fleet's fence
    gcs          sysid 255  (`gcs mission start`) puts the leader, the fleet's fence, every vehicle's
                            mission and its heartbeat; reads states and mission replies
    gcs-cli      sysid 253  (`gcs arm|disarm|hold|resume|obstacle`) puts every vehicle's command and
                            mission and its heartbeat; reads command acks, mission replies and
                            heartbeats (what it heard and refused hints at a wrong key)
    gcs-status   sysid 252  (`gcs status`) puts its heartbeat; reads every stream that carries a
                            vehicle's sequence numbers (their gaps are its loss count): actuator
                            commands, broadcasts, telemetry, heartbeats, acks, mission and parameter
                            replies, fence reports, radio status
    gcs-view     sysid 249  (`gcs view`) puts nothing; reads states, telemetry, position broadcasts, the
                            leader and the fences
    bridge       sysid 251  (`gcs bridge`) puts every vehicle's command, mission and param and its heartbeat;
                            reads states, actuators, heartbeats, radio status, command acks, mission and
                            param replies
    recorder     sysid 254  puts nothing; reads everything of the fleet
    peer-router  (no sysid) the router of another host of the same fleet (docs/deployment.md): puts and
                            reads every key of the fleet, as the processes behind it may; each router
                            checks its own processes' roles

The router denies by default and allows, per role:

- ``put`` in (ingress) on the concrete keys the role publishes, and nothing else;
- ``declare_subscriber`` in on the key expressions the role subscribes with, and ``put`` out
  (egress) on the same expressions: what the router may deliver to it;
- ``declare_subscriber`` out on ``fleet/<id>/**`` for every role that publishes. A declared
  publisher of a client session sends only while its session knows a matching subscriber
  (measured with zenoh 1.10: without this rule a publisher that waited for the router's
  answer sent nothing), and zenoh allows a declaration only if its key expression is
  included in the rule's, so ``fleet/<id>/**`` (the launcher's own subscription) needs
  ``fleet/<id>/**``. Who subscribes to what is not a secret here.

Nothing else passes: no ``delete``, no queries, no liveliness. The key also names who a message
is from, and ``comms.wire.FleetWire.decode`` rejects a frame whose MAVLink source system is not
the one its key names, so a role cannot pass for another inside its own keys either. The
subscription key
expressions must be the very ones the processes declare (a rule on ``fleet/F/1/position``
does not allow a subscription to ``fleet/F/*/position``); tests/test_access_control.py
checks them against the nodes' own lists.

Across hosts (docs/deployment.md) every router of the fleet applies these same rules to the processes
connected to it. A spoke router (one that connects to the hub, the router the others reach) proves
itself to the hub with the ``peer-router`` password; the hub does not prove itself to the spoke (Zenoh's
user-password authentication is the opener's only), so the spoke knows the hub by its Zenoh id,
:func:`hub_router_id`, which the hub's launcher sets. An id is no credential: a spoke listens on
loopback only, so its one outside face is the session it opened to the hub's address itself.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from typing import Any

from comms import keys
from comms.wire import (BRIDGE_SYSID, GCS_CLI_SYSID, GCS_STATUS_SYSID, GCS_SYSID, GCS_VIEW_SYSID, PHYSICS_SYSID,
                        RECORDER_SYSID)
from scenario.errors import FleetError
from scenario.schema import Scenario
from gcs.bridge import subscriptions as bridge_subscriptions
from gcs.status import status_subscriptions
from gcs.view_command import view_subscriptions

PHYSICS = "physics"
GCS = "gcs"
GCS_CLI = "gcs-cli"
GCS_STATUS = "gcs-status"
GCS_VIEW = "gcs-view"
RECORDER = "recorder"
BRIDGE = "bridge"
PEER_ROUTER = "peer-router"
FIXED_ROLES = (PHYSICS, GCS, GCS_CLI, GCS_STATUS, GCS_VIEW, BRIDGE, RECORDER, PEER_ROUTER)

VEHICLE_PUTS = (keys.ACTUATOR, keys.POSITION, keys.TELEMETRY, keys.HEARTBEAT, keys.COMMAND_ACK,
                keys.MISSION_REPLY, keys.PARAM_REPLY, keys.FENCE, keys.RADIO)
LEARN_RULE = "learn-subscriptions"

# A user name goes into the `user:password` dictionary and names a file: no ':' and no path separator.
_USER_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass(frozen=True, slots=True)
class Role:
    """One Zenoh user: the keys it may put and the key expressions it may subscribe to."""

    user: str
    sysid: int | None  # None: not a MAVLink system (a router)
    publishes: tuple[str, ...]
    subscribes: tuple[str, ...]
    zids: tuple[str, ...] = ()  # Zenoh ids that play the role too, unauthenticated (the hub for a spoke)


def hub_router_id(fleet_id: str) -> str:
    """The Zenoh id of the fleet's hub router (32 hex digits, a leading non-zero): a spoke's ACL names it."""
    digest = hashlib.sha256(f"uavusv-fleet hub router {fleet_id}".encode()).hexdigest()[:32]
    return digest if digest[0] != "0" else "f" + digest[1:]  # zenoh refuses leading zeros


def fleet_roles(scenario: Scenario, fleet_id: str) -> list[Role]:
    """Every role of the scenario's fleet (see the module docstring), fixed roles first."""
    sysids = [v.sysid for v in scenario.vehicles]

    def own(sysid: int, *streams: str) -> tuple[str, ...]:
        return tuple(keys.vehicle_key(fleet_id, sysid, s) for s in streams)

    def each(stream: str) -> tuple[str, ...]:
        return tuple(keys.vehicle_key(fleet_id, s, stream) for s in sysids)

    def every(*streams: str) -> tuple[str, ...]:
        return tuple(keys.every_vehicle(fleet_id, s) for s in streams)

    leader, fence = keys.fleet_key(fleet_id, keys.LEADER), keys.fleet_key(fleet_id, keys.FENCE)
    roles = [
        Role(PHYSICS, PHYSICS_SYSID, (*each(keys.STATE), *own(PHYSICS_SYSID, keys.HEARTBEAT)),
             every(keys.ACTUATOR, keys.HEARTBEAT)),
        Role(GCS, GCS_SYSID, (leader, fence, *each(keys.MISSION), *own(GCS_SYSID, keys.HEARTBEAT)),
             every(keys.STATE, keys.MISSION_REPLY)),
        Role(GCS_CLI, GCS_CLI_SYSID, (*each(keys.COMMAND), *each(keys.MISSION), *own(GCS_CLI_SYSID, keys.HEARTBEAT)),
             every(keys.COMMAND_ACK, keys.MISSION_REPLY, keys.HEARTBEAT)),
        Role(GCS_STATUS, GCS_STATUS_SYSID, own(GCS_STATUS_SYSID, keys.HEARTBEAT), tuple(status_subscriptions(fleet_id))),
        Role(GCS_VIEW, GCS_VIEW_SYSID, (), tuple(view_subscriptions(fleet_id))),
        Role(BRIDGE, BRIDGE_SYSID, (*each(keys.COMMAND), *each(keys.MISSION), *each(keys.PARAM),
                                    *own(BRIDGE_SYSID, keys.HEARTBEAT)), tuple(bridge_subscriptions(fleet_id))),
        Role(RECORDER, RECORDER_SYSID, (), (f"fleet/{fleet_id}/**",)),
        Role(PEER_ROUTER, None, (f"fleet/{fleet_id}/**",), (f"fleet/{fleet_id}/**",), (hub_router_id(fleet_id),)),
    ]
    for v in scenario.vehicles:
        roles.append(Role(v.name, v.sysid, own(v.sysid, *VEHICLE_PUTS),
                          (*own(v.sysid, keys.STATE), *every(keys.POSITION), leader, fence,
                           *own(v.sysid, keys.COMMAND, keys.MISSION, keys.PARAM))))
    _check_users([r.user for r in roles])
    return roles


def access_control_section(roles: list[Role], fleet_id: str) -> dict[str, Any]:
    """The router's ``access_control`` table: default deny, one policy per role."""
    rules: list[dict[str, Any]] = [_rule(LEARN_RULE, "declare_subscriber", "egress", (f"fleet/{fleet_id}/**",))]
    subjects, policies = [], []
    for role in roles:
        mine = []
        if role.publishes:
            mine.append(_add(rules, _rule(f"{role.user}/put", "put", "ingress", role.publishes)))
        if role.subscribes:
            mine.append(_add(rules, _rule(f"{role.user}/subscribe", "declare_subscriber", "ingress", role.subscribes)))
            mine.append(_add(rules, _rule(f"{role.user}/receive", "put", "egress", role.subscribes)))
        if role.publishes:
            mine.append(LEARN_RULE)
        subjects.append({"id": role.user, "usernames": [role.user]})
        named = [role.user]
        if role.zids:
            subjects.append({"id": f"{role.user}/zid", "zids": list(role.zids)})
            named.append(f"{role.user}/zid")
        policies.append({"id": role.user, "rules": mine, "subjects": named})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def router_config(roles: list[Role], fleet_id: str, listen: list[str], dictionary_file: str) -> dict[str, Any]:
    """A router that admits only the dictionary's users and applies :func:`access_control_section`."""
    return {
        "mode": "router",
        "listen": {"endpoints": list(listen)},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"auth": {"usrpwd": {"dictionary_file": dictionary_file}}},
        "access_control": access_control_section(roles, fleet_id),
    }


def client_config(user: str, password: str, connect: list[str]) -> dict[str, Any]:
    """A client of the router at ``connect``, authenticating as ``user``."""
    return {
        "mode": "client",
        "connect": {"endpoints": list(connect)},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"auth": {"usrpwd": {"user": user, "password": password}}},
    }


def render_json5(document: dict[str, Any], comment: list[str]) -> str:
    """``document`` as JSON5 under ``//`` comment lines: identifier keys bare, lists of strings on one line."""
    return "".join(f"// {line}".rstrip() + "\n" for line in comment) + _json5(document, 0) + "\n"


def _json5(value: Any, indent: int) -> str:
    pad, inner = " " * indent, " " * (indent + 2)
    if isinstance(value, dict):
        items = [f"{inner}{_key(k)}: {_json5(v, indent + 2)}," for k, v in value.items()]
        return "{\n" + "\n".join(items) + f"\n{pad}}}" if items else "{}"
    if isinstance(value, list) and any(isinstance(v, (dict, list)) for v in value):
        return "[\n" + "\n".join(f"{inner}{_json5(v, indent + 2)}," for v in value) + f"\n{pad}]"
    return json.dumps(value)


def _key(key: str) -> str:
    return key if re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", key) else json.dumps(key)


def _rule(rule_id: str, message: str, flow: str, key_exprs: tuple[str, ...]) -> dict[str, Any]:
    return {"id": rule_id, "messages": [message], "flows": [flow], "permission": "allow",
            "key_exprs": list(key_exprs)}


def _add(rules: list[dict[str, Any]], rule: dict[str, Any]) -> str:
    rules.append(rule)
    return rule["id"]


def _check_users(users: list[str]) -> None:
    for user in users:
        if not _USER_RE.match(user):
            raise FleetError(f"vehicle name {user!r} cannot be a Zenoh user name: use letters, digits, '_', '.', '-'")
    clash = sorted({u for u in users if users.count(u) > 1})
    if clash:
        raise FleetError(f"vehicle name {', '.join(clash)} is also the name of a role ({', '.join(FIXED_ROLES)})")
