"""`zswarm run`: one world process and one process per robot on this host.

It validates the scenario before anything starts, writes the resolved scenario, starts
the world (the Zenoh hub) and the robots with ``subprocess`` (never a fork after a Zenoh
session is open), waits for every process through Zenoh liveliness, shows progress,
tears everything down (also on Ctrl-C / SIGTERM) and completes summary.json with the
processes' ids and exit codes.
"""
from __future__ import annotations

import json
import os
import queue
import signal
import socket
import subprocess
import sys
import time
import uuid

import zenoh

from zswarm import IMPORT_ROOT
from zswarm.launching.forkserver import ForkServer
from zswarm.protocol import scenario as scn
from zswarm.protocol.keys import KeyError_, Keys
from zswarm.protocol.messages import ProtocolError, Status, decode
from zswarm.protocol.session import client_config, free_tcp_endpoint, open_client
from zswarm.world.record import (
    WriteFailed,
    trim_partial_row,
    write_atomic,
    write_json_atomic,
)

EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_INTERRUPTED = 0, 1, 2, 130
# numpy's BLAS starts a thread per core at import, which doubles a process's start-up CPU
ONE_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


class Launch:
    def __init__(self, sc: dict, run_dir: str, *, replay: bool = True, quiet: bool = False,
                 command: str = "", closed: bool = True, zenoh_config: str | None = None,
                 silent: bool = False, view_url: str | None = None,
                 world_extra: tuple[str, ...] = ()) -> None:
        """``world_extra``: more arguments for the world (--ros2 and its options, --goals)."""
        self.sc, self.run_dir, self.replay, self.quiet = sc, run_dir, replay, quiet
        self.silent = silent
        self.view_url = view_url
        self.world_extra = list(world_extra)
        self.run_id = f"{sc['name'][:40]}-{uuid.uuid4().hex[:8]}".replace(".", "-")
        self.keys = Keys("".join(c if c.isalnum() or c in "_-" else "-" for c in self.run_id))
        self.endpoint = free_tcp_endpoint()
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, str] = {}
        self.events: queue.SimpleQueue = queue.SimpleQueue()
        self.alive: set[str] = set()
        self.interrupted = False
        self.command = command
        self.last_status: Status | None = None
        self.server: ForkServer | None = None
        self.t_start = time.monotonic()
        self.zenoh_config = zenoh_config
        self.bundle = None
        self.credentials_dir = None
        if closed:
            from zswarm.protocol import security
            self.bundle = security.make_bundle(self.keys.run_id, scn.robot_ids(sc))
            if "--ros2-goals" in self.world_extra:      # the ROS 2 side's own secret
                security.add_ros2(self.bundle)
            self.credentials_dir = security.write_credentials(run_dir, self.bundle,
                                                              scn.robot_ids(sc))

    # --- processes ---------------------------------------------------------------------
    def child_env(self) -> dict:
        env = dict(os.environ, PYTHONUNBUFFERED="1", ZSWARM_COMMAND=self.command,
                   ZSWARM_CWD=os.environ.get("ZSWARM_CWD", os.getcwd()))
        for var in ONE_THREAD_VARS:          # a robot's maths is tiny: no BLAS thread pool
            env.setdefault(var, "1")
        here = IMPORT_ROOT
        env["PYTHONPATH"] = here + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        return env

    def spawn(self, name: str, args: list[str]) -> None:
        log_path = os.path.join(self.run_dir, "logs", f"{name}.log")
        self.logs[name] = log_path
        with open(log_path, "wb") as log:
            self.procs[name] = subprocess.Popen([sys.executable, "-m", *args], stdout=log,
                                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                                start_new_session=True, env=self.child_env())

    def describe_exit(self, name: str, code: int) -> str:
        when = f" at t = {self.last_status.t_s:.2f} s" if self.last_status else ""
        log = os.path.relpath(self.logs[name], self.run_dir)
        if code < 0:
            try:
                how = f"killed by {signal.Signals(-code).name}"
            except ValueError:
                how = f"killed by signal {-code}"
            return f"{name} process died ({how}){when}; see {log}"
        return f"{name} exited with code {code}{when}: {self.last_line(name)}"

    def last_line(self, name: str) -> str:
        try:
            with open(self.logs[name], encoding="utf-8", errors="replace") as fh:
                lines = [ln.strip() for ln in fh if ln.strip()]
            return lines[-1] if lines else "(no output)"
        except OSError:
            return "(no log)"

    WORLD_FAILED = "[world] run failed: "

    def world_failure(self) -> str | None:
        """The reason the world gave in its log for a failed run (its last word by Zenoh,
        the done status, can be lost when it exits at once), or None."""
        try:
            with open(self.logs["world"], encoding="utf-8", errors="replace") as fh:
                said = [ln.strip() for ln in fh if ln.startswith(self.WORLD_FAILED)]
        except (OSError, KeyError):
            return None
        return said[-1][len(self.WORLD_FAILED):] if said else None

    # --- zenoh callbacks ---------------------------------------------------------------
    def on_alive(self, sample) -> None:
        key = str(sample.key_expr)
        up = sample.kind == zenoh.SampleKind.PUT
        if key == self.keys.alive_world:
            self.events.put(("alive", "world", up))
            return
        try:
            self.events.put(("alive", f"robot-{self.keys.robot_id_of(key)}", up))
        except KeyError_:
            pass

    def on_status(self, sample) -> None:
        try:
            self.events.put(("status", decode(sample.payload.to_bytes(), Status)))
        except ProtocolError:
            pass

    # --- the run -----------------------------------------------------------------------
    def common_args(self, credentials: str | None = None) -> list[str]:
        """The arguments world and robots share; ``credentials``: the process's own file
        in the run's credentials/ (world.json, robot-<id>.json)."""
        common = ["--scenario", os.path.join(self.run_dir, "scenario.toml"), "--run-id", self.keys.run_id]
        if self.credentials_dir and credentials:
            common += ["--credentials", os.path.join(self.credentials_dir, credentials)]
        if self.zenoh_config:
            common += ["--zenoh-config", self.zenoh_config]
        return common

    def start_world(self) -> None:
        world_args = ["zswarm.world.entry", *self.common_args("world.json"), "--listen", self.endpoint,
                      "--out", self.run_dir]
        if not self.replay:
            world_args.append("--no-replay")
        if self.view_url:
            world_args += ["--view-url", self.view_url]
        self.spawn("world", world_args + self.world_extra)
        # imports and loads the scenario while the world starts
        self.server = ForkServer(self.child_env(), os.path.join(self.run_dir, "scenario.toml"))

    def start_robots(self) -> None:
        """After the world's hub is up (so that a hundred robots starting at once do not
        starve the world's own start), from a fork server that imported the robot's code
        once and never opens a Zenoh session (zswarm.launching.forkserver)."""
        for rid in scn.robot_ids(self.sc):
            name = f"robot-{rid}"
            self.logs[name] = os.path.join(self.run_dir, "logs", f"{name}.log")
            own = f"robot-{rid}.json"
            self.procs[name] = self.server.start(name, [*self.common_args(own), "--robot", str(rid),
                                                        "--connect", self.endpoint], self.logs[name])

    def open_session(self, timeout_s: float):
        """Connect to the world's hub, giving up if the world dies or takes too long."""
        conf = client_config([self.endpoint], path=self.zenoh_config)
        if self.bundle:
            from zswarm.protocol import security
            security.secure_client(conf, self.bundle, "launcher")
        deadline = time.monotonic() + timeout_s

        def given_up() -> bool:            # raises: the world died, too slow, or Ctrl-C
            code = self.procs["world"].poll()
            if code is not None:
                raise RuntimeError(f"world exited with code {code} before it was ready: "
                                   f"{self.last_line('world')}")
            if time.monotonic() > deadline:
                raise RuntimeError(f"could not connect to the world at {self.endpoint} "
                                   f"within {timeout_s:g} s")
            if self.interrupted:
                raise KeyboardInterrupt
            return False
        return open_client(conf, [self.endpoint], stopped=given_up)

    def wait(self, session) -> int:
        want = {"world"} | {f"robot-{r}" for r in scn.robot_ids(self.sc)}
        ready_timeout = self.sc["runtime"]["ready_timeout_s"]
        t0 = self.t_start
        ready = False
        was_ready: set[str] = set()          # processes whose token came once
        said: set[str] = set()               # robot processes whose exit was said
        progress = Progress(self.sc, quiet=self.quiet, silent=self.silent)
        if self.sc["network"]["model"] == "ns3":
            progress.note("network.model = \"ns3\": the world is loading ns-3 (20 to 40 s)")
        while True:
            if self.interrupted:
                return self.stop_world(progress)
            try:
                item = self.events.get(timeout=0.1)
            except queue.Empty:
                item = None
            if item and item[0] == "alive":
                (self.alive.add if item[2] else self.alive.discard)(item[1])
                if item[2]:
                    was_ready.add(item[1])
            elif item and item[0] == "status":
                self.last_status = item[1]
                progress.show(item[1])
            if not ready and want <= self.alive:
                ready = True
                progress.note(f"all {len(want)} processes ready in {time.monotonic() - t0:.2f} s")
            for name, proc in self.procs.items():
                code = proc.poll()
                if code is None or name in said or name == "world":
                    continue
                if name in was_ready:        # said at once; the world loses it and goes on
                    if code != 0:
                        said.add(name)
                        progress.note(self.describe_exit(name, code)
                                      + ("" if ready else " (after it was ready, before the start)"))
                elif not ready:
                    progress.clear()
                    raise RuntimeError(self.describe_exit(name, code) + " (before it was ready)")
            if not ready:
                code = self.procs["world"].poll()
                if code is not None and "world" not in self.alive:
                    progress.clear()
                    raise RuntimeError(self.describe_exit("world", code) + " (before it was ready)")
                if time.monotonic() - t0 > ready_timeout:
                    missing = ", ".join(sorted(want - self.alive))
                    raise RuntimeError(f"{missing} did not become ready within {ready_timeout:g} s")
            code = self.procs["world"].poll()
            if code is not None:
                progress.clear()
                return code

    def stop_world(self, progress) -> int:
        progress.clear()
        proc = self.procs["world"]
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            return proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            return proc.wait()

    def teardown(self, grace_s: float = 5.0) -> None:
        """Every child gone: agents exit by themselves once the world is gone; stragglers
        get SIGTERM, then SIGKILL."""
        deadline = time.monotonic() + grace_s
        for proc in self.procs.values():
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        self.wait_for_recorder()
        for sig_name in ("SIGTERM", "SIGKILL"):
            left = [p for p in self.procs.values() if p.poll() is None]
            for p in left:
                try:
                    os.killpg(p.pid, getattr(signal, sig_name))
                except ProcessLookupError:
                    pass
            for p in left:
                try:
                    p.wait(timeout=3)
                except subprocess.TimeoutExpired:
                    pass
        if self.server is not None:
            self.server.close()

    RECORDER_GRACE_S = 20.0

    def wait_for_recorder(self) -> None:
        """A world that died leaves its recorder (in the world's process group) finishing
        replay.rrd with what it was sent: the run ends when it has (a world that ended well
        closed it already)."""
        world = self.procs.get("world")
        if world is None or world.poll() is None:
            return
        from zswarm.world import procstat
        deadline = time.monotonic() + self.RECORDER_GRACE_S
        while procstat.group_members(world.pid) and time.monotonic() < deadline:
            time.sleep(0.05)

    def finish_summary(self, failure: str | None) -> dict:
        """The world's summary with what the launcher knows (processes, repaired files),
        written back; a disk too full for it leaves the world's (or none) and says so."""
        path = os.path.join(self.run_dir, "summary.json")
        said = getattr(self, "last_status", None)          # the world's last word, by Zenoh
        if failure is None and said is not None and said.result == "failed" and said.reason:
            failure = said.reason
        summary = read_summary(self.run_dir, failure)
        repaired = {}
        for name in ("trajectory.csv", "diagnostics.csv"):
            cut = trim_partial_row(os.path.join(self.run_dir, name))
            if cut:
                repaired[name] = f"cut back to its last whole row ({cut} bytes of a row removed)"
        if repaired:
            summary["repaired_files"] = repaired
        if failure and summary.get("status") != "failed":
            summary["status"], summary["reason"] = "failed", failure
        if self.interrupted:
            summary["status"] = "interrupted"
            summary["reason"] = summary.get("reason") or "interrupted by the user"
        summary["closed"] = self.bundle is not None
        host = socket.gethostname()
        procs = summary.setdefault("processes", {})
        for name, p in self.procs.items():
            entry = procs.setdefault(name, {})
            entry.update({"pid": p.pid, "host": entry.get("host", host), "exit_code": p.poll(),
                          "log": os.path.relpath(self.logs[name], self.run_dir)})
        try:
            write_json_atomic(path, summary)
        except WriteFailed as exc:
            summary["status"] = "failed"
            summary["reason"] = summary.get("reason") or str(exc)
            if not self.silent:
                print(f"zswarm: summary.json not written: {exc}", file=sys.stderr, flush=True)
        return summary


