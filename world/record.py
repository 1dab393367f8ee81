"""Run files written by the world: trajectory.csv (incremental), summary.json (atomic).

Nothing here reads a wall clock into the trajectory: two equal runs give equal bytes.
"""
from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from zswarm.protocol.messages import NO_BARRIER
from zswarm.world.reports import Released

TRAJECTORY_COLUMNS = ("tick", "t_s", "robot_id", "x_m", "y_m", "theta_rad", "v_mps",
                      "omega_radps", "alpha", "beta")


def _umask() -> int:
    """This process's umask, read without changing it (Linux), else by setting it back."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_atomic(path: str, text: str) -> None:
    """Write a whole file or nothing: a temporary file in the same folder, then rename.
    The file gets the mode an ordinary write would give it (0666 less the umask), not the
    temporary file's 0600, so that colleagues can read a shared results folder."""
    folder = os.path.dirname(os.path.abspath(path))
    try:
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=folder)
    except OSError as exc:
        raise write_failed(path, exc) from None
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise write_failed(path, exc) from None
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json_atomic(path: str, data: dict[str, Any]) -> None:
    write_atomic(path, json.dumps(data, indent=2, sort_keys=False, allow_nan=False) + "\n")


class WriteFailed(RuntimeError):
    """A run file could not be written (the disk is full, or the folder went away): one
    line naming the file. A RuntimeError: the run fails with it as its reason."""


def write_failed(path: str, exc: OSError) -> WriteFailed:
    import errno
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return WriteFailed(f"out of disk space writing {path}")
    return WriteFailed(f"cannot write {path}: {exc.strerror or exc}")


class _RowSink:
    """Where a CSV file's pyarrow writer puts its rows; each flush takes them out whole."""

    closed = False

    def __init__(self) -> None:
        self.parts: list[bytes] = []

    def write(self, data: Any) -> int:
        self.parts.append(bytes(data))
        return len(data)

    def flush(self) -> None:
        pass

    def take(self) -> bytes:
        out, self.parts = b"".join(self.parts), []
        return out


class CsvFile:
    """A CSV file written in whole lines: each flush is one ``os.write`` of whole rows, so a
    world killed at any moment leaves a file that ends at a row boundary (Python's own file
    buffer would cut a row in half when it fills up). ``trim_partial_row`` mends a file cut
    inside a write all the same. Rows are kept as binary columns and turned into text by
    pyarrow's CSV writer at the flush (shortest round-trip floats, no reprs on the tick)."""

    COLUMNS: tuple[Any, ...] = ()

    def __init__(self, path: str, flush_every: int) -> None:
        self.path = path
        self.fd: int | None = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self.flush_every = flush_every
        self.rows = 0
        self._sink = _RowSink()
        self._writer: Any = None
        self._schema: Any = None
        self._write((",".join(self.COLUMNS) + "\n").encode("utf-8"))

    def _write(self, data: bytes) -> None:
        """Whole rows, or the file is closed where it stands (its last whole row) and
        WriteFailed says why: nothing more is written to it."""
        view = memoryview(data)
        fd = self.fd
        if fd is None:
            raise write_failed(self.path, OSError("the file was closed after an earlier failure"))
        try:
            while view:
                view = view[os.write(fd, view):]
        except OSError as exc:
            os.close(fd)
            self.fd = None
            trim_partial_row(self.path)
            raise write_failed(self.path, exc) from None

    def _write_table(self, columns: dict[str, Any]) -> None:
        """The columns' rows through the file's one pyarrow CSV writer, made at the first
        flush and kept (a ``write_csv`` per flush set one up each time: 363 against 179 us
        for 60 rows of the trajectory, the same bytes), then out in one write."""
        import pyarrow as pa
        from pyarrow import csv as pacsv
        batch = pa.record_batch(list(columns.values()), names=list(columns))
        if self._writer is None or not self._schema.equals(batch.schema):
            self._schema = batch.schema
            self._writer = pacsv.CSVWriter(self._sink, batch.schema, write_options=_CSV_OPTIONS())
        self._writer.write_batch(batch)
        self._write(self._sink.take())

    def _tick_done(self) -> None:
        self.rows += 1
        if self.rows % self.flush_every == 0:
            self.flush()

    def flush(self) -> None:
        raise NotImplementedError

    def _open_fd(self) -> int | None:
        return self.fd

    def close(self) -> None:
        if self.fd is not None:
            self.flush()
            fd = self._open_fd()
            if fd is None:                    # the flush failed (it said why)
                return
            try:
                os.fsync(fd)
            except OSError as exc:
                raise write_failed(self.path, exc) from None
            finally:
                os.close(fd)
                self.fd = None


