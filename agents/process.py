"""One robot's process: receives its odometry from the world, broadcasts its pose, keeps
its neighbours' poses, and publishes its command each tick.

    python -m zswarm.agents.process --scenario RUN/scenario.toml --robot 2 \
        --connect tcp/127.0.0.1:7447 --run-id ID

It exits by itself when the world is gone (its token went after the run's final state, or
its endpoint refuses connections, or it did not come back within runtime.world_lease_ms:
zswarm.agents.world_watch), on SIGTERM/SIGINT, or if the world never shows up within the
ready timeout.
"""
from __future__ import annotations

import argparse
import contextlib
import gc
import logging
import os
import resource
import signal
import sys
import threading
import time
from collections.abc import Iterator

import zenoh

from zswarm.agents.clock import BLOCK, Publishers, clock_for
from zswarm.agents.core import core_for
from zswarm.agents.laws import LawError
from zswarm.agents.world_watch import WorldWatch
from zswarm.protocol import lifetime
from zswarm.protocol import scenario as scn
from zswarm.protocol.config import RobotConfig, mismatch, robot_config
from zswarm.protocol.keys import KeyError_, Keys
from zswarm.protocol.messages import Command, Pose, ProtocolError, RobotState, encode
from zswarm.protocol.session import OpeningClient, Refused, client_config

log = logging.getLogger("zswarm.robot")      # the robot's process shows it as "[robot N] ..."


class Shutdown(Exception):
    pass


class ScenarioMismatch(Exception):
    """The world runs another scenario than this robot."""