def read_summary(run_dir: str, failure: str | None = None) -> dict:
    """The world's summary.json, or a failed one if the world wrote none."""
    try:
        with open(os.path.join(run_dir, "summary.json"), encoding="utf-8") as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return {"status": "failed", "reason": failure or "the world wrote no summary",
                "arrived": False, "collisions": [], "events": []}


class Progress:
    """One progress line: rewritten in place on a terminal, a line every few seconds else."""

    def __init__(self, sc: dict, quiet: bool, silent: bool = False) -> None:
        self.tty = sys.stderr.isatty()
        self.quiet = quiet or silent
        self.silent = silent
        self.max_time_s = sc["max_time_s"]
        self.last_print = 0.0
        self.dirty = False

    def show(self, st: Status) -> None:
        if self.quiet or st.state != "running":
            return
        line = (f"t = {st.t_s:7.2f} s / {self.max_time_s:g} s   tick {st.tick:6d}   "
                f"distance to target {st.distance_to_target_m:7.2f} m")
        if self.tty:
            sys.stderr.write("\r" + line)
            sys.stderr.flush()
            self.dirty = True
        elif time.monotonic() - self.last_print > 2.0:
            print(line, file=sys.stderr, flush=True)
            self.last_print = time.monotonic()

    def note(self, text: str) -> None:
        """A line worth keeping (readiness): printed even when the progress line is off
        (not when ``silent``: the Python API's runs print nothing)."""
        if self.silent:
            return
        self.clear()
        print(text, file=sys.stderr, flush=True)

    def clear(self) -> None:
        if self.dirty:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self.dirty = False