def warm_csv_writer() -> None:
    """Import pyarrow and write one small table to memory: pyarrow's first CSV write takes
    about 0.28 s of set-up (0.05 s more to import it), which the first flush would pay
    inside the tick loop (a 50 Hz realtime run of 10 robots then stalled 11 ticks at its
    first flush). The world calls this before its robots join."""
    import pyarrow as pa
    from pyarrow import csv as pacsv
    batch = pa.record_batch([np.zeros(1, dtype=np.int64), np.zeros(1)], names=["tick", "x_m"])
    writer = pacsv.CSVWriter(_RowSink(), batch.schema, write_options=_CSV_OPTIONS())
    writer.write_batch(batch)
    writer.close()


def _CSV_OPTIONS() -> Any:
    from pyarrow import csv as pacsv
    return pacsv.WriteOptions(include_header=False, quoting_style="none")


class TrajectoryWriter(CsvFile):
    """One row per tick per robot: each tick's arrays are kept as they are (copied) and
    written every ``flush_every`` ticks."""

    COLUMNS = TRAJECTORY_COLUMNS

    def __init__(self, path: str, flush_every: int) -> None:
        super().__init__(path, flush_every)
        self.ticks: list[Any] = []         # (tick, t_s, ids array, state (N, 5), alpha, beta)
        self._ids: Sequence[int] = ()
        self._ids_array = np.zeros(0, dtype=np.int64)

    def write_tick(self, tick: int, t_s: float, ids: Sequence[int], state: npt.ArrayLike,
                   alpha: npt.ArrayLike, beta: npt.ArrayLike) -> None:
        if ids is not self._ids:
            self._ids, self._ids_array = ids, np.asarray(ids, dtype=np.int64)
        self.ticks.append((tick, t_s, self._ids_array, np.array(state, dtype=float),
                           np.array(alpha, dtype=float), np.array(beta, dtype=float)))
        self._tick_done()

    def flush(self) -> None:
        if not self.ticks or self.fd is None:
            return
        held, self.ticks = self.ticks, []
        counts = [len(t[2]) for t in held]
        state = np.concatenate([t[3] for t in held]).reshape(-1, 5)
        cols = {"tick": np.repeat(np.array([t[0] for t in held], dtype=np.int64), counts),
                "t_s": np.repeat(np.array([t[1] for t in held], dtype=float), counts),
                "robot_id": np.concatenate([t[2] for t in held])}
        for k, name in enumerate(self.COLUMNS[3:8]):
            cols[name] = state[:, k]
        cols["alpha"] = np.concatenate([t[4] for t in held])
        cols["beta"] = np.concatenate([t[5] for t in held])
        self._write_table(cols)


def trim_partial_row(path: str) -> int:
    """Cut a CSV file back to its last whole line; returns the bytes removed (0 if whole)."""
    try:
        with open(path, "r+b") as fh:
            size = fh.seek(0, os.SEEK_END)
            if size == 0:
                return 0
            pos = size
            while pos > 0:
                step = min(4096, pos)
                fh.seek(pos - step)
                chunk = fh.read(step)
                nl = chunk.rfind(b"\n")
                if nl >= 0:
                    keep = pos - step + nl + 1
                    break
                pos -= step
            else:
                keep = 0
            if keep < size:
                fh.truncate(keep)
            return size - keep
    except FileNotFoundError:
        return 0


