"""The run files: rows reach the disk whole, and a file cut inside a row is mended."""
import os
import signal
import subprocess
import sys
import textwrap

import numpy as np

from zswarm.world.record import TrajectoryWriter, read_trajectory, trim_partial_row


def test_rows_reach_disk_only_whole_and_at_flush_points(tmp_path):
    path = str(tmp_path / "t.csv")
    w = TrajectoryWriter(path, flush_every=2)
    state = np.arange(10.0).reshape(2, 5)
    w.write_tick(0, 0.0, [1, 2], state, [0.1, 0.2], [0.3, 0.4])
    assert open(path).read().count("\n") == 1          # header only: not flushed yet
    w.write_tick(1, 0.05, [1, 2], state, [0.1, 0.2], [0.3, 0.4])
    assert open(path).read().count("\n") == 5          # header + 2 ticks x 2 robots
    w.write_tick(2, 0.1, [1, 2], state, [0.1, 0.2], [0.3, 0.4])
    w.close()
    rows = read_trajectory(path)
    assert [r["tick"] for r in rows] == [0, 0, 1, 1, 2, 2]
    assert rows[-1]["x_m"] == 5.0 and rows[-1]["beta"] == 0.4


def test_writer_killed_mid_run_leaves_whole_rows(tmp_path):
    """A process writing rows as fast as it can, SIGKILLed: the file ends at a row."""
    path = str(tmp_path / "t.csv")
    code = textwrap.dedent(f"""
        import numpy as np, sys
        from zswarm.world.record import TrajectoryWriter
        w = TrajectoryWriter({path!r}, flush_every=1)
        st = np.random.default_rng(1).normal(size=(30, 5))
        k = 0
        while True:
            w.write_tick(k, k * 0.05, list(range(30)), st, [0.5] * 30, [0.25] * 30)
            k += 1
            if k == 300:
                print("go", flush=True)
    """)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "go"
    p.send_signal(signal.SIGKILL)
    p.wait()
    data = open(path, "rb").read()
    assert data.endswith(b"\n") and len(read_trajectory(path)) >= 300 * 30


def test_trim_partial_row_cuts_back_to_the_last_newline(tmp_path):
    path = tmp_path / "t.csv"
    path.write_bytes(b"a,b\n1,2\n3,")
    assert trim_partial_row(str(path)) == 2
    assert path.read_bytes() == b"a,b\n1,2\n"
    assert trim_partial_row(str(path)) == 0             # a whole file is left alone
    path.write_bytes(b"x" * 10000)                       # no newline at all: nothing whole
    assert trim_partial_row(str(path)) == 10000 and path.read_bytes() == b""
    assert trim_partial_row(str(tmp_path / "missing.csv")) == 0


def test_a_replay_that_cannot_be_written_stops_the_world_in_one_line(tmp_path):
    """The recorder process cannot create replay.rrd (a folder is in the way): the world
    says so in one line and exits 1 before it opens its session."""
    from tests.conftest import ROOT, SCENARIOS
    from zswarm.protocol.session import free_tcp_endpoint
    (tmp_path / "replay.rrd").mkdir()
    proc = subprocess.run([sys.executable, "-m", "zswarm.world.entry", "--scenario",
                           os.path.join(SCENARIOS, "paper_potential.toml"), "--listen",
                           free_tcp_endpoint(), "--out", str(tmp_path), "--run-id", "norrd"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("world: error:")]
    assert len(errors) == 1 and "replay recorder could not write" in errors[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_atomic_files_get_the_mode_of_an_ordinary_write(tmp_path):
    from zswarm.world.record import write_json_atomic
    old = os.umask(0o022)
    try:
        write_json_atomic(str(tmp_path / "s.json"), {"a": 1})
        os.umask(0o077)
        write_json_atomic(str(tmp_path / "private.json"), {"a": 1})
    finally:
        os.umask(old)
    assert (tmp_path / "s.json").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "private.json").stat().st_mode & 0o777 == 0o600


def test_columns_turn_into_text_that_reads_back_to_the_same_doubles(tmp_path):
    """Rows are kept as binary columns and written by pyarrow's CSV writer: every float64
    (subnormal, huge, negative zero, random bits) reads back exactly; diagnostics' empty
    filter cells stay empty."""
    import csv
    import struct

    from zswarm.protocol.messages import NO_BARRIER
    from zswarm.world.record import DiagnosticsWriter
    rng = np.random.default_rng(7)
    special = [5e-324, -1e300, -0.0, 0.1, 1e-5, 123456.789, 2.0 ** 60]
    bits = rng.integers(-2 ** 63, 2 ** 63 - 1, size=400, dtype=np.int64)
    finite = [x for x in (struct.unpack("<d", struct.pack("<q", int(b)))[0] for b in bits)
              if np.isfinite(x)]
    values = np.array((special + finite)[:7 * 30], dtype=float).reshape(30, 7)
    path = str(tmp_path / "t.csv")
    w = TrajectoryWriter(path, flush_every=4)
    ids = (4, 9, 11)
    for k in range(10):
        block = values[3 * k:3 * k + 3]
        w.write_tick(k, k * 0.05, ids, block[:, :5], block[:, 5], block[:, 6])
    w.close()
    with open(path, encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 30 and [int(r["robot_id"]) for r in rows[:3]] == [4, 9, 11]
    got = np.array([[float(r[c]) for c in ("x_m", "y_m", "theta_rad", "v_mps", "omega_radps",
                                             "alpha", "beta")] for r in rows])
    assert got.tobytes() == values.tobytes()             # bit for bit, -0.0 included
    assert [float(r["t_s"]) for r in rows[::3]] == [k * 0.05 for k in range(10)]

    from tests.test_reports import released
    diag = DiagnosticsWriter(str(tmp_path / "d.csv"), flush_every=1)
    head = (0.5, -0.25, 1.0, 0.0, 0.1)             # force, phi, phi', e; then active, weight,
    rows = {1: head + (1.0, 0.75, 2.5, 0.0, 1.0, 0.3),          # W's share, mode; filter, h
            2: head + (0.0, 0.75, 2.5, 0.0, 0.0, NO_BARRIER),   # no constraint near
            3: head + (0.0, 0.75, 2.5, 0.0)}                    # no filter
    diag.write_block(released({0: rows}, [1, 2, 3], first=7))
    diag.close()
    with open(tmp_path / "d.csv", encoding="utf-8") as fh:
        lines = fh.read().splitlines()
    assert lines[1:] == ["7,1,0.5,-0.25,1,0,0.1,1,potential,0.75,1,0.3",
                         "7,2,0.5,-0.25,1,0,0.1,0,potential,0.75,0,",
                         "7,3,0.5,-0.25,1,0,0.1,0,potential,0.75,,"]

    # blocks are kept until a flush_every boundary is crossed, then written whole, in order
    every3 = DiagnosticsWriter(str(tmp_path / "e.csv"), flush_every=3)
    every3.write_block(released({0: {1: rows[3]}, 1: {1: rows[3]}}, [1], first=0))
    assert os.path.getsize(tmp_path / "e.csv") == len(",".join(every3.COLUMNS)) + 1
    every3.write_block(released({0: {1: rows[3]}, 1: {1: rows[1]}}, [1], first=2))
    with open(tmp_path / "e.csv", encoding="utf-8") as fh:
        assert [line.split(",")[0] for line in fh.read().splitlines()[1:]] == ["0", "1", "2", "3"]
