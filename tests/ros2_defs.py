"""Message definitions for zenoh-ros2-sdk, written from rosbags' typestore (no network):
``DIR/<pkg>/msg/<Type>.msg`` for every type named and every type they use."""
from __future__ import annotations

import os

RULE = "=" * 80


def write_definitions(directory: str, types: list[str]) -> list[str]:
    """The .msg files of ``types`` and their dependencies under ``directory``; the types written."""
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    written: list[str] = []
    for name in types:
        text, _ = ts.generate_msgdef(name, ros_version=2)
        parts = text.split(RULE + "\n")
        blocks = [(name, parts[0])]
        for part in parts[1:]:
            head, _, body = part.partition("\n")
            dep = head.removeprefix("MSG: ").strip()
            if dep.count("/") == 1:
                pkg, typ = dep.split("/")
                dep = f"{pkg}/msg/{typ}"
            blocks.append((dep, body))
        for full, body in blocks:
            pkg, _, typ = full.split("/")
            path = os.path.join(directory, pkg, "msg", f"{typ}.msg")
            if full not in written:
                os.makedirs(os.path.dirname(path), exist_ok=True)
                with open(path, "w", encoding="utf-8") as fh:
                    fh.write(body.rstrip("\n") + "\n")
                written.append(full)
    return written
