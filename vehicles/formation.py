"""Kinematic level (eqs. 27-36): formation error, observer, potential field, guidance.

One :class:`FormationGuidance` per vehicle. It knows only its own role (graph
weights, offsets) and what messages told it: neighbours' positions, the leader
setpoint, the obstacles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scenario.offsets import WORLD, OffsetFrame
from scenario.schema import obstacle_radius_upper_m
from vehicles.observer import ExtendedStateObserver
from vehicles.potential_field import field_sum


@dataclass(frozen=True, slots=True)
class Neighbour:
    sysid: int
    weight: float
    offset_m: tuple[float, float]


@dataclass(frozen=True, slots=True)
class FormationRole:
    """A vehicle's place in the graph (the paper's a_ij, a_i0, p_id)."""

    sysid: int
    offset_m: tuple[float, float]
    neighbours: tuple[Neighbour, ...]
    leader_weight: float
    avoids_collisions: bool
    peers_to_avoid: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class GuidanceGains:
    gain_m_s: tuple[float, float]
    epsilon_m: float
    observer_k1_per_s: float
    observer_k2_per_s2: float
    extrapolate_neighbours: bool
    neighbour_timeout_s: float
    rejoin_error_max_m: float = math.inf
    rejoin_gate_silence_s: float = math.inf
    offset_frame: str = WORLD  # scenario.offsets: "world" or "leader_heading"
    heading_speed_min_m_s: float = 0.05


@dataclass(frozen=True, slots=True)
class AvoidanceRadii:
    collision_lower_m: float
    collision_upper_m: float
    obstacle_lower_m: float
    obstacle_upper_m: float
    barrier_margin_m: float


class LeaderEstimate:
    """Where the leader is and how fast it goes at one time, as a vehicle estimates it; read only.

    A plain class, not a frozen dataclass: compiled, it is built in native code, where a frozen
    dataclass's ``__init__`` is interpreted Python (one per vehicle and tick)."""

    def __init__(self, position_m: tuple[float, float], velocity_m_s: tuple[float, float]) -> None:
        self.position_m = position_m
        self.velocity_m_s = velocity_m_s


