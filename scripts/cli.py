"""The `zswarm` command.

Exit status: 0 the run completed (arrived, stalled or timed out) and its files are whole; 1 the run
failed; 2 invalid input (scenario, flags); 130 interrupted, files still whole.
"""
from __future__ import annotations

import argparse
import os
import shlex
import signal
import sys

# Ctrl-C while the modules load (numpy, the slow part of start-up) is noted, not raised:
# a KeyboardInterrupt raised inside an extension module's own start-up can leave the
# interpreter to end by SIGINT (-2) even after it is caught, where nothing has begun.
# Every later Ctrl-C is noted too, then raised (interrupted_while_loading)
_INTERRUPTS: list = []
signal.signal(signal.SIGINT, lambda signum, frame: _INTERRUPTS.append(signum))

from zswarm.api import check_law  # noqa: E402  (the CLI is a layer over the API)
from zswarm.launching.options import (  # noqa: E402  (the run's flags, checked)
    UsageError,
    print_summary,
    ros2_args_of,
    view_url_of,
)
from zswarm.protocol import scenario as scn  # noqa: E402

EXIT_INVALID = 2


def figure_formats(text: str) -> tuple:
    """--format's value: "png,pdf,svg" (argparse's type: one line on a bad name)."""
    from zswarm.views.figures import parse_formats
    try:
        return parse_formats(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


class Parser(argparse.ArgumentParser):
    def error(self, message):   # one line, exit 2, no usage dump
        raise UsageError(message)


def _version() -> str:
    from importlib import metadata
    try:
        return metadata.version("zswarm")
    except metadata.PackageNotFoundError:
        return "(not installed)"


def build_parser() -> Parser:
    ap = Parser(prog="zswarm", description="Distributed formation-control swarm over Zenoh.")
    ap.add_argument("--version", action="version", version=f"zswarm {_version()}")
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=Parser)
    run = sub.add_parser("run", help="run a scenario: one world process and one process per robot")
    run.add_argument("scenario", help="scenario TOML file")
    run.add_argument("--out", required=True, help="run directory to create")
    run.add_argument("--overwrite", action="store_true", help="replace a non-empty --out")
    run.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                     help="override a scenario field (dotted path, TOML value), repeatable")
    run.add_argument("--seed", type=int, help="override the scenario seed")
    run.add_argument("--no-replay", action="store_true", help="do not write replay.rrd")
    run.add_argument("--no-figures", action="store_true", help="do not write figures/")
    run.add_argument("--no-mcap", action="store_true",
                     help="do not write run.mcap (`zswarm export` writes it later)")
    run.add_argument("--format", type=figure_formats, default=("png", "svg"), metavar="png,pdf,svg",
                     help="figure formats (comma-separated; default png,svg)")
    run.add_argument("--view", action="store_true",
                     help="spawn a rerun viewer and stream the run to it live (replay.rrd is written too)")
    run.add_argument("--view-url", metavar="URL",
                     help="stream live to a rerun viewer or gRPC server already running, "
                          "e.g. rerun+http://HOST:9876/proxy")
    run.add_argument("--quiet", action="store_true", help="no progress line")
    run.add_argument("--open", action="store_true",
                     help="no per-run credentials and access policy (anyone on the router may publish)")
    run.add_argument("--zenoh-config", metavar="FILE",
                     help="a standard Zenoh JSON5 config for every process; ours fills what it leaves unset")
    world = sub.add_parser("world", help="run the world of a swarm whose robots connect from elsewhere")
    world.add_argument("scenario")
    world.add_argument("--listen", action="append", required=True, metavar="ENDPOINT",
                       help="e.g. tcp/0.0.0.0:7447 (repeatable)")
    world.add_argument("--out", required=True)
    world.add_argument("--overwrite", action="store_true")
    world.add_argument("--no-replay", action="store_true")
    world.add_argument("--view", action="store_true", help="spawn a rerun viewer and stream to it live")
    world.add_argument("--view-url", metavar="URL", help="stream live to a rerun viewer already running")
    world.add_argument("--open", action="store_true",
                       help="no credentials and access policy (anyone on the router may publish)")
    for p in (run, world):
        p.add_argument("--ros2", action="store_true",
                       help="the run live on ROS 2: a node /zswarm on rmw_zenoh's wire (odometry, "
                            "/tf, /clock, markers, events); see docs/running.md")
        p.add_argument("--ros-domain", type=int, default=0, metavar="N", help="ROS domain id (default 0)")
        p.add_argument("--ros-endpoint", metavar="ENDPOINT",
                       help="where ROS 2 tools connect to it, as to rmw_zenohd (default tcp/localhost:7447)")
        p.add_argument("--ros-connect", metavar="ENDPOINT",
                       help="join an rmw_zenohd already running there instead of listening")
        p.add_argument("--ros2-goals", action="store_true",
                       help="take goals on /swarm/goal (geometry_msgs/msg/PoseStamped): the target moves")
        p.add_argument("--goals", metavar="FILE",
                       help="move the target at these ticks (a run's goals.csv: tick,x_m,y_m)")
    agent = sub.add_parser("agent", help="run one robot process that connects to a world")
    agent.add_argument("scenario")
    agent.add_argument("--robot", type=int, required=True)
    agents = sub.add_parser("agents", help="run several robot processes that connect to a world")
    agents.add_argument("scenario")
    agents.add_argument("--robots", required=True, help="comma-separated ids, e.g. 2,3")
    for p in (agent, agents):
        p.add_argument("--connect", action="append", required=True, metavar="ENDPOINT",
                       help="the world's endpoint, e.g. tcp/HOST:7447 (repeatable)")
    for p in (world, agent, agents):
        p.add_argument("--run-id", help="the run's id in every key (world: default the scenario "
                                        "name and 8 random hex digits, new at each start; robots: "
                                        "the world's, read from --credentials when not given)")
        p.add_argument("--zenoh-config", metavar="FILE",
                       help="a standard Zenoh JSON5 config; ours fills what it leaves unset")
        p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
        p.add_argument("--seed", type=int)
    for p in (world, agent, agents):
        p.add_argument("--tls", metavar="DIR",
                       help="mutual TLS with the certificates of `zswarm certs` (tls/ endpoints): "
                            "this host's folder of them")
        p.add_argument("--allow-readable-secrets", action="store_true",
                       help="take credential and key files that others can read (refused "
                            "otherwise, as ssh refuses such a key)")
    certs = sub.add_parser("certs", help="make a CA and the world's and robots' certificates "
                                         "for mutual TLS")
    certs.add_argument("dir")
    certs.add_argument("--world-host", required=True,
                       help="the name or address robots connect to (checked against the certificate)")
    certs.add_argument("--robots", required=True, help="comma-separated ids, e.g. 1,2,3")
    for p in (agent, agents):
        p.add_argument("--credentials", metavar="PATH",
                       help="closed runs: the robot's own file from the world's credentials/ "
                            "(robot-<id>.json); for agents, that directory (its robots' files)")
    check = sub.add_parser("check", help="validate a scenario and print it resolved")
    check.add_argument("scenario")
    check.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    check.add_argument("--seed", type=int)
    cmp = sub.add_parser("compare", help="runs side by side: compare.rrd and compare.json")
    cmp.add_argument("runs", nargs="+", metavar="RUN_DIR")
    cmp.add_argument("--out", required=True)
    mg = sub.add_parser("margin", help="the largest value of one key at which runs still pass "
                                       "a criterion (bisection per seed, lockstep)")
    mg.add_argument("scenario")
    mg.add_argument("--vary", required=True, action="append", metavar="KEY",
                    help="a dotted key, e.g. network.delay_ms; twice: the boundary curve")
    mg.add_argument("--range", required=True, action="append", metavar="LO:HI")
    mg.add_argument("--scan2", type=int, default=5, help="values of the second key (default 5)")
    mg.add_argument("--seeds", type=int, default=1)
    mg.add_argument("--require", default=None, metavar="CHECKS",
                    help="arrived, no-collision, formation-error<=X, shape-error<=X, lphi-error<=X "
                         "(comma-separated; default arrived,no-collision,formation-error<=0.1)")
    mg.add_argument("--resolution", type=float, help="bisect until this close (default: range/64)")
    mg.add_argument("--scan", type=int, default=5, help="values of the coarse scan (default 5)")
    mg.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    mg.add_argument("--parallel", type=int, default=2)
    mg.add_argument("--out", required=True)
    fam = sub.add_parser("family", help="a success rate over random formations nobody tuned "
                                        "(in process; table and JSON)")
    fam.add_argument("--members", type=int, default=48, help="formations to draw (default 48)")
    fam.add_argument("--seed", type=int, default=1, help="the draw: equal seeds, equal members")
    fam.add_argument("--n", default="5,10,20,50,100", metavar="N,N,...",
                     help="robot counts the members cycle through (default 5,10,20,50,100)")
    fam.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                     help="applied to every member")
    fam.add_argument("--jobs", type=int, default=2, help="members at once (default 2)")
    fam.add_argument("--json", dest="json_path", metavar="FILE",
                     help="also write the figures and every member's row")
    sw = sub.add_parser("sweep", help="run a grid of overrides x seeds; results table and plots")
    sw.add_argument("sweep_file")
    sw.add_argument("--out", required=True, help="sweep directory (re-run to resume)")
    sw.add_argument("--parallel", type=int, help="runs at once (default from the sweep file)")
    for p in (mg, sw):
        p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="run each run as a task on this Dask distributed scheduler's workers")
        p.add_argument("--collect", action="store_true",
                       help="with --scheduler: workers send each finished run back as an archive "
                            "(no shared filesystem needed)")
    bench = sub.add_parser("bench", help="measure what the framework costs (prints a table)")
    bench.add_argument("--quick", action="store_true", help="a short run: fewer N, fewer ticks")
    bench.add_argument("--json", dest="json_path", metavar="FILE", help="also write the figures")
    bench.add_argument("--trace", action="store_true",
                       help="only print where a tick goes (swarm_10 lockstep, timestamps the code keeps)")
    bench.add_argument("--scale", action="store_true",
                       help="only the scale table: realtime N = 10, 30, 100 at 10, 20, 50 Hz beside "
                            "the plain loop (pose age p99, late commands; about 6 minutes)")
    shipped = sub.add_parser("scenarios", help="list the scenarios that ship with zswarm, or "
                                               "copy them into a folder")
    shipped.add_argument("--copy", metavar="DIR", help="copy them into DIR (files there are kept)")
    keys = sub.add_parser("keys", help="print the reference of every scenario key (docs/scenario-keys.md)")
    keys.add_argument("--json-schema", action="store_true",
                      help="print the scenario's JSON Schema instead (docs/scenario.schema.json)")
    sub.add_parser("detect", help="measure fault detection times (robot killed, hung; world killed)")
    rep = sub.add_parser("report", help="write paper-style figures into RUN_DIR/figures")
    rep.add_argument("run_dir")
    rep.add_argument("--format", type=figure_formats, default=("png", "svg"), metavar="png,pdf,svg",
                     help="figure formats (comma-separated; default png,svg)")
    from zswarm.views import outputs
    exp = sub.add_parser("export", help="write a run in another format (default MCAP for Foxglove and "
                                        "ROS 2 tools: RUN_DIR/run.mcap)")
    exp.add_argument("run_dir")
    exp.add_argument("--format", default="mcap", metavar="NAME",
                     help=f"the output: {', '.join(outputs.names())} (default mcap; each a module "
                          "of zswarm.views.outputs)")
    exp.add_argument("--out", metavar="FILE", help="where (default RUN_DIR/ and the output's file name)")
    play = sub.add_parser("replay", help="open a run's replay.rrd in the rerun viewer")
    play.add_argument("run_dir")
    play.add_argument("--check", action="store_true",
                      help="headless: print what the file holds; non-zero if it is not valid")
    return ap


