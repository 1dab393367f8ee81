"""The agent's loop logic without I/O: what to keep, when a tick may be decided, and the
command. The process shell (zswarm.agents.process) feeds it from Zenoh; the in-process reference
(zswarm.centralized) feeds it directly, so both give the same numbers.

Lockstep rule (docs/design.md, section 5): at tick k a robot uses its own state of tick k and its
neighbours' poses of tick k-1 at the latest; it waits for exactly those (from every
neighbour the world has not lost), never for "whatever arrived". Poses are dead-reckoned to tick k.
At tick 0 the neighbours' scenario starts stand in for the poses of tick -1.

Realtime clock: a robot decides as soon as its state arrives, with whatever poses are
usable by then; an emulated delay is then in wall milliseconds from the pose's arrival
(FIFO unless ``reorder``), and pose age is measured from the publisher's stamp.
"""
from __future__ import annotations

import math
from typing import Any

import msgspec

from zswarm.agents import barrier, trust
from zswarm.agents.laws import Decision, Kin, LawError, Observation, Setup, dead_reckon
from zswarm.agents.registry import resolve
from zswarm.agents.report import ReportBook
from zswarm.protocol import formation
from zswarm.protocol.attacks import Liar
from zswarm.protocol.config import Obstacle, RobotConfig
from zswarm.protocol.links.faults import Link, links_into
from zswarm.protocol.messages import Command, Pose, Report, RobotState

INBOX_POSES = 64           # poses held per neighbour beyond those its link's delay holds back