class ClaimErrors(Protocol):
    """Where the diagnostics take each row's claimed-minus-true distance from
    (``zswarm.world.lies.LieWatch``)."""

    def claim_errors(self, ticks: np.ndarray, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


DIAGNOSTICS_COLUMNS = ("tick", "robot_id", "force_x", "force_y", "phi_rad", "phi_dot_radps",
                       "e_rad", "active", "mode", "weight", "filter", "barrier_min_mps")


class DiagnosticsWriter(CsvFile):
    """What each robot's law reported for each tick it decided, one row per tick per robot
    (its filter's columns empty when it has none, its barrier's when no constraint). Blocks
    of released ticks are kept as binary columns and written every ``flush_every`` ticks."""

    COLUMNS: tuple[str, ...] = DIAGNOSTICS_COLUMNS

    def __init__(self, path: str, flush_every: int, claims: ClaimErrors | None = None) -> None:
        if claims is not None:           # a run with [[attacks]]: the liars' claim errors too
            self.COLUMNS = (*DIAGNOSTICS_COLUMNS, "claim_error_m")
        super().__init__(path, flush_every)
        self.claims = claims
        self.blocks: list[dict[str, Any]] = []        # {column: values} of each block's rows

    def write_block(self, rel: Released) -> None:
        """Released ticks (``zswarm.world.reports.Released``): a row per robot that reported
        each tick, tick by tick in robot order."""
        if not len(rel):
            return
        got = rel.present                               # (T, N); rows come out in C order
        col = rel.column
        filt = rel.filtered[got]
        code = col("filter")[got]
        h = col("barrier_min_mps")[got]
        block: dict[str, Any] = {
            "tick": np.broadcast_to(rel.ticks[:, None], got.shape)[got],
            "robot_id": np.broadcast_to(np.asarray(rel.ids, dtype=np.int64), got.shape)[got]}
        for name in ("force_x", "force_y", "phi_rad", "phi_dot_radps", "e_rad"):
            block[name] = col(name)[got]
        block["active"] = col("active")[got].astype(np.int64)
        block["mode"] = rel.mode_names()[got]
        block["weight"] = col("weight")[got]
        block["filter"] = (np.where(filt, code, 0).astype(np.int64), ~filt)
        block["barrier_min_mps"] = (np.where(filt & (h < NO_BARRIER), h, 0.0),
                                    ~(filt & (h < NO_BARRIER)))
        if self.claims is not None:
            block["claim_error_m"] = self.claims.claim_errors(block["tick"], block["robot_id"])
        self.blocks.append(block)
        before = self.rows
        self.rows += len(rel)
        if self.rows // self.flush_every > before // self.flush_every:
            self.flush()

    def flush(self) -> None:
        if not self.blocks or self.fd is None:
            return
        import pyarrow as pa
        held, self.blocks = self.blocks, []
        types = {"tick": pa.int64(), "robot_id": pa.int64(), "active": pa.int64(),
                 "mode": pa.string(), "filter": pa.int64()}
        table = {}
        for c in self.COLUMNS:
            kind = types.get(c, pa.float64())
            if c in ("filter", "barrier_min_mps", "claim_error_m"):        # (values, null mask)
                table[c] = pa.array(np.concatenate([b[c][0] for b in held]), type=kind,
                                    mask=np.concatenate([b[c][1] for b in held]))
            elif c == "mode":
                table[c] = pa.array(np.concatenate([b[c] for b in held]).tolist(), type=kind)
            else:
                table[c] = pa.array(np.concatenate([b[c] for b in held]), type=kind)
        self._write_table(table)


def write_parquet(csv_path: str) -> str:
    """trajectory.parquet beside a finished trajectory.csv, the same rows with typed columns
    (int64 tick and robot_id, float64 the rest), written whole or not at all. pyarrow comes
    with rerun-sdk; its CSV reader parses the shortest-repr floats back to the same doubles."""
    import pyarrow as pa
    from pyarrow import csv as pacsv
    from pyarrow import parquet as pq
    types = {c: (pa.int64() if c in ("tick", "robot_id") else pa.float64()) for c in TRAJECTORY_COLUMNS}
    table = pacsv.read_csv(csv_path, convert_options=pacsv.ConvertOptions(column_types=types))
    path = os.path.splitext(csv_path)[0] + ".parquet"
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".parquet", dir=os.path.dirname(path))
    os.close(fd)
    try:
        pq.write_table(table, tmp, compression="zstd")
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def read_trajectory(path: str) -> list[dict[str, Any]]:
    """Rows of a trajectory.csv as dicts of numbers."""
    import csv
    with open(path, encoding="utf-8") as fh:
        return [{k: (int(v) if k in ("tick", "robot_id", "active") else v if k == "mode"
                     else float(v) if v != "" else math.nan) for k, v in row.items()}
                for row in csv.DictReader(fh)]


def versions() -> dict[str, Any]:
    """zswarm, zenoh, rerun and Python versions, the command line and the git commit."""
    import platform
    import subprocess
    import sys
    from importlib import metadata

    def ver(name: str) -> str | None:
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return None
    commit = None
    try:
        here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        commit = subprocess.run(["git", "-C", here, "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=5).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        pass
    return {"zswarm": ver("zswarm"), "zenoh": ver("eclipse-zenoh"), "rerun": ver("rerun-sdk"),
            "python": platform.python_version(), "command": os.environ.get("ZSWARM_COMMAND",
                                                                           " ".join(sys.argv)),
            "git_commit": commit}


class RunFiles:
    """The run's two CSV files, open while it runs."""

    def __init__(self, out_dir: str, flush_every: int, claims: ClaimErrors | None) -> None:
        warm_csv_writer()          # its set-up, before the tick loop, not in it
        self.trajectory = TrajectoryWriter(os.path.join(out_dir, "trajectory.csv"),
                                                  flush_every)
        self.diagnostics = DiagnosticsWriter(os.path.join(out_dir, "diagnostics.csv"),
                                                    flush_every, claims)

    def close(self) -> None:
        self.trajectory.close()
        self.diagnostics.close()
