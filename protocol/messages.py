"""Wire messages: frozen, versioned records encoded as msgpack maps.

Every message is a msgpack map with ``"v"`` (schema version, int, currently 2),
``"k"`` (message kind, str) and the fields below. Schema evolution follows msgspec's
rules: a decoder ignores fields it does not know, fields added later always have a
default, a field is never renamed or retyped, and an unknown ``v`` is rejected.
Floats are IEEE-754 doubles and must be finite; ints are msgpack ints (never bools).
Decoding is msgspec's (typed, in C: a pose decodes in about 0.5 us instead of the 7 us
our hand-written checks took, and decoding was a quarter of a robot's Python time); the
records are frozen msgspec Structs built by keyword only.

A robot written in another language joins a swarm by speaking these records on the
keys of ``zswarm.protocol.keys``.

Kin (inside a state and a pose, not a message of its own; zswarm.protocol.kinematics): a
    robot's kinematics as an array, in this order: x_m float [m], y_m float [m],
    theta_rad float [rad, wrapped to (-pi, pi]], v_mps float [m/s], omega_radps float
    [rad/s], tick int (the tick it was taken at), age_s float [s] (0 on the wire; how old
    the pose it was reckoned from is). A decoder ignores elements past the ones it knows.
RobotState ("state", world -> agent, key state/<id>): the robot's own odometry at a tick.
    robot_id int, t_s float [s] simulated time, kin Kin (its tick is the state's tick),
    final bool (default false): the run ended at this tick; the robot answers with its
    final Report and no command; lost list[int] the robots the world has declared lost
    (stopped: obstacles now) and
    lost_xy_m list[float] their positions, x and y interleaved [m]; near list[int] and
    near_xy_m list[float] the other robots within the robot's sensing radius and where
    they are (its range sensor, simulated by the world: how a robot learns who is near
    without subscribing to everyone); near_motion list[float] (default empty) their
    theta_rad, v_mps and omega_radps, three per robot of ``near`` in its order (what the
    safety filter needs of a sensed robot: where it is going); radio_from, radio_seq,
    radio_delay_us list[int] (default empty; network.model = "radio"): what the world's
    channel decided in the tick before this one for the poses sent to this robot: the
    pose of tick radio_seq[k] from robot radio_from[k] arrived radio_delay_us[k] us after
    it was queued, or was lost (-1) (zswarm.protocol.links.models); target_m list[float]
    (default empty: the scenario's) the target (x, y) [m] once a goal has moved it
    (``zswarm run --ros2-goals`` or ``--goals FILE``).
Pose ("pose", agent -> neighbours, key pose/<id>): a robot's broadcast of its own pose;
    robot_id, t_s and kin as in RobotState, plus stamp_ns int (publisher's wall clock, ns
    since the epoch; 0 when not stamped).
Command ("cmd", agent -> world, key cmd/<id>): actuation only, every tick.
    robot_id int, tick int, alpha_mps2 float [m/s^2] translational acceleration,
    beta_radps2 float [rad/s^2] angular acceleration, scenario_fp str the robot's scenario
    fingerprint ("" = not checked): a world refuses a run whose robots disagree with it.
    (Until version 2 a state and a pose carried tick, x_m, y_m, theta_rad, v_mps and
    omega_radps as fields of their own, now ``kin``: the one change of field since the
    first version, so the version changed with it. Earlier in version 1 the command also
    carried the law's diagnostics and the link counters every tick; a decoder ignores
    those fields if an older robot sends them.)
Report ("report", agent -> world, key report/<id>): what the robot's law and links did,
    every ``runtime.flush_every_ticks`` ticks (at most 100) and once more at the end of a
    run (``final``, the answer to a final state). robot_id int, tick int (the last tick it
    covers), final bool;
    diag_ticks bytes (int64 little-endian, one per decided tick of this report) and
    diag bytes (float64 little-endian, 9 per decided tick, in the order of DIAG_COLUMNS:
    force_x, force_y [m/s^2] the resultant force F_i, phi_rad the desired heading,
    phi_dot_radps its rate, e_rad the orientation error wrap(theta - phi), active 1.0
    when |F_i| is above the dead band (e_rad is meaningful) else 0.0, weight the blend
    weight of the potential law (0..1), lyapunov_share this robot's share of W of eq.
    (12), mode the index into ``modes`` of the law's mode ("potential", "lphi", ...));
    modes list[str];
    per incoming link, in the order of link_from list[int] (the sending robots), counted
    over the poses of ticks before the report's tick (all of them in a final report):
    link_sent, link_delivered, link_dropped, link_duplicated list[int] and
    link_delay_ms_sum list[float] [ms] (emulated delay of the delivered poses),
    link_drop_causes list[str] and link_dropped_by bytes (default empty: int64
    little-endian, one row per link of link_from, one column per cause: the dropped poses
    by why, zswarm.protocol.links.faults.CAUSES: "channel", "too_old", then each fault's) and
    link_delay_ms_p50 / link_delay_ms_p99 list[float] [ms] (default empty; its
    percentiles, -1 for none: what the robot's link emulation and channel delayed), the age of
    the pose used at each tick over the run so far, link_age_ms_p50 / link_age_ms_p99
    list[float] [ms], and (realtime; 0 in lockstep) the transport's own latency (arrival
    minus the publisher's stamp) link_transit_ms_p50 / link_transit_ms_p99 list[float] [ms];
    link_series bytes (float64, rows of (tick, sender, mean age ms, dropped so far), one
    per link every LINK_SERIES_EVERY ticks: the replay's link series);
    rejected_keys list[str] and rejected_counts list[int]: the messages this robot has
    rejected so far, per key (at most 32 keys); cpu_s float [s] the robot process's CPU
    time since it took its first state; rss_peak_mb float [MB] the robot process's peak
    resident memory so far (0: not measured, as in process); suspects list[int] the
    neighbours it caught lying since the last report, as (suspect, tick, check) triples
    (check 1 range-sensor, 2 motion-limits: zswarm.agents.trust); trace bytes (int64, rows of
    TRACE_COLUMNS: tick, then CLOCK_MONOTONIC ns when the robot had the state, its law
    began, ended, and it put the command; only with ``runtime.trace``); filter_rows bytes
    (float64, two per decided tick, default empty: the safety filter's code, 0 unchanged,
    1 changed, 2 relaxed (no command kept every row: the least violation), and the
    smallest barrier value h [m/s] of that tick, or a value of 1e300 or more when no
    constraint was near).
Event ("event", world -> anyone, key events): something that happened in the run.
    kind str ("collision", "arrival", "robot-lost", "rejected", ...), tick int, t_s float,
    robots list[int], obstacle int (index from 0, or -1 for none), text str.
Status ("status", world -> anyone, key status): progress, every few ticks.
    state str ("waiting" | "running" | "done"), tick int, t_s float,
    distance_to_target_m float, result str ("" while running, else the summary status).
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any, ClassVar, Final, Literal, TypeVar, cast

import msgspec

from zswarm.protocol.kinematics import F, Int, Kin

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

VERSION: Final = 2
MAX_MESSAGE_BYTES = 16384
MAX_REPORT_BYTES = 131072
DIAG_COLUMNS = ("force_x", "force_y", "phi_rad", "phi_dot_radps", "e_rad", "active", "weight",
                "lyapunov_share", "mode")
LINK_SERIES_EVERY = 10
NO_BARRIER = 1e300      # a filter row's smallest barrier value when no constraint was near
TRACE_COLUMNS = ("tick", "state_ns", "law_start_ns", "law_end_ns", "cmd_put_ns")


class ProtocolError(ValueError):
    """Raised for any bytes that are not a valid message of the expected kind."""


# field types with their bounds: finite floats (NaN fails every bound), ints within
# +-2**62 (both zswarm.protocol.kinematics'), capped strings, arrays and bytes
S = Annotated[str, msgspec.Meta(max_length=1024)]
Ints = Annotated[tuple[Int, ...], msgspec.Meta(max_length=256)]
Floats = Annotated[tuple[F, ...], msgspec.Meta(max_length=256)]
Strs = Annotated[tuple[Annotated[str, msgspec.Meta(max_length=200)], ...], msgspec.Meta(max_length=256)]
NearFloats = Annotated[tuple[F, ...], msgspec.Meta(max_length=768)]
Bin = Annotated[bytes, msgspec.Meta(max_length=MAX_REPORT_BYTES)]


class _Record(msgspec.Struct, frozen=True, kw_only=True, tag_field="k"):
    KIND: ClassVar[str]
    v: Literal[2] = VERSION


M = TypeVar("M", bound=_Record)            # a message record type


class _Kinematic(_Record, frozen=True, kw_only=True):
    """The fields a robot's state and its pose share: who, when, and its kinematics (the
    ``Kin`` the estimator keeps, the law and the filter read)."""
    robot_id: Int
    t_s: F
    kin: Kin

    @property
    def tick(self) -> int:
        """The tick it was taken at (its ``Kin``'s)."""
        return self.kin.tick


class RobotState(_Kinematic, tag="state", frozen=True, kw_only=True):
    KIND: ClassVar[str] = "state"
    lost: Ints = ()
    lost_xy_m: Floats = ()
    near: Ints = ()
    near_xy_m: Floats = ()
    near_motion: NearFloats = ()
    scenario_fp: S = ""
    final: bool = False
    radio_from: Ints = ()
    radio_seq: Ints = ()
    radio_delay_us: Ints = ()
    target_m: Floats = ()


class Pose(_Kinematic, tag="pose", frozen=True, kw_only=True):
    KIND: ClassVar[str] = "pose"
    stamp_ns: Int = 0


class Command(_Record, tag="cmd", frozen=True, kw_only=True):
    KIND: ClassVar[str] = "cmd"
    robot_id: Int
    tick: Int
    alpha_mps2: F
    beta_radps2: F
    scenario_fp: S = ""


class Report(_Record, tag="report", frozen=True, kw_only=True):
    KIND: ClassVar[str] = "report"
    robot_id: Int
    tick: Int
    final: bool = False
    diag_ticks: Bin = b""
    diag: Bin = b""
    modes: Strs = ()
    link_from: Ints = ()
    link_sent: Ints = ()
    link_delivered: Ints = ()
    link_dropped: Ints = ()
    link_duplicated: Ints = ()
    link_delay_ms_sum: Floats = ()
    link_drop_causes: Strs = ()
    link_dropped_by: Bin = b""
    link_age_ms_p50: Floats = ()
    link_age_ms_p99: Floats = ()
    link_delay_ms_p50: Floats = ()
    link_delay_ms_p99: Floats = ()
    link_transit_ms_p50: Floats = ()
    link_transit_ms_p99: Floats = ()
    link_series: Bin = b""
    rejected_keys: Strs = ()
    rejected_counts: Ints = ()
    cpu_s: F = 0.0
    rss_peak_mb: F = 0.0
    suspects: Ints = ()
    trace: Bin = b""
    filter_rows: Bin = b""

    def diag_rows(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """(ticks int64 array, rows x 9 float64 array in DIAG_COLUMNS order)."""
        import numpy as np
        ticks = np.frombuffer(self.diag_ticks, dtype="<i8")
        return ticks, np.frombuffer(self.diag, dtype="<f8").reshape(len(ticks), len(DIAG_COLUMNS))

    def filter_array(self) -> npt.NDArray[np.float64]:
        """rows x (code, smallest barrier value) float64 array, one row per diag tick
        (empty when the robot sent none)."""
        import numpy as np
        return np.frombuffer(self.filter_rows, dtype="<f8").reshape(-1, 2)

    def series_rows(self) -> npt.NDArray[np.float64]:
        """rows x (tick, sender, mean age ms, dropped so far) float64 array."""
        import numpy as np
        return np.frombuffer(self.link_series, dtype="<f8").reshape(-1, 4)

    def trace_rows(self) -> npt.NDArray[np.int64]:
        """rows x TRACE_COLUMNS int64 array."""
        import numpy as np
        return np.frombuffer(self.trace, dtype="<i8").reshape(-1, len(TRACE_COLUMNS))


class Event(_Record, tag="event", frozen=True, kw_only=True):
    KIND: ClassVar[str] = "event"
    kind: S
    tick: Int
    t_s: F
    robots: Ints = ()
    obstacle: Int = -1
    text: S = ""


class Status(_Record, tag="status", frozen=True, kw_only=True):
    KIND: ClassVar[str] = "status"
    state: S
    tick: Int
    t_s: F
    distance_to_target_m: F = 0.0
    result: S = ""
    reason: S = ""                # with result "failed": why (also when no file can say it)


MESSAGE_TYPES = (RobotState, Pose, Command, Report, Event, Status)
# a record that names its robot (what arrives on a per-robot key)
R = TypeVar("R", RobotState, Pose, Command, Report)

_ENCODER = msgspec.msgpack.Encoder()
_DECODERS: dict[type[_Record], msgspec.msgpack.Decoder[Any]] = {
    cls: msgspec.msgpack.Decoder(cls) for cls in MESSAGE_TYPES}


def _report_columns(msg: Report) -> None:
    """A report's byte columns: whole 8-byte numbers, rows that fit, finite floats."""
    import numpy as np
    for name in ("diag_ticks", "diag", "link_series", "trace", "filter_rows"):
        if len(getattr(msg, name)) % 8:
            raise ProtocolError(f"report.{name}: expected bytes of 8-byte numbers")
    n = len(msg.diag_ticks) // 8
    if len(msg.diag) != 8 * n * len(DIAG_COLUMNS) or len(msg.link_series) % 32 or \
            len(msg.trace) % (8 * len(TRACE_COLUMNS)):
        raise ProtocolError("report.diag: columns of the wrong length")
    if msg.filter_rows and len(msg.filter_rows) != 16 * n:
        raise ProtocolError("report.filter_rows: expected two numbers per decided tick")
    for name in ("diag", "link_series", "filter_rows"):
        if not np.isfinite(np.frombuffer(getattr(msg, name), dtype="<f8")).all():
            raise ProtocolError(f"report.{name}: expected finite float64 values")


def _error(cls: type[_Record], exc: Exception) -> ProtocolError:
    """msgspec's message, phrased with the field it names."""
    text = str(exc)
    path = text.rsplit("`$.", 1)[1].split("`")[0] if "`$." in text else ""
    field = path.split("[")[0]
    if field == "kin" and path.startswith("kin[") and path.endswith("]"):    # an element of the Kin array
        at = path[4:-1]
        if at.isdigit() and int(at) < len(Kin.__struct_fields__):
            field = f"kin.{Kin.__struct_fields__[int(at)]}"
    if field == "v":
        return ProtocolError(f"{cls.KIND}: unsupported version ({text}; expected {VERSION})")
    if field == "k":
        return ProtocolError(f"{cls.KIND}: wrong message kind ({text})")
    if text.startswith("Object missing required field"):
        name = text.split("`")[1]
        return ProtocolError(f"{cls.KIND}: missing field '{name}'")
    if field:
        return ProtocolError(f"{cls.KIND}.{field}: {text}")
    return ProtocolError(f"{cls.KIND}: {text}")


def encode(msg: _Record) -> bytes:
    """Pack a message record. Our own output is not decoded again on the way out (the
    receiver checks everything it takes; tests round-trip every record type); what can go
    wrong in it, a law's non-finite command, is checked where it is made."""
    if type(msg) not in _DECODERS:
        raise ProtocolError(f"not a message record: {type(msg).__name__}")
    return _ENCODER.encode(msg)


def decode(data: bytes | bytearray | memoryview, cls: type[M]) -> M:
    """Unpack bytes into a ``cls`` record or raise ProtocolError (and nothing else)."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ProtocolError(f"{cls.KIND}: payload must be bytes, got {type(data).__name__}")
    cap = MAX_REPORT_BYTES if cls is Report else MAX_MESSAGE_BYTES
    if len(data) > cap:
        raise ProtocolError(f"{cls.KIND}: message of {len(data)} bytes exceeds {cap}")
    try:
        msg: M = cast(M, _DECODERS[cls].decode(data))
    except msgspec.ValidationError as exc:
        raise _error(cls, exc) from None
    except Exception as exc:                 # msgspec.DecodeError and anything else: total
        raise ProtocolError(f"{cls.KIND}: undecodable msgpack ({type(exc).__name__})") from None
    if isinstance(msg, Report):
        _report_columns(msg)
    return msg