def run(sc: dict, run_dir: str, *, replay=True, quiet=False, command="", closed=True,
        zenoh_config=None, silent=False, view_url=None, world_extra=()) -> tuple[int, dict]:
    """Run a scenario; returns (exit status, summary). ``view_url``: also stream it live to
    the rerun viewer there (it needs the replay); ``world_extra``: more arguments for the
    world (Launch)."""
    write_atomic(os.path.join(run_dir, "scenario.toml"), scn.dumps(sc))
    launch = Launch(sc, run_dir, replay=replay, quiet=quiet, command=command, closed=closed,
                    zenoh_config=zenoh_config, silent=silent, view_url=view_url,
                    world_extra=tuple(world_extra))

    def on_signal(signum, frame):
        launch.interrupted = True
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    failure = None
    world_code = None
    session = None
    try:
        launch.start_world()
        session = launch.open_session(sc["runtime"]["ready_timeout_s"])
        subs = [session.liveliness().declare_subscriber(launch.keys.alive_all, launch.on_alive,
                                                        history=True),
                session.declare_subscriber(launch.keys.status, launch.on_status)]
        launch.start_robots()
        world_code = launch.wait(session)
        for s in subs:
            s.undeclare()
    except KeyboardInterrupt:
        launch.interrupted = True
        world_code = launch.stop_world(Progress(sc, True))
    except RuntimeError as exc:
        failure = str(exc)
    finally:
        if session is not None:
            session.close()
        if failure:
            launch.stop_world(Progress(sc, True))
        launch.teardown()
        for s, h in old.items():
            signal.signal(s, h)
    if world_code not in (None, 0, 130) and not failure:
        said = launch.last_status
        failure = (said.reason if said is not None and said.result == "failed" and said.reason
                   else launch.world_failure() or launch.describe_exit("world", world_code))
    summary = launch.finish_summary(failure)
    if launch.interrupted:
        return EXIT_INTERRUPTED, summary
    if failure or summary.get("status") == "failed":
        return EXIT_FAILED, summary
    return EXIT_OK, summary
