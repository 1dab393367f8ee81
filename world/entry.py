"""The world process's entry point: arguments, its session (router, credentials, TLS), and
the world shell (zswarm.world.process) run inside it.

    python -m zswarm.world.entry --scenario RUN/scenario.toml --listen tcp/127.0.0.1:7447 \
        --out RUN --run-id ID

Exit status: 0 the run completed (arrived or timed out), 1 it failed (robots never
joined, every robot lost), 130 interrupted (SIGINT/SIGTERM); the files are whole in
every case.
"""
from __future__ import annotations

import argparse
import gc
import signal
import sys
from typing import Any

import zenoh

from zswarm.protocol import scenario as scn
from zswarm.protocol.config import world_config
from zswarm.protocol.keys import Keys
from zswarm.protocol.session import hub_config
from zswarm.world.clock import clock_for
from zswarm.world.process import EXIT, WorldShell


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="zswarm.world.entry", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--listen", action="append", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--run-id", required=True)
    ap.add_argument("--no-replay", action="store_true")
    ap.add_argument("--view-url", help="also stream the run live to a rerun viewer there")
    ap.add_argument("--zenoh-config")
    ap.add_argument("--credentials", help="credentials bundle: a closed run")
    ap.add_argument("--tls", help="directory of zswarm certs: mutual TLS")
    ap.add_argument("--ros2", action="store_true", help="the run live on ROS 2 (zswarm.world.ros2)")
    ap.add_argument("--ros2-domain", type=int, default=0)
    ap.add_argument("--ros2-listen")
    ap.add_argument("--ros2-connect")
    ap.add_argument("--ros2-goals", action="store_true")
    ap.add_argument("--goals", help="a goals file (tick,x_m,y_m): the target moves at those ticks")
    args = ap.parse_args(argv)
    from zswarm.protocol import lifetime
    lifetime.die_with_parent()   # a launcher killed outright: the world ends its files and goes
    lifetime.logs_never_raise()  # its log's disk may fill up: the run's own files say so
    lifetime.log_lines("zswarm.world", "[world] ")   # the world's modules log; shown here
    import setproctitle  # ps and top name it, as they name the robots and recorder
    setproctitle.setproctitle(f"zswarm world run {args.run_id} (zswarm.world.entry "
                              f"{' '.join(sys.argv[1:] if argv is None else argv)})")
    dictionary = None
    try:
        ros2, goals = _ros2_and_goals(args)
        sc = scn.load(args.scenario)
        keys = Keys(args.run_id)
        conf = hub_config(args.listen, args.zenoh_config, lease_ms=sc["runtime"]["world_lease_ms"])
        from zswarm.protocol import security
        if args.credentials:
            bundle = security.read_bundle(args.credentials)
            dictionary = security.secure_hub(conf, bundle, scn.robot_ids(sc),
                                             certificates=bool(args.tls))
        if args.tls:
            security.tls_hub(conf, args.tls, args.listen)
    except (scn.ScenarioError, ValueError) as exc:
        _forget(dictionary)
        print(f"world: error: {exc}", file=sys.stderr)
        return 2
    try:
        return _serve(args, sc, keys, conf, dictionary, ros2, goals)
    finally:
        _forget(dictionary)      # whatever ended the world (a SIGKILL too: security.private_file)


def _ros2_and_goals(args: argparse.Namespace) -> tuple[Any, tuple[Any, ...]]:
    """--ros2's options (None without it) and --goals' goals, checked; ValueError in one line."""
    from zswarm.world.goals import read_goals
    goals = read_goals(args.goals) if args.goals else ()
    if not args.ros2:
        return None, goals
    from zswarm.world.ros2 import DEFAULT_ENDPOINT, Ros2Options
    password = None
    if args.ros2_goals and args.credentials:      # a closed run: goals from its ROS 2 user only
        from zswarm.protocol import security
        password = security.read_bundle(args.credentials).get("ros2")
        if not isinstance(password, str):
            raise ValueError(f"--credentials {args.credentials}: no secret for the ROS 2 side, "
                             "which a closed run that takes goals needs")
    return Ros2Options(domain=args.ros2_domain, listen=None if args.ros2_connect else
                       (args.ros2_listen or DEFAULT_ENDPOINT),
                       connect=args.ros2_connect, goals=args.ros2_goals, password=password), goals


def security_zids(path: str) -> list[str]:
    """The session ids of a closed run's identities (its world.json)."""
    from zswarm.protocol import security
    return list(security.read_bundle(path).get("zids", {}).values())


def _forget(path: str | None) -> None:
    from zswarm.protocol import security
    security.forget(path)


def _serve(args: argparse.Namespace, sc: dict[str, Any], keys: Keys, conf: zenoh.Config,
           dictionary: str | None, ros2: Any, goals: tuple[Any, ...]) -> int:
    clock_for(world_config(sc)).prepare()
    try:
        shell = WorldShell(sc, keys, args.out, replay=not args.no_replay,
                           closed=bool(args.credentials), view_url=args.view_url, ros2=ros2, goals=goals)
    except RuntimeError as exc:
        print(f"world: error: {exc}", file=sys.stderr)
        return 1

    def on_signal(signum: int, frame: object) -> None:
        shell.stop_requested = True
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    with zenoh.open(conf) as session:
        # the router read its password dictionary as it opened: its descriptor closes now
        # (it was never on disk after secure_hub: security.private_file)
        _forget(dictionary)
        if dictionary is not None and args.credentials:
            shell.intake.known_zids = set(security_zids(args.credentials))
        audit = session.info.declare_transport_events_listener(shell.intake.on_transport, history=True)
        subs: list[Any] = [audit, session.declare_subscriber(keys.cmd_all, shell.intake.on_cmd),
                session.declare_subscriber(keys.report_all, shell.intake.on_report),
                *shell.pose_watch.subscribe(session),
                session.liveliness().declare_subscriber(keys.alive_robot_all, shell.intake.on_alive,
                                                        history=True)]
        token = session.liveliness().declare_token(keys.alive_world)
        print(f"[world] listening on {' '.join(args.listen)}, run {keys.run_id}", flush=True)
        gc.freeze()             # start-up's objects are never walked by a full collection
        status = shell.run(session)
        token.undeclare()
        for s in subs:
            s.undeclare()
    return EXIT[status]


if __name__ == "__main__":
    sys.exit(main())
