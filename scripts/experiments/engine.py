"""Where the runs of a sweep or a margin search happen: this machine (a pool of
``zswarm run`` subprocesses, the default) or an existing Dask distributed cluster
(``--scheduler tcp://HOST:PORT``), where each run is a task that launches its swarm on its
worker's machine. The engine changes where runs happen, never what they give: each run
is the same ``zswarm run`` command, lockstep runs are exact, so the same sweep gives the
same rows and trajectory bytes either way.

On Dask, Dask does the scheduling, the retries and the dashboard; we only hand it tasks.
A worker writes its run where all can see it (a shared filesystem, as on clusters), into
a directory of its own that is renamed into place once the run has ended, so a worker that
dies mid-run never leaves a half-written run under the run's name. With ``collect`` the
worker runs into a local temporary directory and sends the finished run back as a
.tar.gz archive, which this side unpacks into place. A worker lost mid-run: Dask runs the
task again elsewhere up to its ``distributed.scheduler.allowed-failures``; past that the
run is recorded as failed with the reason, and resuming the sweep runs it again.
"""
from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import uuid
from concurrent.futures import ThreadPoolExecutor, as_completed

from zswarm import IMPORT_ROOT

HERE = IMPORT_ROOT


# `python -m zswarm.cli ...` that ends when the process that started it dies (a Dask worker
# killed mid-run, a sweep killed outright): the kernel sends it SIGTERM, and `zswarm run`
# answers by ending its swarm
BOUND_TO_PARENT = ("import os, sys; from zswarm.protocol.lifetime import die_with_parent; "
                   "die_with_parent(); os.execv(sys.executable, "
                   "[sys.executable, '-m', 'zswarm.cli', *sys.argv[1:]])")


class EngineError(RuntimeError):
    pass


def ended_summary(run_dir: str):
    """The run's summary if the run ended (arrived, timed out, stalled or failed), else None."""
    try:
        with open(os.path.join(run_dir, "summary.json"), encoding="utf-8") as fh:
            s = json.load(fh)
    except (OSError, ValueError):
        return None
    return s if s.get("status") in ("arrived", "timeout", "stalled", "failed") else None


def failed(run_dir: str, reason: str) -> dict:
    """A failed run's summary, written into ``run_dir`` (so that a resume runs it again)."""
    from zswarm.world.record import write_json_atomic
    s = {"status": "failed", "reason": reason}
    os.makedirs(run_dir, exist_ok=True)
    write_json_atomic(os.path.join(run_dir, "summary.json"), s)
    return s


def run_into(base: str, job: dict, run_dir: str) -> dict:
    """``zswarm run`` of one job (its seed and overrides) into ``run_dir``: its summary,
    or a failed one naming the reason."""
    cmd = [sys.executable, "-c", BOUND_TO_PARENT, "run", base, "--out", run_dir, "--overwrite",
           "--seed", str(job["seed"]), "--no-figures", "--quiet"]
    for o in job["overrides"]:
        cmd += ["--set", o]
    proc = subprocess.run(cmd, cwd=HERE, capture_output=True, text=True)
    s = ended_summary(run_dir)
    if s is None:
        reason = "interrupted" if proc.returncode == 130 else \
            (proc.stderr.strip().splitlines() or [f"exit {proc.returncode}"])[-1]
        return failed(run_dir, reason)
    return s


def clear_leftovers(runs_dir: str, name: str) -> None:
    """Directories of runs of ``name`` that a dead worker left half-way (``.name.*``)."""
    try:
        entries = os.listdir(runs_dir)
    except OSError:
        return
    for entry in entries:
        if entry.startswith(f".{name}."):
            shutil.rmtree(os.path.join(runs_dir, entry), ignore_errors=True)


def _into_place(tmp_dir: str, run_dir: str) -> None:
    if os.path.exists(run_dir):
        shutil.rmtree(run_dir)
    os.rename(tmp_dir, run_dir)


def task(base_name: str, base_text: str, job: dict, runs_dir: str, collect: bool):
    """One run on a Dask worker: (summary, archive bytes or None). The base scenario travels
    as text, so workers need no copy of it; the run goes where ``runs_dir`` says (shared)
    or, with ``collect``, into the archive."""
    with tempfile.TemporaryDirectory(prefix="zswarm-task-") as tmp:
        base = os.path.join(tmp, base_name)
        with open(base, "w", encoding="utf-8") as fh:
            fh.write(base_text)
        if collect:
            run_dir = os.path.join(tmp, job["name"])
            s = run_into(base, job, run_dir)
            buf = io.BytesIO()
            with tarfile.open(fileobj=buf, mode="w:gz") as tar:
                tar.add(run_dir, arcname=job["name"])
            return s, buf.getvalue()
        try:
            os.makedirs(runs_dir, exist_ok=True)
        except OSError as exc:
            return {"status": "failed", "reason": f"the worker cannot write {runs_dir} ({exc}): "
                    "no shared filesystem? use --collect"}, None
        own = os.path.join(runs_dir, f".{job['name']}.{uuid.uuid4().hex[:8]}")
        s = run_into(base, job, own)
        _into_place(own, os.path.join(runs_dir, job["name"]))
        return s, None