class AgentShell:
    """What both clocks share: validation of what comes in, rejections, reports, the
    scenario check, and the wake-up of a main thread blocked on its state channel."""

    def __init__(self, config: RobotConfig, keys: Keys, endpoints: tuple[str, ...] = ()) -> None:
        self.config, self.keys, self.robot_id = config, keys, config.robot_id
        self.core = core_for(config)
        self.clock = clock_for(config)(self)
        self.went: set[int] = set()            # neighbours whose token went (Zenoh's thread)
        self.again_timer: threading.Timer | None = None
        self.world = WorldWatch(endpoints, config.runtime.world_lease_ms / 1000.0, self.wake)
        self.stop = False
        self.rejected: dict[str, int] = {}
        self.last_tick = -1
        self.pending_tick = -1
        # realtime: poses are taken on Zenoh's receiving thread, under this lock
        self.lock = threading.RLock()
        self.cpu0_s: float | None = None       # process CPU time at the first state
        self.pub_report: zenoh.Publisher | None = None
        self._blocking: str | None = None      # what the main thread blocks on: "state"
        self.tracing = config.runtime.trace
        self.state_ns = 0                      # when the main thread had the current state
        self.main_ident = threading.get_ident()

    # --- waking the main thread ------------------------------------------------------
    @contextlib.contextmanager
    def blocking(self, on: str = "state") -> Iterator[None]:
        """Around a blocking receive: a stop request or the world's loss raises Shutdown
        there."""
        self._blocking = on
        try:
            self.check_stop()
            yield
        finally:
            self._blocking = None

    def on_signal(self, signum: int, frame: object) -> None:
        if signum != WAKE:
            self.stop = True
        if self._blocking and (self.stop or self.world.gone):
            raise Shutdown()

    def wake(self) -> None:
        signal.pthread_kill(self.main_ident, WAKE)

    def check_stop(self) -> None:
        if self.stop or self.world.gone:
            raise Shutdown()

    # --- callbacks: decode, validate, store ------------------------------------------
    def on_pose(self, sample: zenoh.Sample, sender: int | None = None) -> None:
        """A pose sample (``sender``: the robot whose key it came on, when known)."""
        arrival_ns = time.time_ns()
        try:           # the key is read only where it names the sender (a wildcard's sample)
            msg = self.keys.decode_robot_message(
                sample.payload.to_bytes(), Pose, robot_id=sender,
                key=str(sample.key_expr) if sender is None else None)
        except ProtocolError as exc:
            self.reject(str(sample.key_expr), str(exc))
            return
        try:
            with self.lock:
                self.take_pose(msg, arrival_ns)
        except Exception as exc:       # never let a bad sample kill the receiving thread
            log.warning("pose from %s not taken: %s", self.keys.pose(msg.robot_id), exc)

    def on_alive(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        up = sample.kind == zenoh.SampleKind.PUT
        if key == self.keys.alive_world:
            self.world.token(up)
            return
        try:
            rid = self.keys.robot_id_of(key)
        except KeyError_:
            return
        if rid in self.core.watch:
            if not up:
                self.went.add(rid)
            elif rid in self.went:        # its session reopened (a stop of the world): what
                self.went.discard(rid)    # this robot put while it was away did not reach it
                self.poses_again_soon()

    # neighbours whose sessions reopen together (a stop of the world reopens many at once)
    # share one putting-again of this robot's last poses, so many do not read as a flood
    AGAIN_AFTER_S = 0.05

    def poses_again_soon(self) -> None:
        with self.lock:
            if self.again_timer is not None:
                return
            self.again_timer = threading.Timer(self.AGAIN_AFTER_S, self._poses_again)
            self.again_timer.daemon = True
            self.again_timer.start()

    def _poses_again(self) -> None:
        with self.lock:
            self.again_timer = None
        self.clock.poses_again()

    def accept_state(self, msg: RobotState) -> RobotState | None:
        self.world.seen = True
        if msg.tick == self.last_tick and self.clock.answer_again(msg.tick):
            return None              # sent again after the world's stop: answered again
        floor = max(self.last_tick, self.pending_tick)
        if msg.tick <= floor:
            self.reject(self.keys.state(self.robot_id), f"stale tick {msg.tick}")
            return None
        problem = self.clock.state_problem(msg.tick, self.last_tick, floor)
        if problem:
            self.reject(self.keys.state(self.robot_id), problem)
            return None
        return msg

    def take_pose(self, msg: Pose, arrival_ns: int) -> None:
        """A neighbour's pose, validated before it is stored (under ``self.lock``)."""
        now = max(self.last_tick, self.pending_tick) + 1
        horizon = now + self.clock.POSE_HORIZON_TICKS
        held = self.core.known.get(msg.robot_id)
        if held is None:
            why = f"robot {msg.robot_id} is not a neighbour"
        elif not 0 <= msg.tick <= horizon:
            why = f"pose tick {msg.tick} outside [0, {horizon}]"
        elif msg.tick <= held.tick or msg.tick in self.core.inbox.get(msg.robot_id, {}):
            why = f"stale or repeated pose tick {msg.tick}"
        else:
            self.core.receive(msg, arrival_ns)
            return
        self.reject(self.keys.pose(msg.robot_id), why)

    def reject(self, key: str, why: str, count: int = 1) -> None:
        with self.lock:
            if key not in self.rejected:
                log.warning("rejected %s: %s", key, why)
            self.rejected[key] = self.rejected.get(key, 0) + count
            self.core.rejected[key] = self.rejected[key]

    # --- what both clocks send ---------------------------------------------------------
    def send_report(self, tick: int, final: bool = False) -> bytes:
        """Diagnostics, link counters and rejections since the last report (put before the
        command of the same tick). Returns what it put."""
        with self.lock:
            cpu_s = time.process_time() - (self.cpu0_s or 0.0)
            rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # KiB on Linux
            rep = self.core.report(tick, final=final, cpu_s=cpu_s, rss_peak_mb=rss_mb)
        assert self.pub_report is not None, "the report publisher is declared before the first state"
        data = encode(rep)
        self.pub_report.put(data)
        return data

    def begin(self, state: RobotState) -> None:
        """The clock began a tick on ``state`` (under the lock: realtime poses come on Zenoh's
        thread and are checked against the tick)."""
        with self.lock:
            self.pending_tick = state.tick
            self.core.note_state(state)

    def answered(self, tick: int) -> None:
        """The clock put this tick's command."""
        with self.lock:
            self.last_tick = tick

    def finish(self, state: RobotState) -> None:
        """The run ended at ``state.tick``: the final report, no command."""
        self.world.finished = True
        self.send_report(state.tick - 1, final=True)
        with self.lock:
            self.last_tick = state.tick

    def check_scenario(self, state: RobotState, pub_cmd: zenoh.Publisher) -> None:
        """A world running another scenario (another file, --set or --seed): answer once
        with this robot's fingerprint, so that the world can name the mismatch, and stop."""
        mine = self.core.fingerprint
        if state.scenario_fp and state.scenario_fp != mine:
            pub_cmd.put(encode(Command(robot_id=self.robot_id, tick=state.tick, alpha_mps2=0.0,
                                       beta_radps2=0.0, scenario_fp=mine)))
            raise ScenarioMismatch(f"the world runs {mismatch(mine, state.scenario_fp)}")

    def run(self, session: zenoh.Session) -> None:
        def publisher(key: str) -> zenoh.Publisher:
            return session.declare_publisher(key, congestion_control=BLOCK)
        pubs = Publishers(pose=publisher(self.keys.pose(self.robot_id)),
                          cmd=publisher(self.keys.cmd(self.robot_id)),
                          report=publisher(self.keys.report(self.robot_id)))
        self.pub_report = pubs.report
        deadline = time.monotonic() + self.config.runtime.ready_timeout_s
        while True:              # the loop is the shell's; the clock does its part of a tick
            self.check_stop()
            state = self.clock.next_state(deadline)
            if state is None:
                continue
            self.state_ns = time.monotonic_ns()
            self.check_scenario(state, pubs.cmd)
            if self.cpu0_s is None:
                self.cpu0_s = time.process_time()
            if state.final:
                self.clock.drain_poses()      # the last poses count in the final report
                self.finish(state)
                continue
            self.clock.tick(session, state, pubs)


WAKE = signal.SIGUSR1      # the world's token went: wakes a main thread blocked on its state


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="zswarm.agents.process", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--robot", type=int, required=True)
    ap.add_argument("--connect", action="append", required=True)
    ap.add_argument("--run-id", required=True)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--seed", type=int)
    ap.add_argument("--zenoh-config")
    ap.add_argument("--credentials", help="credentials bundle of a closed run")
    ap.add_argument("--tls", help="directory of zswarm certs: mutual TLS")
    args = ap.parse_args(argv)
    lifetime.batch_scheduling()   # before any thread starts: they all inherit it
    try:
        sc = scn.load(args.scenario, args.overrides, args.seed)
        keys = Keys(args.run_id)
        conf = client_config(args.connect, lease_ms=sc["runtime"]["robot_lease_ms"],
                             path=args.zenoh_config)
        from zswarm.protocol import security
        if args.credentials:
            security.secure_client(conf, security.read_bundle(args.credentials),
                                   security.robot_user(args.robot))
        if args.tls:
            security.tls_client(conf, args.tls, args.connect, args.robot)
    except (scn.ScenarioError, ValueError) as exc:
        print(f"robot {args.robot}: error: {exc}", file=sys.stderr)
        return 2
    def refused(why: str) -> None:          # said from the opening thread, at once
        what = ("its credentials (--credentials: this run's file for robot "
                f"{args.robot})" if args.credentials else
                "credentials: the world runs a closed run (give --credentials)")
        print(f"robot {args.robot}: error: refused: {why}; check {what}, the run id "
              f"({args.run_id}), TLS certificates, and that no other process runs as robot "
              f"{args.robot}", file=sys.stderr, flush=True)
        os._exit(1)                  # the main thread may be anywhere in its start-up

    # the session opens while the robot builds its part (the slot assignment, the law), and
    # a refusal is said as soon as the router gives it
    opening = OpeningClient(conf, args.connect, on_refused=refused)
    try:
        # parsed once; the robot keeps only its own slice of the scenario
        shell = AgentShell(robot_config(sc, args.robot), keys, tuple(args.connect))
    except (scn.ScenarioError, LawError, ValueError) as exc:
        print(f"robot {args.robot}: error: {exc}", file=sys.stderr, flush=True)
        os._exit(2)                  # the connecting thread cannot be joined
    config = shell.config

    for sig in (signal.SIGTERM, signal.SIGINT, WAKE):
        signal.signal(sig, shell.on_signal)
    lifetime.die_with_parent()
    lifetime.logs_never_raise()      # a full disk under its log never ends the robot
    lifetime.log_lines("zswarm.robot", f"[robot {args.robot}] ")
    print(f"[robot {args.robot}] connecting to {' '.join(args.connect)}", flush=True)
    try:
        session = opening.wait(stopped=lambda: shell.stop)
    except Refused as exc:           # an endpoint that takes TCP and answers nothing
        refused(str(exc))
    if session is None:
        print(f"[robot {args.robot}] stopped before it reached its world", flush=True)
        sys.stdout.flush()
        os._exit(130)
    code = 0
    with session:
        subs = shell.clock.subscribe(session)
        subs.append(session.liveliness().declare_subscriber(keys.alive_all, shell.on_alive,
                                                            history=True))
        token = session.liveliness().declare_token(keys.alive_robot(args.robot))
        print(f"[robot {args.robot}] pid {os.getpid()} ready: law {config.law}, "
              f"neighbours {shell.core.watch}", flush=True)
        # what start-up made (modules, numpy, zenoh) never needs collecting: frozen, it is
        # not walked by every full collection (robots run the same code, so they collected
        # at the same tick: in realtime every robot's command of that tick came late)
        gc.freeze()
        try:
            shell.run(session)
        except Shutdown:
            if shell.world.gone:
                print(f"[robot {args.robot}] the world is gone: exiting", flush=True)
            else:
                code = 130           # SIGINT or SIGTERM
        except RuntimeError as exc:
            print(f"robot {args.robot}: error: {exc}", file=sys.stderr)
            code = 1
        except ScenarioMismatch as exc:
            print(f"robot {args.robot}: error: {exc}", file=sys.stderr)
            code = 2
        except LawError as exc:          # a user's law gave what no robot can act on
            print(f"robot {args.robot}: error: {exc}", file=sys.stderr)
            code = 1
        token.undeclare()
        for s in subs:
            s.undeclare()
    if shell.rejected:
        print(f"[robot {args.robot}] rejected messages: {shell.rejected}", flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