class FormationGuidance:
    def __init__(self, role: FormationRole, gains: GuidanceGains, radii: AvoidanceRadii) -> None:
        self.role = role
        self.gains = gains
        self.radii = radii
        self.observer = ExtendedStateObserver(gains.observer_k1_per_s, gains.observer_k2_per_s2)
        self.reports: dict[int, tuple[float, float, float, float, float]] = {}
        self.positions: dict[int, tuple[float, float]] = {}
        self.fresh: set[int] = set()
        self.returning: set[int] = set()
        self._silent_since: dict[int, float] = {}  # a stale report's stamp, until the next report
        self.neighbour_ids = frozenset(nb.sysid for nb in role.neighbours)
        self.any_stale = False
        self.obstacles: list[tuple[float, float]] = []
        self.obstacle_radii_m: list[float] = []  # each obstacle's R_olo (the fence's radius); empty: the scenario's
        self._active: tuple[int, ...] | None = None
        self.last_error: tuple[float, float] = (0.0, 0.0)
        self.offsets = OffsetFrame(gains.offset_frame, gains.heading_speed_min_m_s)
        self._peer_rank = {s: k for k, s in enumerate(role.peers_to_avoid)}
        self._peer_order: list[int] = []  # the held peers in peers_to_avoid's order
        self._peer_order_of = 0  # how many positions were held when _peer_order was taken

    def heard(self, sysid: int, time_s: float, x_m: float, y_m: float, vx_m_s: float, vy_m_s: float) -> None:
        """Record a position broadcast (own broadcasts, and reports older than the one held, are ignored)."""
        if sysid != self.role.sysid:
            held = self.reports.get(sysid)
            if held is None or time_s >= held[0]:
                silent_since = self._silent_since.pop(sysid, None)
                if silent_since is not None and time_s - silent_since < self.gains.rejoin_gate_silence_s:
                    self.returning.discard(sysid)  # a short silence (a flaky link): back at once, no gate
                self.reports[sysid] = (time_s, x_m, y_m, vx_m_s, vy_m_s)

    def refresh(self, time_s: float) -> None:
        """Others' positions now: each report moved on by its velocity times its age
        (``extrapolate_neighbours``), or held. A report older than
        ``neighbour_timeout_s`` is held where it was and leaves the consensus
        (the vehicle re-weights over the neighbours it still hears); it stays
        in the collision field, since the vessel is still out there. Heard
        again, it is *returning*: see :meth:`consensus`."""
        extrapolate = self.gains.extrapolate_neighbours
        timeout = self.gains.neighbour_timeout_s
        positions = self.positions
        fresh = self.fresh
        fresh.clear()
        for sysid, (t, x, y, vx, vy) in self.reports.items():
            age = time_s - t
            if age <= timeout:
                fresh.add(sysid)
            else:
                self.returning.add(sysid)
                self._silent_since[sysid] = t
                age = 0.0
            if not extrapolate:
                age = 0.0
            positions[sysid] = (x + vx * age, y + vy * age)
        self.any_stale = len(fresh) < len(self.reports)

    @property
    def lost_neighbours(self) -> list[int]:
        """Graph neighbours heard before and silent for longer than the timeout."""
        return [nb.sysid for nb in self.role.neighbours if nb.sysid in self.reports and nb.sysid not in self.fresh]

    def consensus(self, p: tuple[float, float], pinned: bool) -> list[Neighbour]:
        """The graph neighbours in this step's consensus: those heard within the timeout, except a returning
        one (silent for ``rejoin_gate_silence_s`` or more: a restarted process, a long cut; shorter silences
        of a flaky link rejoin at once) whose relative formation error |p_i - p_j - (h_i - h_j)|
        is beyond ``rejoin_error_max_m`` while someone else (a settled neighbour, or the leader when
        ``pinned``) still holds this vehicle in the formation: a vessel restarted far from its slot must
        not drag the fleet to it. It re-enters once within the bound and stays until silent again; a
        vehicle with no one else takes it at once. Uses the positions of the last :meth:`refresh`."""
        fresh = [nb for nb in self.role.neighbours if nb.sysid in self.fresh]
        anchored = pinned or any(nb.sysid not in self.returning for nb in fresh)
        members = []
        for nb in fresh:
            if nb.sysid in self.returning:
                if anchored and self._relative_error_m(p, nb) > self.gains.rejoin_error_max_m:
                    continue
                self.returning.discard(nb.sysid)
            members.append(nb)
        return members

    def _relative_error_m(self, p: tuple[float, float], nb: Neighbour) -> float:
        pos = self.positions[nb.sysid]
        dx_d, dy_d = self.offsets.world(self.role.offset_m[0] - nb.offset_m[0], self.role.offset_m[1] - nb.offset_m[1])
        return math.hypot(p[0] - pos[0] - dx_d, p[1] - pos[1] - dy_d)

    def step(self, time_s: float, p: tuple[float, float], v: tuple[float, float], leader: LeaderEstimate | None,
             dt_s: float) -> tuple[float, float] | None:
        """Velocity command (U_c, V_c) of eq. (35), or None with no one to follow yet.

        Uses the positions of the last :meth:`refresh`. With offsets in the leader's heading frame, every
        vehicle (pinned or not) turns them by the heading of the leader setpoints it hears; the observer
        takes their rotation rate into rho_i, as it takes the paper's d/dt p_ijd."""
        role = self.role
        turns = self.offsets.turns
        if turns and leader is not None:
            self.offsets.follow(leader.velocity_m_s)
        zx = zy = 0.0
        degree = 0.0
        active = []
        for nb in self.consensus(p, leader is not None and role.leader_weight > 0.0):
            pos = self.positions[nb.sysid]
            active.append(nb.sysid)
            dx_d = role.offset_m[0] - nb.offset_m[0]
            dy_d = role.offset_m[1] - nb.offset_m[1]
            if turns:
                dx_d, dy_d = self.offsets.world(dx_d, dy_d)
            zx += nb.weight * (p[0] - pos[0] - dx_d)
            zy += nb.weight * (p[1] - pos[1] - dy_d)
            degree += nb.weight
        a0 = role.leader_weight if leader is not None else 0.0
        if a0 > 0.0 and leader is not None:
            hx, hy = self.offsets.world(role.offset_m[0], role.offset_m[1]) if turns else role.offset_m
            zx += a0 * (p[0] - leader.position_m[0] - hx)
            zy += a0 * (p[1] - leader.position_m[1] - hy)
            degree += a0
        if degree <= 0.0:
            return None
        key = tuple(active) + ((0,) if a0 > 0.0 else ())
        if key != self._active:
            self.observer.reset((zx, zy))
            self._active = key
        lead_vx, lead_vy = (leader.velocity_m_s if a0 > 0.0 and leader is not None else (0.0, 0.0))
        drive = (degree * v[0] - a0 * lead_vx, degree * v[1] - a0 * lead_vy)
        rho_x, rho_y = self.observer.step((zx, zy), drive, dt_s)
        fx, fy = self._field(p)
        qx, qy = zx + fx, zy + fy
        self.last_error = (zx, zy)
        pi = math.sqrt(qx * qx + qy * qy + self.gains.epsilon_m ** 2)
        kx, ky = self.gains.gain_m_s
        return (
            (-kx * qx / pi + a0 * lead_vx - rho_x) / degree,
            (-ky * qy / pi + a0 * lead_vy - rho_y) / degree,
        )

    def _field(self, p: tuple[float, float]) -> tuple[float, float]:
        """z_if of eq. (34): collision terms from peers, obstacle terms."""
        r = self.radii
        fx = fy = 0.0
        if self.role.avoids_collisions:
            peers = self._peer_positions()
            fx, fy = field_sum(p[0], p[1], peers, r.collision_lower_m, r.collision_upper_m, r.barrier_margin_m)
            if self.obstacle_radii_m:
                ox = oy = 0.0
                for centre, lower in zip(self.obstacles, self.obstacle_radii_m):
                    upper = obstacle_radius_upper_m(lower, r.obstacle_lower_m, r.obstacle_upper_m)
                    gx, gy = field_sum(p[0], p[1], [centre], lower, upper, r.barrier_margin_m)
                    ox += gx
                    oy += gy
            else:
                ox, oy = field_sum(p[0], p[1], self.obstacles, r.obstacle_lower_m, r.obstacle_upper_m,
                                   r.barrier_margin_m)
            fx += ox
            fy += oy
        return fx, fy

    def _peer_positions(self) -> list[tuple[float, float]]:
        """The positions held of ``peers_to_avoid``, in that order (the field's sum is taken in it). A peer
        once heard is held for good, so the order changes only when more positions are held."""
        held = self.positions
        if len(held) != self._peer_order_of:
            rank = self._peer_rank
            self._peer_order = sorted((s for s in held if s in rank), key=rank.__getitem__)
            self._peer_order_of = len(held)
        return [held[s] for s in self._peer_order]
