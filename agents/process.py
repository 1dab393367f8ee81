"""One robot's process: receives its odometry from the world, broadcasts its pose, keeps
its neighbours' poses, and publishes its command each tick.

    python -m agents.process --scenario RUN/scenario.toml --robot 2 \
        --connect tcp/127.0.0.1:7447 --run-id ID

It exits by itself when the world's liveliness token goes (the run ended or the world
died), on SIGTERM/SIGINT, or if the world never shows up within the ready timeout.
"""
from __future__ import annotations

import argparse
import os
import queue
import signal
import sys
import threading
import time

import zenoh

from agents.core import AgentCore
from agents.laws import LawError
from protocol import scenario as scn
from protocol.keys import Keys, KeyError_
from protocol.messages import Command, Pose, ProtocolError, RobotState, decode, encode
from protocol.session import client_config

class Shutdown(Exception):
    pass


class ScenarioMismatch(Exception):
    """The world runs another scenario than this robot."""


class AgentShell:
    def __init__(self, sc: dict, robot_id: int, keys: Keys) -> None:
        self.sc, self.keys, self.robot_id = sc, keys, robot_id
        self.core = AgentCore(sc, robot_id)
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.live = set(self.core.watch)
        self.world_seen = False
        self.world_gone = False
        self.stop = False
        self.rejected: dict[str, int] = {}
        self.last_tick = -1
        self.pending_tick = -1
        # poses are taken in on Zenoh's receiving thread, under this lock, without waking
        # the main thread (which it pokes only while it waits for a missing pose): one
        # wake-up per tick instead of one per neighbour
        self.lock = threading.RLock()
        self.wanting = False
        self.cpu0_s: float | None = None       # process CPU time at the first state
        self.pub_report = None

    # callbacks: decode, validate, store
    def on_state(self, sample) -> None:
        try:
            msg = decode(sample.payload.to_bytes(), RobotState)
            if msg.robot_id != self.robot_id:
                raise ProtocolError(f"state for robot {msg.robot_id} on robot {self.robot_id}'s key")
        except ProtocolError as exc:
            self.inbox.put(("bad", str(sample.key_expr), str(exc)))
            return
        self.inbox.put(("state", msg))

    def on_pose(self, sample) -> None:
        arrival_ns = time.time_ns()
        key = str(sample.key_expr)
        try:
            msg = self.keys.decode_robot_message(key, sample.payload.to_bytes(), Pose)
        except ProtocolError as exc:
            self.reject(key, str(exc))
            return
        try:
            with self.lock:
                self.take_pose(msg, arrival_ns)
                poke = self.wanting
        except Exception as exc:       # never let a bad sample kill the receiving thread
            print(f"[robot {self.robot_id}] pose from {key} not taken: {exc}", flush=True)
            return
        if poke:
            self.inbox.put(("poke",))

    def on_alive(self, sample) -> None:
        key = str(sample.key_expr)
        up = sample.kind == zenoh.SampleKind.PUT
        if key == self.keys.alive_world:
            self.inbox.put(("world", up))
            return
        try:
            self.inbox.put(("peer", self.keys.robot_id_of(key), up))
        except KeyError_:
            pass

    def handle(self, item) -> RobotState | None:
        kind = item[0]
        if kind == "state":
            msg = item[1]
            key = self.keys.state(self.robot_id)
            floor = max(self.last_tick, self.pending_tick)
            if msg.tick <= floor:
                self.reject(key, f"stale tick {msg.tick}")
                return None
            if not self.core.realtime and msg.tick != self.last_tick + 1:
                self.reject(key, f"tick {msg.tick} out of order (expected {self.last_tick + 1})")
                return None
            if self.core.realtime and msg.tick > floor + 1000:
                self.reject(key, f"tick {msg.tick} from the far future")
                return None
            return msg
        if kind == "bad":
            self.reject(item[1], item[2])
        elif kind == "world":
            if item[1]:
                self.world_seen = True
            elif self.world_seen:
                self.world_gone = True
        elif kind == "peer":
            rid, up = item[1], item[2]
            if not up and rid in self.live:
                self.live.discard(rid)
        return None

    def take_pose(self, msg: Pose, arrival_ns: int) -> None:
        """A neighbour's pose, validated before it is stored (under ``self.lock``)."""
        key = self.keys.pose(msg.robot_id)
        now = max(self.last_tick, self.pending_tick) + 1
        horizon = now + (1000 if self.core.realtime else 1)
        held = self.core.known.get(msg.robot_id)
        if held is None:
            self.reject(key, f"robot {msg.robot_id} is not a neighbour")
        elif not 0 <= msg.tick <= horizon:
            self.reject(key, f"pose tick {msg.tick} outside [0, {horizon}]")
        elif msg.tick <= held.tick or msg.tick in self.core.inbox.get(msg.robot_id, {}):
            self.reject(key, f"stale or repeated pose tick {msg.tick}")
        else:
            self.core.receive(msg, arrival_ns)

    def reject(self, key: str, why: str) -> None:
        with self.lock:
            if key not in self.rejected:
                print(f"[robot {self.robot_id}] rejected {key}: {why}", flush=True)
            self.rejected[key] = self.rejected.get(key, 0) + 1
            self.core.rejected[key] = self.rejected[key]

    def next_item(self, timeout_s: float):
        if self.stop or self.world_gone:
            raise Shutdown()
        try:
            return self.inbox.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def run(self, session: zenoh.Session) -> None:
        block = zenoh.CongestionControl.BLOCK
        pub_pose = session.declare_publisher(self.keys.pose(self.robot_id), congestion_control=block)
        pub_cmd = session.declare_publisher(self.keys.cmd(self.robot_id), congestion_control=block)
        self.pub_report = session.declare_publisher(self.keys.report(self.robot_id),
                                                    congestion_control=block)
        deadline = time.monotonic() + self.sc["runtime"]["ready_timeout_s"]
        pending: RobotState | None = None
        while True:
            if not self.world_seen and time.monotonic() > deadline:
                raise RuntimeError("the world never showed up")
            item = self.next_item(0.05)
            if item is None:
                continue
            state = self.handle(item)
            if state is None:
                continue
            self.check_scenario(state, pub_cmd)
            if self.cpu0_s is None:
                self.cpu0_s = time.process_time()
            if state.final:
                self.send_report(state.tick - 1, final=True)
                with self.lock:
                    self.last_tick = state.tick
                continue
            pending = state
            with self.lock:
                self.pending_tick = pending.tick
                self.core.note_state(pending)
            if self.core.realtime:
                self.decide_now(session, pending, pub_pose, pub_cmd)
                continue
            pub_pose.put(encode(AgentCore.pose_of(pending)))
            while True:
                with self.lock:
                    self.wanting = bool(self.core.missing(pending.tick, self.live))
                    if not self.wanting:
                        cmd = self.core.decide(pending, self.live)
                        break
                item = self.next_item(0.05)
                if item is not None:
                    self.handle(item)   # a second state while one is pending is rejected
            if self.core.report_due(pending.tick):
                self.send_report(pending.tick)
            pub_cmd.put(encode(cmd))
            with self.lock:
                self.last_tick = pending.tick

    def send_report(self, tick: int, final: bool = False) -> None:
        """Diagnostics, link counters and rejections since the last report (put before the
        command of the same tick)."""
        with self.lock:
            rep = self.core.report(tick, final=final, cpu_s=time.process_time() - self.cpu0_s)
        self.pub_report.put(encode(rep))

    def check_scenario(self, state: RobotState, pub_cmd) -> None:
        """A world running another scenario (another file, --set or --seed): answer once
        with this robot's fingerprint, so that the world can name the mismatch, and stop."""
        mine = self.core.fingerprint
        if state.scenario_fp and state.scenario_fp != mine:
            pub_cmd.put(encode(Command(robot_id=self.robot_id, tick=state.tick, alpha_mps2=0.0,
                                       beta_radps2=0.0, scenario_fp=mine)))
            raise ScenarioMismatch(
                f"this robot's scenario (fingerprint {mine}) differs from the world's "
                f"({state.scenario_fp}): start every process with the same scenario file, "
                "--set and --seed")

    def decide_now(self, session, state: RobotState, pub_pose, pub_cmd) -> None:
        """Realtime: take in what has arrived (the newest state wins), stamp and broadcast
        the pose with the session's timestamp, and answer at once."""
        while True:
            try:
                item = self.inbox.get_nowait()
            except queue.Empty:
                break
            newer = self.handle(item)
            if newer is not None and newer.final:
                self.send_report(newer.tick - 1, final=True)
                with self.lock:
                    self.last_tick = newer.tick
                return
            if newer is not None and newer.tick > state.tick:
                state = newer
        ts = session.new_timestamp()
        stamp_ns = int(ts.get_time().timestamp() * 1e9)
        pub_pose.put(encode(AgentCore.pose_of(state, stamp_ns)), timestamp=ts)
        with self.lock:
            cmd = self.core.decide(state, self.live, time.time_ns())
        if self.core.report_due(state.tick):
            self.send_report(state.tick)
        pub_cmd.put(encode(cmd))
        with self.lock:
            self.last_tick = state.tick


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="agents.process", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--robot", type=int, required=True)
    ap.add_argument("--connect", action="append", required=True)
    ap.add_argument("--run-id", required=True)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--seed", type=int)
    ap.add_argument("--zenoh-config")
    ap.add_argument("--credentials", help="credentials bundle of a closed run")
    args = ap.parse_args(argv)
    try:
        sc = scn.load(args.scenario, args.overrides, args.seed)
        keys = Keys(args.run_id)
        shell = AgentShell(sc, args.robot, keys)
        conf = client_config(args.connect, lease_ms=sc["runtime"]["robot_lease_ms"],
                             path=args.zenoh_config)
        if args.credentials:
            from protocol import security
            security.secure_client(conf, security.read_bundle(args.credentials),
                                   security.robot_user(args.robot))
    except (scn.ScenarioError, LawError, ValueError) as exc:
        print(f"robot {args.robot}: error: {exc}", file=sys.stderr)
        return 2

    def on_signal(signum, frame):
        shell.stop = True
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    code = 0
    with zenoh.open(conf) as session:
        subs = [session.declare_subscriber(keys.state(args.robot), shell.on_state)]
        # poses are taken on Zenoh's own receiving thread (indirect=False): no Python thread
        # to wake per pose; measured on swarm_30 lockstep, 8-25 % less wall and CPU a tick
        direct = zenoh.handlers.Callback
        subs += [session.declare_subscriber(keys.pose(j), direct(shell.on_pose, indirect=False))
                 for j in shell.core.watch]
        subs.append(session.liveliness().declare_subscriber(keys.alive_all, shell.on_alive,
                                                            history=True))
        token = session.liveliness().declare_token(keys.alive_robot(args.robot))
        print(f"[robot {args.robot}] pid {os.getpid()} ready: law {sc['formation']['law']}, "
              f"neighbours {shell.core.watch}", flush=True)
        try:
            shell.run(session)
        except Shutdown:
            if shell.world_gone:
                print(f"[robot {args.robot}] the world is gone: exiting", flush=True)
        except RuntimeError as exc:
            print(f"robot {args.robot}: error: {exc}", file=sys.stderr)
            code = 1
        except ScenarioMismatch as exc:
            print(f"robot {args.robot}: error: {exc}", file=sys.stderr)
            code = 2
        token.undeclare()
        for s in subs:
            s.undeclare()
    if shell.rejected:
        print(f"[robot {args.robot}] rejected messages: {shell.rejected}", flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
