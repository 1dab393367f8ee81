"""A fork server for robot processes: it imports the robot's code (numpy, zenoh, msgpack,
the maths) once, then forks one child per robot on request. It never opens a Zenoh
session, so every fork happens before any session exists (STACK-NOTES: a fork after
``zenoh.open`` hangs). Each child starts its own session as a normal robot process.

Protocol on stdin/stdout, one JSON object per line:
  in:  {"name": "robot-2", "argv": [...agents.process args...], "log": "/path/robot-2.log"}
  out: {"started": "robot-2", "pid": 1234}     and later   {"exited": 1234, "code": 0}
End of stdin: no more children; the server exits once all of them have.
"""
from __future__ import annotations

import json
import os
import select
import signal
import sys
import traceback

import agents.process  # noqa: F401  (the expensive imports, done once)


def _child(req: dict) -> None:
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
    sys.argv = ["agents.process", *req["argv"]]
    code = 1
    try:
        code = agents.process.main(req["argv"]) or 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:
        traceback.print_exc()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def _say(obj: dict) -> None:
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def main() -> int:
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
