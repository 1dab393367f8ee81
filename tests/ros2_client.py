"""A ROS 2 client nobody here wrote, for the tests: zenoh-ros2-sdk (pure Python, on
rmw_zenoh's wire) subscribes to a run's odometry, clock and events, asks the graph who
is there (liveliness), and may send a goal. Its own process (the sdk keeps one session
per process); it writes what it saw as JSON.

    python tests/ros2_client.py --port P --defs DIR --robots 1,2,3 --out OUT.json \
        [--goal X,Y --goal-after N] [--seconds S]

It prints "started", waits for the bridge's router to listen, prints "subscribed" once its
subscriptions are declared, and ends once odometry has
stopped coming for --idle seconds (the run has ended), after --seconds, or on SIGTERM.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import sys
import threading
import time


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--defs", required=True)
    ap.add_argument("--robots", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--goal")
    ap.add_argument("--goal-after", type=int, default=50)
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--idle", type=float, default=3.0, help="end once odometry has stopped this long")
    args = ap.parse_args()
    from zenoh_ros2_sdk import ROS2Publisher, ROS2Subscriber
    from zenoh_ros2_sdk.discovery import get_topic_names_and_types
    from zenoh_ros2_sdk.message_registry import get_registry
    from zenoh_ros2_sdk.session import ZenohSession
    get_registry(args.defs)
    ids = [int(r) for r in args.robots.split(",")]
    lock = threading.Lock()
    seen: dict = {"odom": {str(r): [] for r in ids}, "clock": [], "events": [], "goal_sent": None,
                  "topics": [], "nodes": []}
    done = threading.Event()

    def on_odom(rid: int):
        def cb(msg) -> None:
            st = msg.header.stamp
            with lock:
                last[0] = time.monotonic()
            seen["odom"][str(rid)].append([st.sec * 1_000_000_000 + st.nanosec, msg.pose.pose.position.x,
                                               msg.pose.pose.position.y, msg.child_frame_id,
                                               msg.header.frame_id])
        return cb

    last = [0.0]                         # when the last odometry came (monotonic)

    def on_events(msg) -> None:
        with lock:
            seen["events"].append(msg.data)

    def on_clock(msg) -> None:
        with lock:
            seen["clock"].append(msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)

    common = {"router_ip": "127.0.0.1", "router_port": args.port}
    # the bridge listens only once its run starts: its router first, then the subscriptions
    # (a session opened before it, as a peer, retries on a back-off that a lockstep run of a
    # few seconds could end inside of, and then nothing came)
    print("started", flush=True)
    until = time.monotonic() + args.seconds
    while time.monotonic() < until:
        try:
            socket.create_connection(("127.0.0.1", args.port), timeout=0.2).close()
            break
        except OSError:
            time.sleep(0.01)
    subs = [ROS2Subscriber(topic=f"/robot{r}/odom", msg_type="nav_msgs/msg/Odometry",
                           callback=on_odom(r), **common) for r in ids]
    subs.append(ROS2Subscriber(topic="/swarm/events", msg_type="std_msgs/msg/String",
                               callback=on_events, **common))
    subs.append(ROS2Subscriber(topic="/clock", msg_type="rosgraph_msgs/msg/Clock",
                               callback=on_clock, **common))
    goal_pub = (ROS2Publisher(topic="/swarm/goal", msg_type="geometry_msgs/msg/PoseStamped", **common)
                if args.goal else None)
    signal.signal(signal.SIGTERM, lambda *a: done.set())
    print("subscribed", flush=True)
    deadline = time.monotonic() + args.seconds
    asked = 0
    while not done.is_set() and time.monotonic() < deadline:
        with lock:
            first = len(seen["odom"][str(ids[0])])
        # the graph, while the run is there (asked again while a loaded host's reply is late)
        if first and asked < 5 and not (seen["nodes"] and seen["topics"]):
            asked += 1
            seen["topics"] = get_topic_names_and_types(timeout=2.0, **common)
            session = ZenohSession.get_instance(**common)
            seen["nodes"] = sorted({str(r.ok.key_expr) for r in session.liveliness.get(
                "@ros2_lv/0/*/*/*/NN/**", timeout=2.0) if r.ok is not None})
        if last[0] and time.monotonic() - last[0] > args.idle:     # the run has ended
            break
        if goal_pub is not None and seen["goal_sent"] is None and first >= args.goal_after:
            x, y = (float(v) for v in args.goal.split(","))
            t = goal_pub.session_mgr.store.types
            goal_pub.publish(
                header=t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
                                                frame_id="map"),
                pose=t["geometry_msgs/msg/Pose"](
                    position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                    orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
            seen["goal_sent"] = first
        time.sleep(0.01)
    time.sleep(0.5)                      # what is on the way
    with lock, open(args.out, "w", encoding="utf-8") as fh:
        json.dump(seen, fh)
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)           # the sdk's session threads would keep the process alive