def interrupted_while_loading() -> bool:
    """Whether Ctrl-C came while the modules loaded; from now on each is noted, then raises
    KeyboardInterrupt."""
    signal.signal(signal.SIGINT, _note_and_raise)
    return bool(_INTERRUPTS)


def _note_and_raise(signum, frame):
    _INTERRUPTS.append(signum)
    raise KeyboardInterrupt


def main(argv=None) -> int:
    """The command; ``argv`` None: as a program (the console script, ``python -m``)."""
    code = _main(sys.argv[1:] if argv is None else argv)
    if code == 130 and argv is None:
        # interrupted, every file already whole: end now, with 130. (A KeyboardInterrupt
        # that passed out of code an extension module ran (probably zenoh's import)
        # makes the interpreter end by SIGINT, -2, even though it was caught.)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    return code


def _main(argv: list) -> int:
    try:
        if interrupted_while_loading():     # Ctrl-C while still starting: nothing begun
            raise KeyboardInterrupt
        args = build_parser().parse_args(argv)
        if getattr(args, "allow_readable_secrets", False):      # for its child processes too
            from zswarm.protocol.security import ALLOW_READABLE_ENV
            os.environ[ALLOW_READABLE_ENV] = "1"
        if args.cmd == "run":
            return cmd_run(args, argv)
        if args.cmd == "world":
            from zswarm.launching import hosts
            return hosts.cmd_world(args, "zswarm " + " ".join(shlex.quote(a) for a in argv))
        if args.cmd in ("agent", "agents"):
            from zswarm.launching import hosts
            if args.cmd == "agent":
                robots = [args.robot]
            else:
                try:
                    robots = [int(x) for x in args.robots.split(",") if x.strip()]
                except ValueError:
                    raise UsageError(f"--robots: expected ids like 2,3, got {args.robots!r}") from None
            return hosts.cmd_agents(args, robots)
        if args.cmd == "check":
            sc = load_checked(args)
            print(scn.dumps(sc), end="")
            return 0
        if args.cmd == "certs":
            from zswarm.launching import certs
            try:
                ids = [int(x) for x in args.robots.split(",") if x.strip()]
                return certs.main(args.dir, args.world_host, ids)
            except ValueError as exc:
                raise UsageError(str(exc) if isinstance(exc, certs.CertError) else
                                 f"--robots: expected ids like 1,2,3, got {args.robots!r}") from None
        if args.cmd == "scenarios":
            from zswarm import scenarios as shipped
            if args.copy:
                try:
                    written = shipped.copy_to(args.copy)
                except OSError as exc:
                    raise UsageError(f"--copy {args.copy}: {exc.strerror or exc}") from None
                kept = len(shipped.names()) - len(written)
                print(f"copied {len(written)} scenarios into {args.copy}"
                      + (f" ({kept} already there, kept)" if kept else ""))
                return 0
            for name in shipped.names():
                print(f"{name:28s} {shipped.describe(name)}")
            print(f"(in {shipped.HERE}; zswarm run <that folder>/NAME, or --copy DIR to edit them)")
            return 0
        if args.cmd == "keys":
            from zswarm.protocol.scenario_keys import json_schema, reference
            print(json_schema() if args.json_schema else reference(), end="")
            return 0
        if args.cmd == "compare":
            from zswarm.experiments import compare
            try:
                return compare.main(args.runs, args.out)
            except compare.CompareError as exc:
                raise UsageError(str(exc)) from None
        if args.cmd == "family":
            from zswarm.experiments import family
            try:
                family.main(members=args.members, seed=args.seed, overrides=args.overrides,
                            jobs=args.jobs, json_path=args.json_path,
                            sizes=family.parse_sizes(args.n))
                return 0
            except family.FamilyError as exc:
                raise UsageError(str(exc)) from None
        from zswarm.experiments.engine import EngineError
        if args.cmd == "margin":
            from zswarm.experiments import margin
            try:
                return margin.main(args.scenario, args.vary, args.range, args.out, seeds=args.seeds,
                                   require=args.require or margin.DEFAULT_CRITERION,
                                   resolution=args.resolution, scan=args.scan, scan2=args.scan2,
                                   overrides=args.overrides, parallel=args.parallel,
                                   scheduler=args.scheduler, collect=args.collect)
            except (margin.MarginError, EngineError) as exc:
                raise UsageError(str(exc)) from None
        if args.cmd == "sweep":
            from zswarm.experiments import sweeps
            try:
                return sweeps.main(args.sweep_file, args.out, args.parallel,
                                   scheduler=args.scheduler, collect=args.collect)
            except (sweeps.SweepError, EngineError) as exc:
                raise UsageError(str(exc)) from None
        if args.cmd == "bench" and args.scale:
            from zswarm.benches import scale
            return scale.main(args.quick, args.json_path)
        if args.cmd == "bench":
            from zswarm.benches import bench
            return bench.main(args.quick, args.json_path, trace=args.trace)
        if args.cmd == "detect":
            from zswarm.benches import detect
            return detect.main()
        if args.cmd == "report":
            from zswarm.views import figures
            return figures.main(args.run_dir, args.format)
        if args.cmd == "export":
            from zswarm.views import outputs
            try:
                print(f"wrote {outputs.write(args.format, args.run_dir, args.out)}")
            except (outputs.OutputError, OSError) as exc:
                raise UsageError(str(exc)) from None
            return 0
        if args.cmd == "replay":
            from zswarm.views import replay
            return replay.main(args.run_dir, check=args.check)
    except (scn.ScenarioError, UsageError) as exc:
        print(f"zswarm: error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        print("zswarm: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:              # `zswarm replay RUN --check | head`: the reader left
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception:
        # a Ctrl-C raised inside an extension module's start-up comes out as that module's
        # own error (scipy's, loaded when a run's slots are first assigned: ImportError
        # "initialization failed"); one was noted, so that is what this error is
        if not _INTERRUPTS:
            raise
        print("zswarm: interrupted", file=sys.stderr)
        return 130
    return EXIT_INVALID


def load_checked(args) -> dict:
    """The scenario as `run` takes it: the schema's checks, then the law's name."""
    sc = scn.load(args.scenario, args.overrides, args.seed)
    check_law(sc)
    return sc


def cmd_run(args, argv) -> int:
    from zswarm.launching import launcher, rundir
    sc = load_checked(args)
    world_extra = ros2_args_of(args, sc)
    if args.zenoh_config:
        from zswarm.protocol import security
        from zswarm.protocol.session import (
            SessionConfigError,
            client_config,
            hub_config,
        )
        try:
            hub_config(["tcp/127.0.0.1:0"], args.zenoh_config)
            conf = client_config(["tcp/127.0.0.1:0"], path=args.zenoh_config)
            if not args.open:
                security.check_closed_client(conf)
        except (SessionConfigError, security.CredentialsError) as exc:
            raise UsageError(str(exc)) from None
    view_url = view_url_of(args)
    try:
        run_dir = rundir.prepare(args.out, args.overwrite)
    except rundir.RunDirError as exc:
        raise UsageError(str(exc)) from None
    command = "zswarm " + " ".join(shlex.quote(a) for a in argv)
    from zswarm.world.record import WriteFailed
    try:
        code, summary = launcher.run(sc, run_dir, replay=not args.no_replay, quiet=args.quiet,
                                     command=command, closed=not args.open,
                                     zenoh_config=args.zenoh_config, view_url=view_url,
                                     world_extra=world_extra)
    except WriteFailed as exc:          # before any process started: the folder is unusable
        print(f"zswarm: error: {exc}", file=sys.stderr)
        return 1
    if code in (0, 130):
        from zswarm.views import after_run
        for warning in after_run(run_dir, figures=None if args.no_figures else args.format,
                                 mcap=not args.no_mcap):
            print(f"zswarm: warning: {warning}", file=sys.stderr)
    print_summary(summary, run_dir)
    if code == 1:
        print(f"zswarm: error: run failed: {summary.get('reason') or 'see the logs'}", file=sys.stderr)
    return code


if __name__ == "__main__":
    # `python -m zswarm.cli` runs this file as __main__; the modules it calls raise
    # zswarm.cli's own UsageError, so the run goes through that module, not this copy
    from zswarm import cli
    if _INTERRUPTS:                         # noted by this copy, before the module's own
        cli._INTERRUPTS += _INTERRUPTS
    sys.exit(cli.main())
