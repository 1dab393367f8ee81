"""The run's flags checked before a run directory exists (a mistake leaves nothing
behind), and the summary as the commands print it: shared by ``zswarm run`` (zswarm.cli)
and ``zswarm world`` / ``zswarm agents`` (zswarm.launching.hosts), which import this and
not each other."""
from __future__ import annotations

import os
import sys


class UsageError(Exception):
    """A mistake in the command's flags or input: one line, exit status 2."""


def ros2_args_of(args, sc: dict) -> list[str]:
    """--ros2 and its options, --goals: checked, as the world's arguments. Before the run
    directory exists: a mistake leaves nothing behind."""
    out: list[str] = []
    if args.goals:
        from zswarm.world.goals import GOAL_BOUND_M, GoalsError, check_goal, read_goals
        try:
            goals = read_goals(args.goals)
        except GoalsError as exc:
            raise UsageError(str(exc)) from None
        from zswarm.protocol.config import obstacles_of
        obstacles = obstacles_of(sc)
        for g in goals:
            why = check_goal(g.x_m, g.y_m, obstacles, GOAL_BOUND_M)
            if why:
                raise UsageError(f"--goals {args.goals}: tick {g.tick}: {why}")
        out += ["--goals", os.path.abspath(args.goals)]
    ros_flags = args.ros_endpoint or args.ros_connect or args.ros2_goals or args.ros_domain
    if not args.ros2:
        if ros_flags:
            raise UsageError("--ros-domain, --ros-endpoint, --ros-connect and --ros2-goals need --ros2")
        return out
    if args.ros_endpoint and args.ros_connect:
        raise UsageError("--ros-endpoint listens, --ros-connect joins an rmw_zenohd: give one of them")
    from zswarm.world.ros2 import DEFAULT_ENDPOINT, Ros2Options
    try:
        closed_goals = args.ros2_goals and not args.open    # the secret comes with the world's bundle
        opts = Ros2Options(domain=args.ros_domain, listen=None if args.ros_connect else
                           (args.ros_endpoint or DEFAULT_ENDPOINT), connect=args.ros_connect,
                           goals=args.ros2_goals, password="checked" if closed_goals else None)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if closed_goals:
        print("ROS 2: a closed run taking goals: every ROS 2 session logs in with "
              "RUN/credentials/ros2.env (`. ros2.env` before ros2 commands)", file=sys.stderr)
    return out + opts.argv()


def view_url_of(args) -> str | None:
    """--view-url checked, or --view's own viewer started: the live view's URL (None: no
    live view). Before the run directory exists: a failure leaves nothing behind."""
    if not (args.view or args.view_url):
        return None
    if args.no_replay:
        raise UsageError("--view and --view-url need the replay (drop --no-replay)")
    if args.view and args.view_url:
        raise UsageError("--view starts a viewer of its own; --view-url names one: give one of them")
    from zswarm.world import live
    try:
        if args.view_url:
            return live.check_url(args.view_url)
        url, _ = live.spawn_viewer()
    except (ValueError, RuntimeError) as exc:
        raise UsageError(str(exc)) from None
    print(f"live view: {url}", file=sys.stderr)
    return url


def print_summary(s: dict, run_dir: str) -> None:
    from zswarm.views.runtext import summary_text
    print(summary_text(s, run_dir))
