"""The run directory: created new, refused when it holds files unless --overwrite."""
from __future__ import annotations

import os
import shutil


class RunDirError(ValueError):
    pass


def prepare(path: str, overwrite: bool) -> str:
    path = os.path.abspath(path)
    if os.path.exists(path):
        if not os.path.isdir(path):
            raise RunDirError(f"--out {path}: exists and is not a directory")
        if os.listdir(path):
            if not overwrite:
                raise RunDirError(f"--out {path}: directory is not empty (use --overwrite to replace it)")
            shutil.rmtree(path)
    os.makedirs(os.path.join(path, "logs"), exist_ok=True)
    return path
