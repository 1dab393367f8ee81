"""`zswarm world`, `zswarm agent`, `zswarm agents`: one swarm across several hosts.

The world runs on one host and listens; robots anywhere connect to it. `zswarm run` is
these same processes started on one host. Every host needs the same scenario file (and
the same --set overrides); the run id, which every key carries, defaults to the
scenario's name so that both sides agree without talking first.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from zswarm import IMPORT_ROOT
from zswarm.protocol import scenario as scn
from zswarm.protocol.session import SessionConfigError, client_config, hub_config

HERE = IMPORT_ROOT


def world_run_id(sc: dict, given: str | None) -> str:
    """The run's id in every key: ``given``, or the scenario's name and 8 random hex digits,
    new at each start (a message of an earlier run is on other keys: never taken)."""
    import uuid
    if given:
        return given
    name = "".join(c if c.isalnum() or c in "_-" else "-" for c in sc["name"])[:40]
    return f"{name}-{uuid.uuid4().hex[:8]}"


def agents_run_id(given: str | None, credentials: dict) -> str:
    """The run the robots join: ``--run-id``, or the one their credentials were made for
    (``credentials``: {robot: file}); an open run's robots must be told (the world prints
    it: each start of a world has its own)."""
    from zswarm.launching.options import UsageError
    from zswarm.protocol import security
    if given:
        return given
    try:
        found = {security.read_bundle(path)["run_id"] for path in credentials.values()}
    except security.CredentialsError as exc:
        raise UsageError(str(exc)) from None
    if len(found) == 1:
        return found.pop()
    if found:
        raise UsageError(f"--credentials: the files are of different runs ({', '.join(sorted(found))})")
    raise UsageError("--run-id: give the run id the world printed (\"world: run ID\"); each "
                     "start of a world has its own")


def cmd_world(args, command: str) -> int:
    from zswarm.launching import launcher, rundir
    from zswarm.launching.options import UsageError, print_summary, ros2_args_of, view_url_of
    sc = scn.load(args.scenario, args.overrides, args.seed)
    world_extra = ros2_args_of(args, sc)
    view_url = view_url_of(args)
    from zswarm.protocol import security
    try:
        conf = hub_config(args.listen, args.zenoh_config)   # refuse a bad config up front
        if args.tls:
            security.tls_hub(conf, args.tls, args.listen)
    except (SessionConfigError, security.CredentialsError) as exc:
        raise UsageError(str(exc)) from None
    try:
        run_dir = rundir.prepare(args.out, args.overwrite)
    except rundir.RunDirError as exc:
        raise UsageError(str(exc)) from None
    from zswarm.world.record import write_atomic
    path = os.path.join(run_dir, "scenario.toml")
    write_atomic(path, scn.dumps(sc))
    run_id = world_run_id(sc, args.run_id)
    print(f"world: run {run_id}, listening on {' '.join(args.listen)}; waiting for robots "
          f"{scn.robot_ids(sc)}", file=sys.stderr, flush=True)
    cmd = [sys.executable, "-m", "zswarm.world.entry", "--scenario", path, "--run-id", run_id,
           "--out", run_dir] + [a for ep in args.listen for a in ("--listen", ep)]
    from zswarm.protocol.session import beyond_loopback
    wide = beyond_loopback(args.listen)
    if args.open and wide:
        print(f"zswarm: warning: an open run listening beyond loopback ({' '.join(wide)}): any host "
              "that reaches it can publish as any robot; drop --open for a closed run",
              file=sys.stderr, flush=True)
    if not args.open:
        ids = scn.robot_ids(sc)
        bundle = security.make_bundle(run_id, ids)
        if "--ros2-goals" in world_extra:             # the ROS 2 side's own secret
            security.add_ros2(bundle)
        where = security.write_credentials(run_dir, bundle, ids)
        cmd += ["--credentials", os.path.join(where, "world.json")]
        print(f"world: closed run; each robot host needs its robots' files of {where} "
              f"(robot-<id>.json, its own secret only): zswarm agent --credentials "
              f"robot-<id>.json, or zswarm agents --credentials DIR", file=sys.stderr, flush=True)
    if args.zenoh_config:
        cmd += ["--zenoh-config", args.zenoh_config]
    if args.tls:
        cmd += ["--tls", os.path.abspath(args.tls)]
    if args.no_replay:
        cmd.append("--no-replay")
    if view_url:
        cmd += ["--view-url", view_url]
    cmd += world_extra
    env = dict(os.environ, PYTHONPATH=HERE, ZSWARM_COMMAND=command)
    with open(os.path.join(run_dir, "logs", "world.log"), "wb") as log:
        proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)
        code, interrupted = _wait(proc)
    # interrupted while it still started (a loaded machine): no summary of its own
    summary = launcher.read_summary(run_dir, "interrupted before the world had started"
                                    if interrupted else None)
    summary.setdefault("processes", {}).setdefault("world", {})["exit_code"] = code
    if interrupted and summary.get("status") == "failed" and not os.path.exists(
            os.path.join(run_dir, "summary.json")):
        summary["status"], code = "interrupted", 130
    from zswarm.world.record import write_json_atomic
    write_json_atomic(os.path.join(run_dir, "summary.json"), summary)
    print_summary(summary, run_dir)
    code = {0: 0, 130: 130}.get(code, 1)
    if code == 1:
        print(f"zswarm: error: run failed: {summary.get('reason') or 'see the logs'}", file=sys.stderr)
    return code


def _wait(proc: subprocess.Popen) -> tuple[int, bool]:
    """(the process's exit code, whether Ctrl-C or SIGTERM was passed on to it)."""
    passed = []

    def forward(signum, frame):
        passed.append(signum)
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    old = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return proc.wait(), bool(passed)
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def credentials_of(given: str, robot_id: int) -> str:
    """A robot's credentials file: ``given`` itself, or its robot-<id>.json when ``given``
    is a directory (`zswarm agents --credentials DIR` reads only its robots' files)."""
    from zswarm.launching.options import UsageError
    from zswarm.protocol import security
    if os.path.isdir(given):
        path = security.robot_file(given, robot_id)
        if not os.path.exists(path):
            raise UsageError(f"--credentials {given}: no file for robot {robot_id} "
                             f"({os.path.basename(path)})")
        return os.path.abspath(path)
    if not os.path.exists(given):
        raise UsageError(f"--credentials {given}: no such file or directory")
    return os.path.abspath(given)


def cmd_agents(args, robots: list[int]) -> int:
    """Start robot processes on this host; wait for all of them; forward Ctrl-C."""
    from zswarm.launching.options import UsageError
    sc = scn.load(args.scenario, args.overrides, args.seed)
    ids = scn.robot_ids(sc)
    for rid in robots:
        if rid not in ids:
            raise UsageError(f"--robot: no robot has id {rid} in {args.scenario} (ids: {ids})")
    from zswarm.protocol import security
    try:
        for rid in robots:
            conf = client_config(args.connect, path=args.zenoh_config)
            if args.tls:
                security.tls_client(conf, args.tls, args.connect, rid)
    except (SessionConfigError, security.CredentialsError) as exc:
        raise UsageError(str(exc)) from None
    creds = {rid: credentials_of(args.credentials, rid) for rid in robots} if args.credentials else {}
    run_id = agents_run_id(args.run_id, creds)
    from zswarm.launching.launcher import ONE_THREAD_VARS
    env = dict(os.environ, PYTHONPATH=HERE, ZSWARM_CWD=os.getcwd())
    for var in ONE_THREAD_VARS:
        env.setdefault(var, "1")
    procs = []
    for rid in robots:
        cmd = [sys.executable, "-m", "zswarm.agents.process", "--scenario", os.path.abspath(args.scenario),
               "--robot", str(rid), "--run-id", run_id] + \
              [a for ep in args.connect for a in ("--connect", ep)] + \
              [a for o in args.overrides for a in ("--set", o)]
        if args.seed is not None:
            cmd += ["--seed", str(args.seed)]
        if args.zenoh_config:
            cmd += ["--zenoh-config", args.zenoh_config]
        if args.credentials:
            cmd += ["--credentials", creds[rid]]
        if args.tls:
            cmd += ["--tls", os.path.abspath(args.tls)]
        procs.append((rid, subprocess.Popen(cmd, env=env, start_new_session=True)))
    print(f"agents: robots {robots} of run {run_id} connecting to {' '.join(args.connect)}",
          file=sys.stderr, flush=True)

    interrupted = []

    def forward(signum, frame):
        interrupted.append(signum)
        for _, p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
    old = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        codes: dict[int, int] = {}
        while len(codes) < len(procs):          # each exit said as it happens
            for rid, p in procs:
                code = p.poll()
                if rid in codes or code is None:
                    continue
                codes[rid] = code
                if code and not interrupted:
                    how = (f"killed by {signal.Signals(-code).name}" if -code in signal.valid_signals()
                           else f"exited with code {code}")
                    print(f"agents: robot {rid} process {how}", file=sys.stderr, flush=True)
            time.sleep(0.05)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    if interrupted:
        print(f"agents: interrupted; robots exited with {codes}", file=sys.stderr)
        return 130
    bad = {rid: c for rid, c in codes.items() if c != 0}
    if bad:
        print(f"zswarm: error: robots exited with {bad}", file=sys.stderr)
        return 1
    return 0