class LocalEngine:
    """The default: ``slots`` runs at once on this machine."""
    name = "local"

    def __init__(self, slots: int) -> None:
        self.slots = max(1, slots)
        self.pool = ThreadPoolExecutor(max_workers=self.slots)

    def submit(self, base: str, job: dict, runs_dir: str):
        return self.pool.submit(run_into, base, job, os.path.join(runs_dir, job["name"]))

    def as_completed(self, futures):
        return as_completed(futures)

    def outcome(self, fut, job: dict, runs_dir: str) -> dict:
        return fut.result()

    def run(self, base: str, job: dict, runs_dir: str) -> dict:
        """One run, waited for."""
        return run_into(base, job, os.path.join(runs_dir, job["name"]))

    def cancel(self, futures) -> None:
        for f in futures:
            f.cancel()

    def close(self) -> None:
        self.pool.shutdown(wait=False, cancel_futures=True)


def _answering(url: str | None) -> str | None:
    """``url`` if a page answers there (the scheduler's dashboard needs bokeh), else None."""
    if not url:
        return None
    import urllib.request
    try:
        with urllib.request.urlopen(url, timeout=2.0) as page:
            return url if page.status == 200 else None
    except (OSError, ValueError):
        return None


def _refused(address: str) -> str | None:
    """Why a ``tcp://HOST:PORT`` scheduler address refuses a connection now (None: it
    takes one, or the address is of another kind, which Dask then tries itself)."""
    import socket
    from urllib.parse import urlsplit
    try:
        where = urlsplit(address)
        host, port = where.hostname, where.port
    except ValueError:
        return None
    if where.scheme != "tcp" or not host or not port:
        return None
    try:
        socket.create_connection((host, port), timeout=5.0).close()
    except ConnectionRefusedError:
        return "connection refused (is a scheduler listening there?)"
    except OSError:
        return None                       # unresolved, unreachable for now: Dask retries
    return None


class DaskEngine:
    """An existing Dask distributed scheduler's cluster; ``slots`` is its threads."""
    name = "dask"

    def __init__(self, address: str, *, collect: bool = False, timeout_s: float = 15.0) -> None:
        try:
            import distributed
        except ImportError:
            raise EngineError("--scheduler needs Dask distributed: pip install 'zswarm[cluster]'") from None
        self.distributed = distributed
        refused = _refused(address)
        if refused:            # at once, where Dask would retry for timeout_s
            raise EngineError(f"could not reach the Dask scheduler at {address}: {refused}")
        try:
            self.client = distributed.Client(address, timeout=f"{timeout_s}s",
                                             set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise EngineError(f"could not reach the Dask scheduler at {address}: {exc}") from None
        self.collect = collect
        threads = sum(self.client.nthreads().values())
        self.slots = max(1, threads)
        self.dashboard = _answering(self.client.dashboard_link)
        print(f"engine: Dask scheduler {address}, {len(self.client.nthreads())} workers, "
              f"{threads} threads" + (f"; dashboard {self.dashboard}" if self.dashboard else
                                      "; no dashboard (the scheduler needs bokeh for it)")
              + ("; runs come back as archives (--collect)" if collect else ""), file=sys.stderr)

    def submit(self, base: str, job: dict, runs_dir: str):
        with open(base, encoding="utf-8") as fh:
            text = fh.read()
        clear_leftovers(runs_dir, job["name"])
        return self.client.submit(task, os.path.basename(base), text, job, runs_dir, self.collect,
                                  key=f"zswarm-run-{job['name']}-{uuid.uuid4().hex[:8]}", pure=False)

    def as_completed(self, futures):
        return self.distributed.as_completed(list(futures), loop=self.client.loop)

    def outcome(self, fut, job: dict, runs_dir: str) -> dict:
        run_dir = os.path.join(runs_dir, job["name"])
        try:
            s, archive = fut.result()
        except self.distributed.client.FutureCancelledError:
            raise
        except Exception as exc:                       # the worker died, or the task broke
            what = "the Dask worker running it died" if type(exc).__name__ == "KilledWorker" \
                else "the Dask task failed"
            return failed(run_dir, f"{what} ({type(exc).__name__}: {exc})".replace("\n", " "))
        if archive is not None:
            tmp = os.path.join(runs_dir, f".{job['name']}.recv-{uuid.uuid4().hex[:8]}")
            with tarfile.open(fileobj=io.BytesIO(archive), mode="r:gz") as tar:
                tar.extractall(tmp, filter="data")
            _into_place(os.path.join(tmp, job["name"]), run_dir)
            shutil.rmtree(tmp, ignore_errors=True)
        return s

    def run(self, base: str, job: dict, runs_dir: str) -> dict:
        return self.outcome(self.submit(base, job, runs_dir), job, runs_dir)

    def cancel(self, futures) -> None:
        self.client.cancel(list(futures))

    def close(self) -> None:
        self.client.close()


def engine_for(scheduler: str | None, *, slots: int, collect: bool = False):
    """The local pool (``scheduler`` None) or the Dask cluster at ``scheduler``."""
    if scheduler is None:
        if collect:
            raise EngineError("--collect goes with --scheduler (local runs are already here)")
        return LocalEngine(slots)
    return DaskEngine(scheduler, collect=collect)
