"""The pieces of a fleet over hosts that need no second host: the share, the routers' settings, silences."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from fleet.access_control import PEER_ROUTER, hub_router_id
from fleet.options import RunOptions
from fleet.credentials import shared_access_control
from fleet.hosts import HOST_LINK_LEASE_MS, HOST_LINK_RETRY, host_share, launcher_router_config
from fleet.silences import SilenceLog
from fleet.topology import fleet_processes
from scenario.errors import FleetError
from scenario.schema import load_scenario

ROOT = Path(__file__).resolve().parents[1]
CASE1 = ROOT / "scenarios" / "case1.toml"
HUB = "tcp/10.0.0.1:7447"


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(CASE1)


@pytest.fixture(scope="module")
def processes(scenario):
    return fleet_processes(CASE1, scenario, RunOptions(), 1.0, "tcp/127.0.0.1:7447")


def get(config, key):
    return json.loads(config.get_json(key))


def test_the_share_is_the_named_processes_and_the_rest_is_elsewhere(processes) -> None:
    share = host_share(processes, ["usv4", "physics"])
    assert [p.name for p in share.here] == ["physics", "usv4"]  # in the fleet's order, not the flag's
    assert [p.name for p in share.elsewhere] == ["uav", "usv1", "usv2", "usv3", "gcs"]
    assert share.split and share.runs("physics") and not share.runs("gcs")
    assert not host_share(processes, None).split


def test_an_unknown_process_is_one_line_naming_it_and_the_fleets(processes) -> None:
    with pytest.raises(FleetError, match=r"no process 'usv9' in this fleet; its processes: physics, uav, .*gcs"):
        host_share(processes, ["physics", "usv9"])


def test_a_spoke_router_connects_to_the_hub_as_peer_router_and_a_hub_takes_its_id(scenario, tmp_path) -> None:
    """Under access control the spoke authenticates with the peer-router password of the shared files, the hub
    answers to the id its spokes' rules name; both lease and retry as a host link does."""
    assert subprocess.run([sys.executable, "-m", "fleet.cli", "access-control", str(CASE1), "--out", str(tmp_path),
                           "--fleet-id", "f1"], cwd=ROOT, capture_output=True, timeout=60).returncode == 0
    files = shared_access_control(scenario, tmp_path)
    spoke = launcher_router_config(scenario, "f1", "tcp/127.0.0.1:7447", [HUB], files, True)
    assert get(spoke, "connect/endpoints") == [HUB] and get(spoke, "listen/endpoints") == ["tcp/127.0.0.1:7447"]
    assert get(spoke, "transport/auth/usrpwd/user") == PEER_ROUTER
    assert get(spoke, "transport/auth/usrpwd/password") == files.password(PEER_ROUTER)
    assert get(spoke, "transport/auth/usrpwd/dictionary_file") == str(tmp_path / "credentials.txt")
    assert get(spoke, "transport/link/tx/lease") == HOST_LINK_LEASE_MS
    assert get(spoke, "connect/retry") == HOST_LINK_RETRY
    hub = launcher_router_config(scenario, "f1", HUB, [], files, True)
    assert get(hub, "id") == hub_router_id("f1") and get(hub, "access_control/enabled") is True
    zids = {s["id"]: s["zids"] for s in get(hub, "access_control/subjects") if s.get("zids")}
    assert zids == {f"{PEER_ROUTER}/zid": [hub_router_id("f1")]}
    alone = launcher_router_config(scenario, "f1", HUB, [], None, False)  # one host: zenoh's own lease
    assert get(alone, "transport/link/tx/lease") == 10_000


def test_shared_files_without_a_role_are_refused_naming_the_file(scenario, tmp_path) -> None:
    """The dictionary is needed always; a role's client file only by the host that starts that role, and its
    absence names the file (a compose service holds its own secrets, not every role's)."""
    with pytest.raises(FleetError, match=r"--credentials .*: no credentials\.txt in it; write the fleet's files"):
        shared_access_control(scenario, tmp_path)
    (tmp_path / "credentials.txt").write_text("physics:x\n")
    (tmp_path / "physics.json5").write_text("{}\n")
    files = shared_access_control(scenario, tmp_path)
    files.require(["physics"])
    with pytest.raises(FleetError, match=r"--credentials .*: no usv3\.json5 in it, for the usv3 this host starts"):
        files.require(["physics", "usv3"])


def test_a_silence_is_wall_time_without_a_frame_and_one_still_open_ends_the_list() -> None:
    """Threshold 2 s: frames 1 s apart are no silence; 5 s without one is, with the sim stamps on either side; a
    process unheard for more than 2 s before the last frame anyone sent is silent to the end."""
    log = SilenceLog({4: "usv3", 5: "usv4"}, 2.0)
    for k in range(5):
        log.heard(4, 0.01 * k, 100.0 + k)
        log.heard(5, 0.01 * k, 100.0 + k)
    log.heard(4, 0.05, 109.0)
    assert log.records() == [
        {"process": "usv3", "sysid": 4, "last_heard_sim_s": 0.04, "heard_again_sim_s": 0.05, "silent_wall_s": 5.0},
        {"process": "usv4", "sysid": 5, "last_heard_sim_s": 0.04, "heard_again_sim_s": None, "silent_wall_s": 5.0},
    ]


def test_fleet_up_with_an_unknown_process_exits_2_with_one_line(tmp_path) -> None:
    done = subprocess.run([sys.executable, "-m", "fleet.cli", "up", str(CASE1), "--out", str(tmp_path / "run"),
                           "--processes", "physics,usv9"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "usv9" in done.stderr and "Traceback" not in done.stderr


def test_fresh_passwords_on_a_fleet_over_hosts_are_refused(tmp_path) -> None:
    """`--access-control` draws this host's own passwords, which no other host has: one line saying to share them."""
    done = subprocess.run([sys.executable, "-m", "fleet.cli", "up", str(CASE1), "--out", str(tmp_path / "run"),
                           "--processes", "usv3,usv4", "--connect", HUB, "--access-control"], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "--credentials DIR" in done.stderr and "Traceback" not in done.stderr
