"""A fork server for robot processes: it imports the robot's code (numpy, zenoh, msgpack,
the maths) once, then forks one child per robot on request. It never opens a Zenoh
session, so every fork happens before any session exists (docs/design.md: a fork after
``zenoh.open`` hangs). Each child starts its own session as a normal robot process.

Its argument: the run's scenario file, loaded once here for every robot (they fork with
it loaded). Protocol on stdin/stdout, one JSON object per line:
  in:  {"name": "robot-2", "argv": [...agents.process args...], "log": "/path/robot-2.log"}
  out: {"started": "robot-2", "pid": 1234}     and later   {"exited": 1234, "code": 0}
End of stdin: no more children; the server exits once all of them have.
"""
from __future__ import annotations

import json
import os
import queue
import select
import signal
import subprocess
import sys
import threading
import time
import traceback

import setproctitle  # read this process's argv area at import, before any fork


# --- the launcher's side ------------------------------------------------------------------
class Forked:
    """A robot process forked by the fork server, with the part of Popen's interface the
    launcher uses."""

    def __init__(self, server: ForkServer, pid: int) -> None:
        self.server, self.pid = server, pid

    def poll(self):
        return self.server.codes.get(self.pid)

    def wait(self, timeout: float | None = None):
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() > deadline:
                raise subprocess.TimeoutExpired("robot", timeout)
            time.sleep(0.01)
        return self.poll()

    def send_signal(self, sig) -> None:
        try:
            os.kill(self.pid, sig)
        except ProcessLookupError:
            pass

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


class ForkServer:
    def __init__(self, env: dict, scenario: str) -> None:
        """``scenario``: the run's scenario file, which the server loads once for every robot."""
        self.proc = subprocess.Popen([sys.executable, "-m", "zswarm.launching.forkserver", scenario], env=env,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, start_new_session=True)
        self.codes: dict[int, int] = {}
        self.started: queue.SimpleQueue = queue.SimpleQueue()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            try:
                msg = json.loads(line)
            except ValueError:
                continue
            if "started" in msg:
                self.started.put(msg)
            elif "exited" in msg:
                self.codes[msg["exited"]] = msg["code"]
        self.started.put(None)

    def start(self, name: str, argv: list[str], log: str) -> Forked:
        self.proc.stdin.write((json.dumps({"name": name, "argv": argv, "log": log}) + "\n").encode())
        self.proc.stdin.flush()
        msg = self.started.get(timeout=60)
        if msg is None:
            raise RuntimeError("the robots' fork server died")
        return Forked(self, msg["pid"])

    def close(self) -> None:
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.reader.join(5)



# --- the server ----------------------------------------------------------------------------
def _title(argv: list[str]) -> str:
    """What ps and top show for a robot: "zswarm robot 3 run RUN_ID (zswarm.agents.process ...)"."""
    opts = dict(zip(argv[::2], argv[1::2], strict=False))
    return (f"zswarm robot {opts.get('--robot', '?')} run {opts.get('--run-id', '?')} "
            f"(zswarm.agents.process {' '.join(argv)})")


def _child(req: dict) -> None:
    import zswarm.agents.process
    os.setsid()
    fd = os.open(req["log"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.close(null)
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGCHLD):
        signal.signal(sig, signal.SIG_DFL)
    sys.argv = ["zswarm.agents.process", *req["argv"]]
    setproctitle.setproctitle(_title(req["argv"]))
    code = 1
    try:
        code = zswarm.agents.process.main(req["argv"]) or 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:
        traceback.print_exc()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def _warm(sc: dict) -> None:
    """What a robot's start-up imports and computes for any robot of the run, done once
    here so that every child inherits it: the modules it imports on first use (its law's,
    the overrides', the credentials', the fingerprint's TOML writer: each compiled from
    source in every robot when no bytecode is written, PYTHONDONTWRITEBYTECODE) and the
    formation's cached solves (the slot assignment, the rigid graph). Pure: the first
    robot's config and core are built and dropped; the scenario is only read. A failure is
    left for each robot to meet and say itself. A user's law (``module:function``) is never
    imported here: its import may start threads or open files, which a fork does not carry
    into the children; each robot imports it itself."""
    import zswarm.protocol.overrides  # noqa: F401  (scn.load's, in every robot)
    import zswarm.protocol.security  # noqa: F401  (a closed run's credentials)
    from zswarm.agents.core import core_for
    from zswarm.protocol import laws
    from zswarm.protocol import scenario as scn
    from zswarm.protocol.config import robot_config
    try:
        config = robot_config(sc, scn.robot_ids(sc)[0])
        if config.law in laws.declared():
            core_for(config)
    except Exception:
        pass


def _say(obj: dict) -> None:
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def prepare(paths: list[str]) -> None:
    """What every child inherits: the robot's imports, and each scenario of ``paths``
    loaded (and warmed) once."""
    import daqp  # noqa: F401

    # and what a robot imports on first use: the slot assignment's solver (0.3-0.4 s of
    # import in each of 100 robots: ready_s_n100 read 30.6 s without it) and the filter's QP
    import scipy.optimize  # noqa: F401

    import zswarm.agents.process  # noqa: F401  (the expensive imports, done once, before any fork)
    from zswarm.protocol import scenario as scn
    for path in paths:               # each robot's `scn.load` of it: loaded once, here
        sc = scn.load_before_fork(path)
        if sc is not None:
            _warm(sc)


def main() -> int:
    prepare(sys.argv[1:])
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the launcher decides when children stop
    live: set[int] = set()
    open_in = True
    buf = b""
    while open_in or live:
        if open_in:
            ready, _, _ = select.select([0], [], [], 0.05)
            if ready:
                chunk = os.read(0, 65536)
                if not chunk:
                    open_in = False
                buf += chunk
                while b"\n" in buf:
                    line, buf = buf.split(b"\n", 1)
                    if not line.strip():
                        continue
                    req = json.loads(line)
                    sys.stdout.flush()
                    pid = os.fork()
                    if pid == 0:
                        _child(req)
                    live.add(pid)
                    _say({"started": req["name"], "pid": pid})
        else:
            select.select([], [], [], 0.05)
        while live:
            try:
                pid, status = os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                live.clear()
                break
            if pid == 0:
                break
            live.discard(pid)
            _say({"exited": pid, "code": os.waitstatus_to_exitcode(status)})
    return 0


if __name__ == "__main__":
    sys.exit(main())