class AgentCore:
    """A robot's loop logic on the lockstep clock (simulated time: ticks);
    ``RealtimeCore`` is the same on wall time. ``core_for`` picks one, once."""
    realtime = False
    # how much later than its state a command may apply, in the filter's rows: lockstep
    # applies it at its own tick; realtime (RealtimeCore) up to a tick later
    command_lag_s = 0.0

    def __init__(self, config: RobotConfig) -> None:
        self.config = config
        self.robot_id = config.robot_id
        self.dt_s = config.dt_s
        self.setup = Setup.of(config)
        self.law = resolve(config.law)
        self.fingerprint = config.fingerprint
        self.memory: dict[str, Any] = {}
        self.rejected: dict[str, int] = {}     # {key: count}, filled by the process shell
        self.lost: set[int] = set()
        self.silent: set[int] = set()          # neighbours no tick waits for (zswarm.agents.clock)
        self.stamp_ns: dict[int, int] = {}  # publisher's stamp of the held pose (realtime)
        self.transit_ms: dict[int, float] = {}  # realtime: arrival - stamp of the held pose
        # whose poses it subscribes to: its formation neighbours (all robots for the
        # leader-follower laws, whose leader may change); others near it it senses
        self.watch = list(config.watch)
        self.law_watch = set(config.law_watch)
        self.known: dict[int, Kin] = dict(config.starts)  # the newest usable pose of each
        # {neighbour: {tick: its pose as it came (noise aside)}}, in tick order, and when
        # each may be used (usable_at, the same keys: a tick, or ns in realtime)
        self.inbox: dict[int, dict[int, Pose]] = {}
        self.usable_at: dict[int, dict[int, int]] = {}
        self.links = links_into(config)
        # network.model a channel: poses that came before the world told their fate, and
        # when each came (parked_ns, the same keys: ns)
        self.parked: dict[int, dict[int, Pose]] = {}
        self.parked_ns: dict[int, dict[int, int]] = {}
        self.reordering = {j for j, f in config.link_faults.items() if f.reorder}
        # a pose waits in the inbox for its emulated delay: room for that many ticks of
        # poses and more (a pose dropped here for room would be waited for for ever)
        tick_ms = config.dt_s * 1000.0
        self.inbox_cap = {j: INBOX_POSES + math.ceil((f.delay_ms + f.jitter_ms) / tick_ms)
                          for j, f in config.link_faults.items()}
        # the robots the range sensor sees now (age 0; the law's ``Observation.near``), and
        # those of them the world has not lost (the filter's and the trust part's)
        self.near: dict[int, Kin] = {}
        self.sensed: dict[int, Kin] = {}
        self.liar = Liar(config.attacks, config.dt_s) if config.attacks else None
        self.trust = trust.Trust(config) if config.safety.trust != "off" else None
        # caught lying: (tick, check); the trust part's own record (empty without one)
        self.flagged: dict[int, tuple[int, int]] = self.trust.flagged if self.trust else {}
        self._noted: RobotState | None = None        # the state note_state last took in
        self.safety = config.safety
        self.book = ReportBook(self.robot_id, self.watch, realtime=self.realtime,
                               every_ticks=config.runtime.flush_every_ticks)

    def note_state(self, state: RobotState) -> None:
        """Take in the world's word on lost robots: they leave the formation (the rest close
        it, zswarm.protocol.formation.reformed) and become obstacles of the robot's radius;
        and the robots the range sensor sees. Once per state (the shell notes it before it
        waits for poses, the decision asks again)."""
        if state is self._noted:
            return
        self._noted = state
        if state.radio_from:
            self.told(state)
        lost = set(state.lost)
        if lost != self.lost:
            self.lost = lost
            self.reform()
        if state.target_m and tuple(state.target_m[:2]) != self.setup.target:
            self.setup.target = (state.target_m[0], state.target_m[1])   # a goal moved it
        near, nxy, motion = state.near, state.near_xy_m, state.near_motion
        self.near = {j: Kin(x_m=nxy[2 * k], y_m=nxy[2 * k + 1], theta_rad=motion[3 * k],
                            v_mps=motion[3 * k + 1], omega_radps=motion[3 * k + 2], tick=state.tick)
                     for k, j in enumerate(near[:min(len(nxy) // 2, len(motion) // 3)])
                     if j != self.robot_id}
        self.sensed = {j: k for j, k in self.near.items() if j not in lost} if lost else self.near
        if lost:
            xy = state.lost_xy_m
            radius = self.config.limits.radius_m
            self.setup.set_obstacles(self.config.obstacles + tuple(
                Obstacle(center_m=(xy[2 * k], xy[2 * k + 1]), radius_m=radius)
                for k in range(min(len(state.lost), len(xy) // 2))))

    def reform(self) -> None:
        """The formation without the robots the world lost and those this robot caught
        lying (zswarm.protocol.formation.reformed: the rest keep their slots)."""
        team = self.config.team
        live = {r["id"] for r in team["robots"]} - self.lost - set(self.flagged)
        target = self.setup.target
        self.setup = Setup.of(self.config, formation.reformed(team, live))
        self.setup.target = target
        self.memory.pop("heading", None)

    def told(self, state: RobotState) -> None:
        """The channel's decisions of the tick before ``state`` (decided then: usable from
        this tick on), and the poses parked for them."""
        tick = state.tick
        for src, seq, delay_us in zip(state.radio_from, state.radio_seq, state.radio_delay_us,
                                      strict=False):
            link = self.links.get(src)
            if link is None or seq >= tick:
                continue
            link.radio_decide(seq, None if delay_us < 0 else tick - 1 - seq, delay_us / 1000.0)
            box = self.parked.get(src)
            if box and seq in box:
                self.receive(box.pop(seq), self.parked_ns[src].pop(seq))

    def age_ms(self, j: int, state: RobotState, now_ns: int) -> float:
        """Age of the pose held from j, in simulated time (the scenario stand-in counts
        from tick -1)."""
        return (state.tick - self.known[j].tick) * self.dt_s * 1000.0

    def pose_of(self, state: RobotState, stamp_ns: int = 0) -> Pose:
        """The pose this robot publishes for ``state``: where it is, or its lie when its
        host is a compromised one (``config.attacks``, zswarm.protocol.attacks)."""
        if self.liar is None:
            return Pose(robot_id=state.robot_id, t_s=state.t_s, kin=state.kin, stamp_ns=stamp_ns)
        own = state.kin
        x, y, th, v, w = self.liar.claim(
            state.t_s, (own.x_m, own.y_m, own.theta_rad, own.v_mps, own.omega_radps),
            {j: (k.x_m, k.y_m) for j, k in self.known.items()})
        return Pose(robot_id=state.robot_id, t_s=state.t_s, stamp_ns=stamp_ns,
                    kin=Kin(x_m=x, y_m=y, theta_rad=th, v_mps=v, omega_radps=w, tick=state.tick))

    def receive(self, pose: Pose, now_ns: int = 0) -> bool:
        """A neighbour's pose as it arrives: the link-fault emulation decides whether it is
        lost, when it becomes usable and what noise it carries. True if it was kept."""
        link = self.links.get(pose.robot_id)
        if link is None:
            return False
        self.silent.discard(pose.robot_id)     # it speaks again: waited for again
        seq = pose.tick
        if not link.decided(seq):           # the world has not told the channel's decision yet
            box = self.parked.setdefault(pose.robot_id, {})
            came = self.parked_ns.setdefault(pose.robot_id, {})
            if len(box) >= self.inbox_cap.get(pose.robot_id, INBOX_POSES):
                oldest = next(iter(box))
                del box[oldest], came[oldest]
            box[seq] = pose
            came[seq] = now_ns
            return False
        duplicated = link.duplicated(seq)
        if link.faulty:
            cause = link.lost_cause(seq)
            if cause:
                self.book.received(pose.robot_id, seq, delivered=False, duplicated=duplicated,
                                   cause=cause)
                return False
            dx, dy, dth = link.noise(seq)
            if dx or dy or dth:
                k = pose.kin
                pose = msgspec.structs.replace(pose, kin=msgspec.structs.replace(
                    k, x_m=k.x_m + dx, y_m=k.y_m + dy, theta_rad=k.theta_rad + dth))
        usable, delay_ms = self.usable(link, pose, now_ns)
        self.book.received(pose.robot_id, seq, delivered=True, duplicated=duplicated,
                           delay_ms=delay_ms)
        return self.offer(pose, usable)

    def usable(self, link: Link, pose: Pose, now_ns: int) -> tuple[int, float]:
        """(when the pose may be used, its emulated delay in ms): the tick it becomes
        usable at (never before the tick after it was taken); the delay in whole ticks,
        but a channel's own part in its milliseconds (the ticks it adds are its rounding)."""
        seq = pose.tick
        usable = link.usable_from(seq) if link.faulty else seq + 1
        ticks = usable - seq - 1
        if link.radio is None:
            return usable, ticks * self.dt_s * 1000.0
        return usable, (ticks - link.radio_extra_ticks(seq)) * self.dt_s * 1000.0 + link.radio_delay_ms(seq)

    def offer(self, pose: Pose, usable_from_tick: int | None = None) -> bool:
        """Store a neighbour's pose; it may be used from ``usable_from_tick`` on (default:
        the tick after it was taken; in realtime a wall time in ns). False if it is from no
        neighbour or already stale."""
        if pose.robot_id not in self.known or pose.tick <= self.known[pose.robot_id].tick:
            return False
        usable = pose.tick + 1 if usable_from_tick is None else usable_from_tick
        box = self.inbox.setdefault(pose.robot_id, {})
        when = self.usable_at.setdefault(pose.robot_id, {})
        if len(box) >= self.inbox_cap.get(pose.robot_id, INBOX_POSES):   # bounded: the newest
            oldest = next(iter(box))
            del box[oldest], when[oldest]
        newest = next(reversed(box), -1)
        box[pose.tick] = pose
        when[pose.tick] = usable
        if pose.tick < newest:          # came out of order: both stay in tick order
            held = sorted(box.items())
            box.clear()
            box.update(held)
            times = sorted(when.items())
            when.clear()
            when.update(times)
        return True

    def _promote(self, bound: int) -> None:
        """Make usable every stored pose whose usable time (tick, or ns in realtime) has come.
        A box holds its poses in tick order (``offer``); on a FIFO link their usable times
        rise with the tick too, so the usable ones are the first few (a long delay holds
        many poses back: they are not walked every tick)."""
        for j, when in self.usable_at.items():
            if not when:
                continue
            best = None
            if j in self.reordering:
                ready = [t for t, at in when.items() if at <= bound]
                best = max(ready) if ready else None
            else:
                for t, at in when.items():
                    if at > bound:
                        break
                    best = t
            if best is None:
                continue
            box = self.inbox[j]
            if best > self.known[j].tick:
                pose = box[best]
                self.known[j] = pose.kin
                self.stamp_ns[j] = pose.stamp_ns
            while when:                       # the poses up to it: the box's first ones
                t = next(iter(when))
                if t > best:
                    break
                del when[t], box[t]

    def expected_tick(self, j: int, tick: int) -> int:
        """The tick of the pose from j that must be in hand to decide ``tick``: tick - 1,
        or on a faulty link the newest one the emulation lets through by then."""
        link = self.links[j]
        return link.expected_tick(tick) if link.faulty else tick - 1

    def missing(self, tick: int) -> list[int]:
        """Neighbours whose expected pose for ``tick`` has not come yet. Who is lost is the
        world's word (``state.lost``), not a neighbour's liveliness token: in lockstep a
        neighbour the world has not lost answered its last state, and its pose went before
        its answer; a token goes also while its session reopens after the world's stop."""
        self._promote(tick)
        return [j for j in self.watch if j not in self.lost and j not in self.flagged
                and j not in self.silent and self.known[j].tick < self.expected_tick(j, tick)]

    def decide(self, state: RobotState, now_ns: int = 0) -> Command:
        """This robot's command on ``state``. A neighbour counts until the world says it is
        lost (``state.lost``): one whose liveliness token went (its session may be reopening
        after the world's stop) keeps its last pose, aged, in the law and the filter."""
        self.note_state(state)
        self._promote(self.now(state, now_ns))
        if self.trust is not None and self.trust.check(state.tick, self.known, self.sensed, self.lost):
            self.reform()              # it caught one lying: out of its formation
        neighbours = {j: dead_reckon(k, (state.tick - k.tick) * self.dt_s)
                      for j, k in self.known.items() if j not in self.lost and j not in self.flagged}
        law_nb = (neighbours if len(self.law_watch) == len(self.watch) else
                  {j: k for j, k in neighbours.items() if j in self.law_watch})
        own = state.kin
        obs = Observation(robot_id=self.robot_id, tick=state.tick, t_s=state.t_s, dt_s=self.dt_s,
                          own=own, neighbours=law_nb, near=self.near)
        d = self.law(obs, self.setup, self.memory)
        order = [j for j in self.watch if j in neighbours]
        ages = [self.age_ms(j, state, now_ns) for j in order]
        alpha, beta = float(d.alpha_mps2), float(d.beta_radps2)
        if not (math.isfinite(alpha) and math.isfinite(beta)):
            raise LawError(f"formation.law {self.config.law!r} returned a non-finite command "
                           f"(alpha {alpha}, beta {beta}) at tick {state.tick}")
        if self.safety.on:
            d = self.filtered(own, d, neighbours, dict(zip(order, ages, strict=True)))
            alpha, beta = d.alpha_mps2, d.beta_radps2
        self.book.decided(state.tick, d, order, ages,
                          [self.transit_ms.get(j, 0.0) for j in order], filtered=self.safety.on)
        return Command(robot_id=self.robot_id, tick=state.tick, alpha_mps2=alpha,
                       beta_radps2=beta, scenario_fp=self.fingerprint)

    def filtered(self, own: Kin, law: Decision, neighbours: dict[int, Kin],
                 ages_ms: dict[int, float]) -> Decision:
        """The law's Decision through the safety filter (zswarm.agents.barrier): every robot
        the range sensor sees now (age 0), every other robot it holds a pose of (dead-reckoned
        by the pose's age, whose error bounds its row takes), and every obstacle it knows
        (the lost robots' discs among them)."""
        lag = self.command_lag_s
        others = [o if not lag else dead_reckon(o, lag) for o in self.sensed.values()]
        for j in neighbours:
            if j not in self.sensed:
                age_s = ages_ms.get(j, 0.0) / 1000.0
                k = dead_reckon(self.known[j], age_s + lag)   # reckoned as the filter's bounds take
                others.append(k.aged(age_s))
        own_error = (0.0, 0.0)
        if lag:            # itself where the command applies: its position within E of that
            own_error = (barrier.pose_error(lag, own.v_mps, own.omega_radps, safety=self.safety,
                                            limits=self.config.limits, admitted=False)[0], 0.0)
            own = dead_reckon(own, lag)
        return barrier.safe_command(own, law, others, self.setup.obstacles,
                                    safety=self.safety, limits=self.config.limits,
                                    dt_s=self.dt_s, own_error=own_error, lag_s=lag)

    @staticmethod
    def now(state: RobotState, now_ns: int) -> int:
        """The time poses are promoted at: the tick."""
        return state.tick

    def report_due(self, tick: int) -> bool:
        """A report of the ticks decided so far is due after deciding ``tick``."""
        return self.book.due(tick)

    def report(self, tick: int, *, final: bool = False, cpu_s: float = 0.0,
               rss_peak_mb: float = 0.0) -> Report:
        rep = self.book.report(tick, final=final, rejected=self.rejected, cpu_s=cpu_s,
                               rss_peak_mb=rss_peak_mb)
        if self.trust is not None and self.trust.suspects:
            rep = msgspec.structs.replace(rep, suspects=tuple(self.trust.suspects))
            self.trust.suspects = []
        return rep


class RealtimeCore(AgentCore):
    """The realtime clock: an emulated delay is in wall milliseconds from the pose's
    arrival (FIFO unless ``reorder``); pose age is wall time from the publisher's stamp
    (exact on one host; across hosts it includes the clocks' offset); a robot never waits."""
    realtime = True

    def __init__(self, config: RobotConfig) -> None:
        super().__init__(config)
        self._floor_ns: dict[int, int] = {}     # FIFO: the last usable time of each link
        self.command_lag_s = config.dt_s       # a command the world takes late applies a tick on

    def age_ms(self, j: int, state: RobotState, now_ns: int) -> float:
        if self.stamp_ns.get(j):
            return max(0.0, (now_ns - self.stamp_ns[j]) / 1e6)
        return super().age_ms(j, state, now_ns)

    def usable(self, link: Link, pose: Pose, now_ns: int) -> tuple[int, float]:
        delay_ms = link.delay_ms(pose.tick) + link.radio_delay_ms(pose.tick) if link.faulty else 0.0
        usable = now_ns + int(delay_ms * 1e6)
        if not link.params.reorder:
            usable = max(usable, self._floor_ns.get(pose.robot_id, 0))
            self._floor_ns[pose.robot_id] = usable
        return usable, (usable - now_ns) / 1e6

    def receive(self, pose: Pose, now_ns: int = 0) -> bool:
        kept = super().receive(pose, now_ns)
        if kept and pose.stamp_ns:
            self.transit_ms[pose.robot_id] = max(0.0, (now_ns - pose.stamp_ns) / 1e6)
        return kept

    def missing(self, tick: int) -> list[int]:
        return []

    @staticmethod
    def now(state: RobotState, now_ns: int) -> int:
        return now_ns


def core_for(config: RobotConfig) -> AgentCore:
    """The robot's core on its clock, chosen once."""
    return RealtimeCore(config) if config.realtime else AgentCore(config)
